"""`remus-cosim build --out DIR [--kind K] [--only NAMES]` (fmus.kinds.cli_build)."""

from __future__ import annotations

import pytest

from remus_cosim.fmus.build import available_models
from remus_cosim.fmus.kinds import KINDS, fmu_kind_of
from remus_cosim.fmus.native.build import native_models
from remus_cosim.runner.cli import main

pytestmark = pytest.mark.fmu


def test_build_writes_every_fmu_of_both_kinds(tmp_path, capsys):
    assert main(["build", "--out", str(tmp_path)]) == 0
    for kind in KINDS:
        folder = tmp_path / kind
        assert sorted(p.stem for p in folder.glob("*.fmu")) == sorted(available_models())
        assert not list(folder.glob("*.part"))
        assert {fmu_kind_of(p) for p in folder.glob("*.fmu")} == (
            {"python"} if kind == "python" else
            {"native"} | ({"python"} if set(available_models()) - set(native_models()) else set()))
    assert "built" in capsys.readouterr().err


def test_build_only_some_of_one_kind(tmp_path):
    assert main(["build", "--out", str(tmp_path), "--kind", "python",
                 "--only", "OceanCurrent", "Reference"]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.fmu")) == ["OceanCurrent.fmu",
                                                               "Reference.fmu"]
    assert main(["build", "--out", str(tmp_path / "n"), "--kind", "native",
                 "--only", "OceanCurrent"]) == 0
    assert fmu_kind_of(tmp_path / "n" / "OceanCurrent.fmu") == "native"
    assert fmu_kind_of(tmp_path / "OceanCurrent.fmu") == "python"


def test_build_unknown_name_is_a_user_error(tmp_path, capsys):
    assert main(["build", "--out", str(tmp_path), "--only", "Nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown FMU(s) Nope" in err and "RemusPlant" in err


def test_docs_port_tables_list_every_fmu_and_port():
    # names only: preset values and descriptions follow the libraries, which
    # others change; run `python -m remus_cosim.fmus.build --ports-doc` to refresh
    import re

    from remus_cosim.fmus.build import BEGIN, END, FMUS_DOC, ports_markdown

    def names(section):
        return re.findall(r"^## (\w+)|^\| `([^`]+)` \|", section, flags=re.M)

    text = FMUS_DOC.read_text()
    section = BEGIN + text.split(BEGIN, 1)[1].split(END, 1)[0] + END
    assert names(section) == names(ports_markdown()), \
        "run: python -m remus_cosim.fmus.build --ports-doc"
