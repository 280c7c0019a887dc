"""Bundled code under names that cannot collide (issue 4, docs/architecture.md "Bundling")."""

from __future__ import annotations

import ast
import sys
import zipfile

import pytest
from fmpy import read_model_description

from remus_cosim.controller.reference import make_reference
from remus_cosim.fmus.build import BuildError, build_fmu, rewrite_imports
from remus_cosim.fmus.testing import Instance, free_all

pytestmark = pytest.mark.fmu
SHARED_NAMES = ("remus_cosim", "plant", "controller", "fmus")  # what a bundle must not import


def test_rewrite_imports_prefixes_only_absolute_project_imports():
    src = ("from remus_cosim.plant.params import load_parameter_set\n"
           "import remus_cosim.controller.rbf as rbf\n"
           "from .ports import Port\n"
           "import numpy as np\n"
           "def f():\n"
           "    from remus_cosim.fmus.base import PortSlave\n"
           "    return 'from remus_cosim.plant.x import y'  # a string, not an import\n")
    out = rewrite_imports(src, "B", "x.py")
    assert "from B.plant.params import load_parameter_set" in out
    assert "import B.controller.rbf as rbf" in out
    assert "    from B.fmus.base import PortSlave" in out
    assert "from .ports import Port" in out and "import numpy as np" in out
    assert "'from remus_cosim.plant.x import y'" in out


def test_bare_import_of_a_project_package_is_refused():
    with pytest.raises(BuildError, match=r"x.py:1: 'import remus_cosim.plant.params' without"):
        rewrite_imports("import remus_cosim.plant.params\n", "B", "x.py")


def test_import_of_an_unbundled_package_is_refused():
    with pytest.raises(BuildError, match=r"x.py:2: imports remus_cosim.runner.master"):
        rewrite_imports("import os\nfrom remus_cosim.runner.master import Master\n", "B", "x.py")


def test_bundled_sources_import_nothing_by_the_shared_names(fmu_paths):
    for model, path in fmu_paths.items():
        z = zipfile.ZipFile(path)
        bundle = [n for n in z.namelist() if n.startswith("resources/remus_")][0].split("/")[1]
        assert bundle.startswith(f"remus_{model.lower()}_")
        slave = z.read("resources/slavemodule.txt").decode()
        assert slave.startswith(f"{model}_") and slave != model
        for name in z.namelist():
            if not (name.startswith(f"resources/{bundle}/") and name.endswith(".py")):
                continue
            for node in ast.walk(ast.parse(z.read(name))):
                if isinstance(node, ast.ImportFrom) and node.level == 0:
                    assert node.module.split(".")[0] not in SHARED_NAMES, name
                if isinstance(node, ast.Import):
                    for a in node.names:
                        assert a.name.split(".")[0] not in SHARED_NAMES, name


def test_two_builds_with_different_code_run_their_own_code_in_one_process(source_copy,
                                                                          tmp_path):
    original = build_fmu("Reference", tmp_path / "original", src_root=source_copy)
    # the second build's library shifts the circle 1000 m north
    ref_py = source_copy / "controller" / "reference.py"
    ref_py.write_text(ref_py.read_text() + (
        "\n\n_evaluate = Circle.evaluate\n\n\n"
        "def _shifted(self, t, eta=None):\n"
        "    r = _evaluate(self, t, eta)\n"
        "    r.eta_d[0] += 1000.0\n"
        "    return r\n\n\n"
        "Circle.evaluate = _shifted\n"))
    patched = build_fmu("Reference", tmp_path / "patched", src_root=source_copy)
    assert read_model_description(str(original)).guid != read_model_description(str(patched)).guid

    a = Instance(original, name="a")
    b = Instance(patched, name="b")
    try:
        for inst in (a, b):
            inst.step(0.1)
        x = make_reference("circle").evaluate(0.1).eta_d[0]
        assert a.get("eta_d")[0] == pytest.approx(x, abs=1e-12)
        assert b.get("eta_d")[0] == pytest.approx(x + 1000.0, abs=1e-12)
        a2 = Instance(original, name="a2")  # loading order does not matter either
        a2.step(0.1)
        assert a2.get("eta_d")[0] == pytest.approx(x, abs=1e-12)
        free_all([a2])
    finally:
        free_all([a, b])
    bundles = {m.split(".")[0] for m in sys.modules if m.startswith("remus_reference_")}
    assert len(bundles) >= 2


def test_every_fmu_kind_loads_its_own_bundle_in_one_process(make, fmu_paths):
    insts = [make(m, instance=m) for m in sorted(fmu_paths)]
    for inst in insts:
        inst.step(0.01)
    loaded = {m.split(".")[0] for m in sys.modules if m.startswith("remus_")}
    for model in fmu_paths:
        assert any(b.startswith(f"remus_{model.lower()}_") for b in loaded), model
