"""The math packages stay free of the FMI layer (house style: math apart from the wrapper)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {"pythonfmu", "fmpy", "remus_cosim.fmus", "remus_cosim.scenarios", "remus_cosim.runner",
             "remus_cosim.analysis"}


@pytest.mark.parametrize("package", ["plant", "controller"])
def test_pure_packages_import_no_fmi(package):
    offenders = []
    for path in sorted((ROOT / package).rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            offenders += [f"{path.relative_to(ROOT)}: {n}" for n in names
                          if {n.split(".")[0], ".".join(n.split(".")[:2])} & FORBIDDEN]
    assert offenders == []
    assert list((ROOT / package).rglob("*.py")), f"{package}/ has no Python files"
