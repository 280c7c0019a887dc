"""The FMI 3.0 modelDescription.xml and sources/buildDescription.xml of a native FMU.

Written from the FMI 2.0 description that the port table (fmus/ports.py) writes through
``fmus.base`` (units, min/max, descriptions, start, causality/variability/initial, the items
of choices, ModelStructure), so the two versions of an FMU cannot part: same names, value
references, units, ranges and texts.

- Real -> Float64, Integer -> Int32, Boolean -> Boolean; vectors stay the scalars
  ``eta[1]`` .. ``eta[6]`` (docs/native.md says why, not Float64 arrays);
- a choice stays an Int32 with min 1 and max n, its items in the description and in the
  Annotation of type ``remus-cosim`` (FMI 2.0: the VendorAnnotations tool ``remus-cosim``);
  no FMI 3.0 Enumeration, so every importer sets a choice as FMI 2.0 ones do (Ecos and
  libcosim drop FMI 2.0 enumerations, fmus/ports.py; docs/native.md);
- ModelStructure names value references (FMI 3.0) where FMI 2.0 names 1-based indices;
- no Event Mode, no early return, no intermediate update.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}

# what FMI 3.0 asks of a co-simulation FMU beyond FMI 2.0's flags
CO_SIMULATION_FLAGS = {
    "needsExecutionTool": "false",  # C99 and libm only
    "canBeInstantiatedOnlyOncePerProcess": "false",
    "canGetAndSetFMUState": "true",
    "canSerializeFMUState": "true",
    "providesDirectionalDerivatives": "false",
    "providesAdjointDerivatives": "false",
    "providesPerElementDependencies": "false",
    "canHandleVariableCommunicationStepSize": "true",
    "maxOutputDerivativeOrder": "0",
    "providesIntermediateUpdate": "false",
    "mightReturnEarlyFromDoStep": "false",
    "canReturnEarlyAfterIntermediateUpdate": "false",
    "hasEventMode": "false",
    "providesEvaluateDiscreteStates": "false",
}


def fmi3_model_description(fmi2: Element, guid: str) -> Element:
    """The FMI 3.0 modelDescription of the FMU whose FMI 2.0 description is ``fmi2``."""
    root = Element("fmiModelDescription", {
        "fmiVersion": "3.0",
        "modelName": fmi2.get("modelName"),
        "instantiationToken": guid,
        "description": fmi2.get("description", ""),
        "author": fmi2.get("author", ""),
        "version": fmi2.get("version", ""),
        "license": fmi2.get("license", ""),
        "generationTool": fmi2.get("generationTool", ""),
        "variableNamingConvention": "structured",
    })
    cs2 = fmi2.find("CoSimulation")
    SubElement(root, "CoSimulation", {"modelIdentifier": cs2.get("modelIdentifier"),
                                      **CO_SIMULATION_FLAGS})
    units = fmi2.find("UnitDefinitions")
    if units is None:
        units = Element("UnitDefinitions")
    if not any(u.get("name") == "s" for u in units):  # the unit of the independent variable
        SubElement(SubElement(units, "Unit", {"name": "s"}), "BaseUnit", {"s": "1"})
        units[:] = sorted(units, key=lambda u: u.get("name"))
    root.append(units)  # the same Unit/BaseUnit elements in FMI 3.0
    cats = fmi2.find("LogCategories")
    if cats is not None:
        root.append(cats)
    exp = fmi2.find("DefaultExperiment")
    if exp is not None:
        root.append(exp)
    mv = SubElement(root, "ModelVariables")
    vr_of_index = {}
    for index, sv in enumerate(fmi2.iterfind("ModelVariables/ScalarVariable"), 1):
        typed = sv[0]
        attrs = {k: sv.get(k) for k in ("name", "valueReference", "description", "causality",
                                        "variability", "initial") if sv.get(k) is not None}
        attrs.update(typed.attrib)  # unit, start, min, max
        SubElement(mv, FMI3_TYPES[typed.tag], attrs)
        vr_of_index[index] = sv.get("valueReference")
    # FMI 3.0 asks for the independent variable; its value reference follows the ports'
    # (the FMU's get and set calls refuse it: time is the doStep argument)
    SubElement(mv, "Float64", {"name": "time", "valueReference": str(len(vr_of_index)),
                               "description": "simulation time", "causality": "independent",
                               "variability": "continuous", "unit": "s"})
    ms = SubElement(root, "ModelStructure")

    def vrs(deps: str) -> str:
        return " ".join(vr_of_index[int(i)] for i in deps.split())

    for tag, tag3 in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for u in fmi2.iterfind(f"ModelStructure/{tag}/Unknown"):
            attrs = {"valueReference": vr_of_index[int(u.get("index"))]}
            deps = u.get("dependencies")
            if deps:
                attrs["dependencies"] = vrs(deps)
            elif deps is not None:
                attrs["dependencies"] = ""  # depends on no known: no direct feedthrough
            SubElement(ms, tag3, attrs)
    # FMI 3.0's Annotations (after ModelStructure) carry what FMI 2.0's VendorAnnotations did
    tools = fmi2.findall("VendorAnnotations/Tool")
    if tools:
        ann = SubElement(root, "Annotations")
        for tool in tools:
            a = SubElement(ann, "Annotation", {"type": tool.get("name")})
            a.extend(list(tool))
    return root


def build_description(model: str, c_files: list[str]) -> Element:
    """sources/buildDescription.xml: what a tool compiles (fmpy's FMI 3.0 source build)."""
    root = Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = SubElement(root, "BuildConfiguration", {"modelIdentifier": model})
    fs = SubElement(bc, "SourceFileSet", {"language": "C99"})
    for name in c_files:
        SubElement(fs, "SourceFile", {"name": name})
    return root
