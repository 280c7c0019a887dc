"""Friction seen on first use (issue 13 §5): each item, through the command line."""

from __future__ import annotations

import pytest

from remus_cosim.fmus.build import ROOT, sources_digest
from remus_cosim.fmus.kinds import cache_folder, cached_fmus, fmu_cache_root, fmu_kind_of
from remus_cosim.fmus.testing import built_fmus
from remus_cosim.runner.cli import main

pytestmark = pytest.mark.fmu
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return next(iter(built_fmus(tmp_path_factory.mktemp("fmus")).values())).parent


def test_run_without_fmu_dir_builds_what_it_needs_into_the_cache(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("REMUS_COSIM_FMU_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)  # no build/fmus here: the old default would fail
    args = ["run", "paper_diving", "--out", "out", "--quiet", "--no-plots",
            "--set", "simulation.stop=1.0", "--fmu-kind", "python"]
    assert main(args) == 0
    err = capsys.readouterr().err
    folder = tmp_path / "cache" / sources_digest()
    assert fmu_cache_root() == tmp_path / "cache"
    assert (f"building RemusPlant, RbfSmcController (python kind) into the FMU cache {folder} "
            "(its name is the hash of the FMU sources") in err
    assert sorted(p.name for p in folder.iterdir()) == ["RbfSmcController.fmu", "RemusPlant.fmu"]
    assert (tmp_path / "out" / "results.csv").is_file()
    assert main([*args, "--force"]) == 0  # the second time (over the first run): no build
    assert "building" not in capsys.readouterr().err


def test_the_cache_key_follows_the_sources(source_copy, tmp_path, monkeypatch):
    monkeypatch.setenv("REMUS_COSIM_FMU_CACHE", str(tmp_path / "cache"))
    before = sources_digest(source_copy)
    assert before == sources_digest(ROOT)  # same files, same key
    f = source_copy / "plant" / "current.py"
    f.write_text(f.read_text() + "\n# changed\n")
    assert sources_digest(source_copy) != before
    said = []
    folder = cached_fmus(["OceanCurrent"], say=said.append, src_root=source_copy, kind="python")
    assert folder.name == sources_digest(source_copy) and (folder / "OceanCurrent.fmu").is_file()
    assert len(said) == 1 and "building OceanCurrent" in said[0]


def test_the_default_kind_is_native_in_its_own_cache_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("REMUS_COSIM_FMU_CACHE", str(tmp_path / "cache"))
    said = []
    folder = cached_fmus(["OceanCurrent"], say=said.append)
    assert folder == cache_folder("native") and folder.name.startswith("native-")
    assert folder != cache_folder("python")
    assert fmu_kind_of(folder / "OceanCurrent.fmu") == "native"
    assert len(said) == 1 and "building OceanCurrent (native kind)" in said[0]


def test_help_says_where_fmu_dir_is_and_what_the_default_is(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "relative to the current folder" in out and "default: the FMU cache" in out


def test_plotting_says_what_it_draws(fmu_dir, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "paper_diving", "--out", str(out), "--fmu-dir", str(fmu_dir),
                 "--set", "simulation.stop=2.0"]) == 0
    err = capsys.readouterr().err
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs
    assert f"drawing the diving figures of paper_diving into {out} ..." in err
    assert [ln.strip() for ln in err.splitlines() if ln.strip().startswith("wrote ")] == [
        f"wrote {n}" for n in sorted(pngs, key=lambda n: err.index(n))]
    # and after the simulation's progress, not before
    assert err.index("drawing the diving") > err.rindex(" % (t=")


def test_report_without_out_says_where_it_wrote(fmu_dir, tmp_path, monkeypatch, capsys):
    out = tmp_path / "r"
    assert main(["run", "paper_diving", "--out", str(out), "--fmu-dir", str(fmu_dir), "--quiet",
                 "--no-plots", "--set", "simulation.stop=1.0"]) == 0
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'report.html'} (1 run)"
    assert (tmp_path / "report.html").is_file()


def test_info_says_what_a_placeholder_and_a_choice_mean(fmu_dir, capsys):
    assert main(["info", "RbfSmcController", "--fmu-dir", str(fmu_dir)]) == 0
    lines = {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines() if ln.strip()}
    assert "= -1.0  (-1 means: the mode preset (paper_steering 2; paper_diving 2;" in \
        lines["Lambda[1]"]
    assert '= 1  ("paper_steering"; items: paper_steering, paper_diving, auv_6dof)' in \
        lines["mode"]
    assert "= 0  (0 means: the mode preset (paper_steering 7;" in lines["n_nodes"]
    assert "means" not in lines["Gamma[1]"].split("(-1 means")[1]  # said once


def test_info_without_fmu_dir_uses_the_cache(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("REMUS_COSIM_FMU_CACHE", str(tmp_path / "cache"))
    assert main(["info", "Reference", "--fmu-kind", "python"]) == 0
    cap = capsys.readouterr()
    assert "building Reference (python kind) into the FMU cache" in cap.err
    assert str(tmp_path / "cache" / sources_digest() / "Reference.fmu") in cap.out
    assert cap.out.startswith("Reference  (python kind, FMI 2.0")
    assert main(["info", "OceanCurrent"]) == 0  # the default kind
    assert capsys.readouterr().out.startswith("OceanCurrent  (native kind, FMI 2.0")
    assert main(["info", "NoSuchFmu"]) == 2
    assert "not an FMU of this project; known: " in capsys.readouterr().err
