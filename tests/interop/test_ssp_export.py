"""The SSP 1.0 / OSP-IS export: schema-valid, and it says what the scenario says."""

from __future__ import annotations

import os
import re
import sys
import zipfile
from pathlib import Path

import pytest
import subproc
from lxml import etree

from remus_cosim.runner.export import (
    NS,
    OSP_IS_NS,
    PARAMETER_SET,
    ExportError,
    embedded_python_env,
    export_notes,
    export_ssp,
)
from remus_cosim.scenarios.schema import load_scenario

pytestmark = pytest.mark.interop

HERE = Path(__file__).resolve().parent


def _fmpy_schema(name: str) -> etree.XMLSchema:
    import fmpy

    return etree.XMLSchema(file=str(Path(fmpy.__file__).parent / "ssp" / "schema" / name))


def _osp_is_schema() -> etree.XMLSchema:
    """The OSP-IS schema that libcosim validates OspSystemStructure.xml with.

    libcosim embeds it in its library as one string; no other copy ships here.
    """
    import libcosimpy

    lib = Path(libcosimpy.__file__).parent / "libcosimc" / "libcosimc.so"
    data = lib.read_bytes()
    for m in re.finditer(rb"<xs:schema.*?</xs:schema>", data, re.S):
        if b'targetNamespace="' + OSP_IS_NS.encode() + b'"' in m.group(0):
            return etree.XMLSchema(etree.fromstring(m.group(0)))
    raise AssertionError(f"no OSP-IS schema found in {lib}")


@pytest.fixture(scope="module")
def archive(toy_ssp):
    with zipfile.ZipFile(toy_ssp) as z:
        return {n: z.read(n) for n in z.namelist()}


def test_archive_layout(archive, toy_scenario):
    fmus = sorted(n for n in archive if n.startswith("resources/"))
    assert fmus == ["resources/ToyController.fmu", "resources/ToyPlant.fmu"]
    assert "SystemStructure.ssd" in archive and "OspSystemStructure.xml" in archive
    for comp, path in toy_scenario.binding.fmus.items():
        assert archive[f"resources/{Path(path).name}"] == Path(path).read_bytes(), comp


def test_ssd_is_valid_ssp_1_0(archive):
    doc = etree.fromstring(archive["SystemStructure.ssd"])
    schema = _fmpy_schema("SystemStructureDescription.xsd")
    assert schema.validate(doc), schema.error_log
    # the inline parameter sets are checked against the SSV schema too
    ssv = _fmpy_schema("SystemStructureParameterValues.xsd")
    sets = doc.findall(".//ssv:ParameterSet", NS)
    assert len(sets) == 2
    for s in sets:
        assert ssv.validate(etree.ElementTree(s)), ssv.error_log


def test_fmpy_reads_the_archive(toy_ssp, toy_scenario):
    """fmpy's own SSP reader (schema-validating) parses it to the same system."""
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(toy_ssp), validate=True)
    assert [c.name for c in ssd.system.elements] == list(toy_scenario.components)
    assert len(ssd.system.connections) == len(toy_scenario.binding.connections)
    plant = ssd.system.elements[0]
    assert plant.source == "resources/ToyPlant.fmu"
    assert "eta[1]" in [c.name for c in plant.connectors]


def test_osp_system_structure_is_valid_osp_is(archive):
    schema = _osp_is_schema()
    doc = etree.fromstring(archive["OspSystemStructure.xml"])
    assert schema.validate(doc), schema.error_log


def test_prefixes_are_the_literal_ones_ecos_and_libcosim_match(archive):
    text = archive["SystemStructure.ssd"].decode()
    # Ecos (pugixml) and libcosim (property_tree) look elements up by prefixed name
    for tag in ("ssd:SystemStructureDescription", "ssd:Component", "ssd:Connector",
                "ssc:Real", "ssc:String", "ssv:ParameterSet", "ssv:Real", "ssv:String",
                "ssd:Connection", "ssd:DefaultExperiment", "osp:FixedStepAlgorithm"):
        assert f"<{tag}" in text, tag


def test_connectors_are_named_exactly_as_the_fmu_variables(archive, toy_scenario):
    doc = etree.fromstring(archive["SystemStructure.ssd"])
    b = toy_scenario.binding
    for comp in doc.findall(".//ssd:Component", NS):
        name = comp.get("name")
        iface = b.interfaces[name]
        got = {c.get("name"): c.get("kind")
               for c in comp.findall("ssd:Connectors/ssd:Connector", NS)}
        want_io = {n: v.causality for n, v in iface.variables.items()
                   if v.causality in ("input", "output")}
        assert {n: k for n, k in got.items() if k in ("input", "output")} == want_io
        for n, kind in got.items():
            assert iface.variables[n].causality == kind, (name, n)
        # the vector elements are there one by one, FMI-named
        assert ("eta[1]" in got) and ("eta[2]" in got)


def test_start_values_round_trip_exactly(archive, toy_scenario):
    starts = toy_scenario.binding.starts
    doc = etree.fromstring(archive["SystemStructure.ssd"])
    seen: dict[str, dict] = {}
    for comp in doc.findall(".//ssd:Component", NS):
        pset = comp.find(".//ssv:ParameterSet", NS)
        assert pset.get("name") == PARAMETER_SET
        vals = {}
        for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
            (typed,) = list(p)
            tag = etree.QName(typed).localname
            vals[p.get("name")] = float(typed.get("value")) if tag == "Real" else typed.get("value")
        seen[comp.get("name")] = vals
    assert seen == starts
    assert seen["plant"]["model"] == "oscillator"  # the String parameter

    osp = etree.fromstring(archive["OspSystemStructure.xml"])
    ns = {"o": OSP_IS_NS}
    seen_osp: dict[str, dict] = {}
    for sim in osp.findall("o:Simulators/o:Simulator", ns):
        vals = {}
        for iv in sim.findall("o:InitialValues/o:InitialValue", ns):
            (typed,) = list(iv)
            tag = etree.QName(typed).localname
            vals[iv.get("variable")] = (float(typed.get("value")) if tag == "Real"
                                        else typed.get("value"))
        seen_osp[sim.get("name")] = vals
    assert seen_osp == starts


def test_connections_step_and_times(archive, toy_scenario):
    sim = toy_scenario.simulation
    want = {(c.src, c.src_var, c.dst, c.dst_var) for c in toy_scenario.binding.connections}
    assert len(want) == 4

    doc = etree.fromstring(archive["SystemStructure.ssd"])
    got = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
            c.get("endConnector")) for c in doc.findall(".//ssd:Connection", NS)}
    assert got == want
    exp = doc.find("ssd:DefaultExperiment", NS)
    assert float(exp.get("startTime")) == sim.start and float(exp.get("stopTime")) == sim.stop
    alg = exp.find(".//osp:FixedStepAlgorithm", NS)
    assert float(alg.get("baseStepSize")) == sim.step

    osp = etree.fromstring(archive["OspSystemStructure.xml"])
    ns = {"o": OSP_IS_NS}
    got_osp = set()
    for vc in osp.findall("o:Connections/o:VariableConnection", ns):
        a, b = vc.findall("o:Variable", ns)
        got_osp.add((a.get("simulator"), a.get("name"), b.get("simulator"), b.get("name")))
    assert got_osp == want
    assert float(osp.find("o:BaseStepSize", ns).text) == sim.step
    assert float(osp.find("o:StartTime", ns).text) == sim.start
    for s in osp.findall("o:Simulators/o:Simulator", ns):
        assert float(s.get("stepSize")) == sim.step


def test_step_multiples_and_notes(toy_scenario, tmp_path):
    sc = toy_scenario.model_copy(deep=True)
    sc._source, sc._binding = toy_scenario.source, toy_scenario.binding
    sc.components["ctrl"].step_multiple = 3
    sc.simulation.algorithm = "gauss-seidel"
    out = export_ssp(sc, tmp_path / "m.ssp")
    with zipfile.ZipFile(out) as z:
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
        osp = etree.fromstring(z.read("OspSystemStructure.xml"))
    hint = ssd.find(".//ssd:Component[@name='ctrl']//osp:StepSizeHint", NS)
    assert hint.get("value") == "0.03"  # not 0.030000000000000002: libcosim truncates to ns
    assert ssd.find(".//ssd:Component[@name='plant']//osp:StepSizeHint", NS) is None
    sims = {s.get("name"): s.get("stepSize")
            for s in osp.findall(f"{{{OSP_IS_NS}}}Simulators/{{{OSP_IS_NS}}}Simulator")}
    assert sims == {"plant": "0.01", "ctrl": "0.03"}
    notes = export_notes(sc)
    assert len(notes) == 4
    assert "gauss-seidel" in notes[0] and "Jacobi" in notes[0]
    assert "ctrl" in notes[1] and "Ecos" in notes[1]
    # the toy (an FMU from elsewhere) still has a String parameter named "model"
    assert export_notes(toy_scenario) == notes[2:]
    assert "String connectors ['plant.model']" in notes[2] and "OMSimulator" in notes[2]
    assert "named 'model' ['plant.model']" in notes[3]


def test_omsimulator_annotation_carries_the_fixed_step(archive, toy_scenario):
    ssd = etree.fromstring(archive["SystemStructure.ssd"])
    ann = ssd.findall("ssd:System/ssd:Annotations/ssc:Annotation", NS)
    assert [a.get("type") for a in ann] == ["org.openmodelica"]
    master = ann[0].find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", NS)
    assert master.get("description") == "oms-ma"
    assert float(master.get("stepSize")) == toy_scenario.simulation.step
    # OMSimulator (pugixml) looks elements up by their prefixed name
    text = archive["SystemStructure.ssd"].decode()
    assert "<oms:FixedStepMaster " in text and "<oms:SimulationInformation>" in text


def test_enumerations_are_written_as_integers(tmp_path):
    """libcosim's SSP reader stops at ssc:Enumeration / ssv:Enumeration; OSP-IS has none."""
    from remus_cosim.fmus.testing import built_fmus
    from remus_cosim.scenarios import SHIPPED_DIR

    fmus = built_fmus(tmp_path / "fmus")
    sc = load_scenario(SHIPPED_DIR / "paper_steering.toml",
                       fmu_dir=next(iter(fmus.values())).parent)
    with zipfile.ZipFile(export_ssp(sc, tmp_path / "p.ssp")) as z:
        ssd_text = z.read("SystemStructure.ssd")
        osp = etree.fromstring(z.read("OspSystemStructure.xml"))
    ssd = etree.fromstring(ssd_text)
    assert b"Enumeration" not in ssd_text
    plant = ssd.find(".//ssd:Component[@name='plant']", NS)
    con = plant.find("ssd:Connectors/ssd:Connector[@name='dynamics']", NS)
    assert [etree.QName(c).localname for c in con] == ["Integer"]
    val = plant.find(".//ssv:Parameter[@name='dynamics']/ssv:Integer", NS)
    assert val.get("value") == "3"  # "paper_steering" is item 3 of RemusPlant.dynamics
    iv = osp.find(f".//{{{OSP_IS_NS}}}Simulator[@name='reference']/{{{OSP_IS_NS}}}"
                  f"InitialValues/{{{OSP_IS_NS}}}InitialValue[@variable='trajectory']")
    assert [(etree.QName(c).localname, c.get("value")) for c in iv] == [("Integer", "1")]


def test_output_must_be_an_ssp_file(toy_scenario, tmp_path):
    with pytest.raises(ExportError, match=r"must end in \.ssp"):
        export_ssp(toy_scenario, tmp_path / "x.zip")


def _cli(*args, cwd=None):
    return subproc.run([sys.executable, "-m", "remus_cosim.runner.cli", *args], cwd=cwd)


def test_cli_export_ssp(toy_fmu_dir, tmp_path):
    out = tmp_path / "sub" / "toy.ssp"
    p = _cli("export-ssp", str(HERE / "toy" / "toy_loop.toml"), "--out", str(out),
             "--fmu-dir", str(toy_fmu_dir))
    assert p.returncode == 0, p.stderr
    assert out.is_file() and f"wrote {out}" in p.stdout
    assert "--parameterSet default" in p.stdout
    with zipfile.ZipFile(out) as z:
        assert {"SystemStructure.ssd", "OspSystemStructure.xml"} <= set(z.namelist())


def test_cli_export_ssp_bad_scenario_is_status_2(tmp_path, toy_fmu_dir):
    bad = tmp_path / "bad.toml"
    bad.write_text((HERE / "toy" / "toy_loop.toml").read_text().replace('to = "plant.u"',
                                                                        'to = "plant.rudder"'))
    p = _cli("export-ssp", str(bad), "--out", str(tmp_path / "b.ssp"),
             "--fmu-dir", str(toy_fmu_dir))
    assert p.returncode == 2
    assert "plant.rudder" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "b.ssp").exists()


def test_cli_export_ssp_bad_out_is_status_2(tmp_path, toy_fmu_dir):
    p = _cli("export-ssp", str(HERE / "toy" / "toy_loop.toml"), "--out",
             str(tmp_path / "b.zip"), "--fmu-dir", str(toy_fmu_dir))
    assert p.returncode == 2
    assert "must end in .ssp" in p.stderr and "Traceback" not in p.stderr


def test_embedded_python_env_is_derived_not_hard_coded():
    import sysconfig

    env = embedded_python_env({"PATH": "/usr/bin", "LD_PRELOAD": "/x/other.so"})
    lib = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    assert env["LD_PRELOAD"].split(os.pathsep) == [str(lib), "/x/other.so"]
    assert lib.is_file()
    assert env["PYTHONHOME"] == sys.base_prefix
    import numpy

    assert any(Path(numpy.__file__).is_relative_to(p) for p in env["PYTHONPATH"].split(os.pathsep))
    assert env["PATH"].split(os.pathsep) == [str(Path(sys.executable).parent), "/usr/bin"]
