"""Every FMU is valid FMI 2.0 and self-describing (issue 4, quality bar)."""

from __future__ import annotations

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
def test_fmpy_validate_reports_no_problem(fmu_paths, model):
    assert validate_fmu(str(fmu_paths[model])) == []


@pytest.mark.parametrize("model", ALL)
def test_fmutool_check_reports_no_problem(fmu_paths, model):
    fmutool = Path(sys.executable).with_name("fmutool")
    r = subproc.run([str(fmutool), "-input", str(fmu_paths[model]), "-check"])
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
