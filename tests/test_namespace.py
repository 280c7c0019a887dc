"""One import namespace: the built wheel installs `remus_cosim` and nothing else at top level."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_wheel_exposes_only_the_remus_cosim_package(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
         "-w", str(tmp_path), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (wheel,) = tmp_path.glob("remus_cosim-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"remus_cosim"}
    # every folder is there, with its data files
    for rel in ("plant/remus6dof.py", "plant/data/prestero2001.toml", "controller/rbf_smc.py",
                "fmus/models/rbf_smc.py", "scenarios/schema.py", "scenarios/paper_steering.toml",
                "scenarios/reference/paper_steering.csv", "scenarios/campaigns/plants_mc.toml",
                "runner/master.py", "runner/cli.py", "runner/campaign.py",
                "analysis/metrics.py"):
        assert f"remus_cosim/{rel}" in names, rel
    (top_level,) = [n for n in names if n.endswith(".dist-info/top_level.txt")]
    assert zipfile.ZipFile(wheel).read(top_level).decode().split() == ["remus_cosim"]


def test_no_module_imports_the_old_top_level_names():
    offenders = []
    for path in sorted(ROOT.glob("*/**/*.py")):
        if path.parts[len(ROOT.parts)] in (".venv", "build", ".git"):
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            s = line.strip()
            for old in ("plant", "controller", "fmus", "scenarios", "runner", "analysis"):
                if s.startswith((f"from {old}.", f"from {old} import", f"import {old}")):
                    offenders.append(f"{path.relative_to(ROOT)}:{n}: {s}")
    assert offenders == []
