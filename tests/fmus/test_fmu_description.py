"""Every FMU is valid FMI 2.0 and self-describing (issue 4, quality bar)."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
import subproc
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from remus_cosim.fmus.build import MODELS, available_models, build_fmu

pytestmark = pytest.mark.fmu
ALL = available_models()


def test_every_declared_model_is_built(fmu_paths):
    assert sorted(fmu_paths) == sorted(ALL)
    assert {"RemusPlant", "RbfSmcController", "PidController", "Reference"} <= set(ALL)


@pytest.mark.parametrize("model", ALL)
def test_fmpy_validate_reports_no_problem(kind_fmu_paths, model):
    """Both kinds: the native FMU's description is the python kind's, plus its SourceFiles."""
    assert validate_fmu(str(kind_fmu_paths[model])) == []


@pytest.mark.parametrize("model", ALL)
def test_fmutool_check_reports_no_problem(kind_fmu_paths, model):
    fmutool = Path(sys.executable).with_name("fmutool")
    r = subproc.run([str(fmutool), "-input", str(kind_fmu_paths[model]), "-check"])
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "This FMU seems to be compliant with FMI-2.0" in out, out
    assert "No semantic error against the FMI-2 standard" in out, out
    assert "ERROR" not in out and "WARNING" not in out, out


@pytest.mark.parametrize("model", ALL)
def test_model_description_is_complete(fmu_paths, model):
    path = fmu_paths[model]
    md = read_model_description(str(path))
    root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    assert md.description and md.generationTool.startswith("remus-cosim ")
    assert "pythonfmu 0.7.0" in md.generationTool
    assert md.variableNamingConvention == "structured"
    assert float(md.defaultExperiment.stepSize) > 0
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    units = {u.name for u in md.unitDefinitions}
    for sv in root.iter("ScalarVariable"):
        name = sv.get("name")
        assert sv.get("description"), name
        assert sv.get("causality") and sv.get("variability"), name
        if sv.get("causality") != "input":  # FMI 2.0 forbids initial on inputs
            assert sv.get("initial") in ("exact", "calculated"), name
        real = sv.find("Real")
        if real is not None:
            assert real.get("unit") in units, name
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    assert params and all(v.start is not None for v in params)
    bounded = [v for v in params if v.min is not None or v.max is not None]
    assert bounded, "no parameter carries min/max"
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert {u.variable.name for u in md.outputs} == {v.name for v in outputs}
    assert {u.variable.name for u in md.initialUnknowns} == {v.name for v in outputs}
    assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough
    assert all(u.dependencies is not None for u in md.initialUnknowns)


def test_actuator_signs_are_stated(fmu_paths):
    md = read_model_description(str(fmu_paths["RemusPlant"]))
    d = {v.name: v.description for v in md.modelVariables}
    assert "turn to port" in d["rudder"] and "nose down" in d["stern_plane"]
    assert "forward" in d["propeller_rpm"]


@pytest.mark.parametrize("model", ALL)
def test_documentation_lists_every_port(fmu_paths, model):
    z = zipfile.ZipFile(fmu_paths[model])
    page = z.read("documentation/index.html").decode()
    md = read_model_description(str(fmu_paths[model]))
    assert "<h2>Equations</h2>" in page
    for v in md.modelVariables:
        assert f"<td>{v.name}</td>" in page, v.name


def test_same_sources_same_guid_and_bytes(source_copy, tmp_path):
    # built twice from a frozen copy: others may edit the working tree meanwhile
    first = build_fmu("Reference", tmp_path / "a", src_root=source_copy)
    again = build_fmu("Reference", tmp_path / "b", src_root=source_copy)
    assert read_model_description(str(again)).guid == read_model_description(str(first)).guid
    assert again.read_bytes() == first.read_bytes()


def test_guids_differ_between_models(fmu_paths):
    guids = {read_model_description(str(p)).guid for p in fmu_paths.values()}
    assert len(guids) == len(fmu_paths)


def test_unknown_model_is_a_build_error(tmp_path):
    from remus_cosim.fmus.build import BuildError, build_all

    with pytest.raises(BuildError, match="unknown FMU.*NoSuchModel.*known: "):
        build_all(tmp_path, ["NoSuchModel"])
    assert set(MODELS) >= set(ALL)


# ------------------------------------------------------------------ portability (issue 13)
def _port_table(model):
    import importlib

    spec = MODELS[model]
    return getattr(importlib.import_module(f"remus_cosim.fmus.models.{spec.module}"),
                   model).PORTS


@pytest.mark.parametrize("model", ALL)
def test_no_string_variable_and_none_named_model(fmu_paths, model):
    # OMSimulator ignores String start values and breaks on a variable named "model";
    # libcosim and Ecos drop Enumeration variables
    md = read_model_description(str(fmu_paths[model]))
    assert [v.name for v in md.modelVariables if v.type in ("String", "Enumeration")] == []
    assert "model" not in {v.name.split("[")[0] for v in md.modelVariables}


@pytest.mark.parametrize("model", ALL)
def test_choices_are_integers_with_their_items_declared(fmu_paths, model):
    """Named choices are Integer variables (libcosim and Ecos drop FMI Enumerations) with
    min 1, max n, the items in the description and in the VendorAnnotations."""
    from remus_cosim.fmus.ports import model_description_bytes, read_items

    md = read_model_description(str(fmu_paths[model]))
    by_name = {v.name: v for v in md.modelVariables}
    items = read_items(model_description_bytes(fmu_paths[model]))
    choices = [p for p in _port_table(model) if p.choices is not None]
    assert set(items) == {p.name for p in choices}
    for p in choices:
        v = by_name[p.name]
        assert v.type == "Integer" and (int(v.min), int(v.max)) == (1, len(p.choices)), p.name
        assert items[p.name] == {c: i for i, c in enumerate(p.choices, 1)}, p.name
        # the start is the item's value, counted from 1, not its position from 0
        assert int(v.start) == p.choices.index(p.start) + 1, p.name
        assert f'1 = "{p.choices[0]}"' in v.description, p.name
    expected = {"RemusPlant": {"dynamics", "parameter_set"}, "RemusFossenPlant": set(),
                "OceanCurrent": {"current_model", "interpolation"}, "Reference": {"trajectory"},
                "RbfSmcController": {"mode", "rbf_input", "robust", "leakage", "surge_speed"},
                "PidController": {"mode", "surge_speed"},
                "ComputedTorqueController": {"mode", "parameter_set", "surge_speed"},
                "NavigationSensors": set()}
    assert {p.name for p in choices} == expected[model]


def test_choice_is_read_and_written_with_the_integer_functions(make):
    inst = make("RemusPlant", dynamics="paper_steering")
    vr = inst.vars["dynamics"].valueReference
    assert inst.slave.getInteger([vr]) == [3]
    assert inst.get("dynamics") == "paper_steering"
    inst2 = make("RemusPlant", instance="default")
    assert inst2.get("dynamics") == "6dof"  # start value 1


# ------------------------------------------------------------------ what the host needs (§2)
def test_documentation_states_what_the_host_needs(fmu_paths):
    page = zipfile.ZipFile(fmu_paths["RemusPlant"]).read("documentation/index.html").decode()
    for fact in ("CPython 3.11 or newer", "tested with\n3.11, 3.12 and 3.13",
                 "scipy and the rest are not needed", "LD_PRELOAD", "PYTHONHOME",
                 "glibc 2.32", "GLIBCXX_3.4.30", "_Py_NoneStruct",
                 "the Windows runtime of pythonfmu is not shipped"):
        assert fact in page, fact
    assert "docs/" not in page  # it points to nothing outside the FMU
    assert "Python 3.11 with numpy and scipy" not in page


def test_stated_glibc_needs_are_the_binary_s_own():
    from remus_cosim.fmus.build import PYTHONFMU_DIR, elf_version_needs

    so = PYTHONFMU_DIR / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
    needs = elf_version_needs(so.read_bytes())
    assert needs["GLIBC"] == "2.32" and needs["GLIBCXX"] == "3.4.30"
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("objdump (binutils) not installed: cannot cross-check the ELF reading")
    out = subprocess.run([objdump, "-T", str(so)], capture_output=True, text=True).stdout
    for family, version in needs.items():
        found = {tuple(map(int, v.split("."))) for v in
                 re.findall(rf"\b{family}_([0-9.]+[0-9])\b", out)}
        assert max(found) == tuple(map(int, version.split("."))), family


def test_win64_runtime_only_on_request(source_copy, tmp_path):
    plain = zipfile.ZipFile(build_fmu("Reference", tmp_path / "a", src_root=source_copy))
    assert [n for n in plain.namelist() if n.startswith("binaries/")] == [
        "binaries/linux64/Reference.so", "binaries/linux64/Reference_pythonfmu.so"]
    win = zipfile.ZipFile(build_fmu("Reference", tmp_path / "b", src_root=source_copy,
                                    win64=True))
    assert "binaries/win64/Reference.dll" in win.namelist()
    page = win.read("documentation/index.html").decode()
    assert "shipped <b>untested</b>" in page and "not shipped" not in page


def test_port_table_refuses_what_breaks_other_hosts():
    from remus_cosim.fmus.ports import Port

    with pytest.raises(ValueError, match="the name 'model' breaks OMSimulator"):
        Port("model", "parameter", "d", type="Integer", start="a", choices=("a", "b"))
    with pytest.raises(ValueError, match="type 'String' not in"):
        Port("label", "parameter", "d", type="String", start="x")
    with pytest.raises(ValueError, match="only Integer parameters have choices"):
        Port("shape", "parameter", "d", unit="1", start="a", choices=("a", "b"))
    with pytest.raises(ValueError, match="start 'c' not in choices"):
        Port("shape", "parameter", "d", type="Integer", start="c", choices=("a", "b"))
    p = Port("shape", "parameter", "Shape", type="Integer", start="b", choices=("a", "b"))
    assert (p.default, p.fmi_min, p.fmi_max) == (2, 1, 2)
    assert p.fmi_description == 'Shape (1 = "a", 2 = "b")'
    assert (p.item_name(1), p.item_name(0), p.item_name(3)) == ("a", None, None)
