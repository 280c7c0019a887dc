"""Test doubles: fake FMU files (modelDescription only) and in-memory slaves.

The fake .fmu files hold just a modelDescription.xml: enough for the
scenario validator, which reads nothing else. The in-memory slaves have
the master's small component interface (cf. libcosim's mock slaves) and
log every call, so tests can check the call order and the data flow.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from remus_cosim.scenarios.schema import ModelInterface, Variable

# (name, causality, variability, type, unit, start)
V6 = range(1, 7)


def CHOICE(*items: str) -> tuple[str, ...]:  # noqa: N802 (reads like a type in the tables)
    """A named choice as this project's FMUs write it: an Integer, items in VendorAnnotations."""
    return ("Integer", *items)


def ENUM(*items: str) -> tuple[str, ...]:  # noqa: N802
    """A named choice as an FMI Enumeration (an FMU from elsewhere), items in TypeDefinitions."""
    return ("Enumeration", *items)

FAKE_MODELS = {
    "RemusPlant": (
        [(f"tau_ext[{i}]", "input", "continuous", "Real", "N", 0.0) for i in V6]
        + [("rudder", "input", "continuous", "Real", "rad", 0.0),
           ("propeller_rpm", "input", "continuous", "Real", "rpm", 0.0)]
        + [(f"current_ned[{i}]", "input", "continuous", "Real", "m/s", 0.0) for i in range(1, 4)]
        + [(f"eta[{i}]", "output", "continuous", "Real", "m", None) for i in V6]
        + [(f"nu[{i}]", "output", "continuous", "Real", "m/s", None) for i in V6]
        + [("speed", "output", "continuous", "Real", "m/s", None),
           ("dynamics", "parameter", "fixed", CHOICE("6dof", "paper_diving", "paper_steering"),
            None, "6dof"),
           ("substeps", "parameter", "fixed", "Integer", None, 1),
           ("drag_scale", "parameter", "tunable", "Real", None, 1.0)]
        + [(f"eta0[{i}]", "parameter", "fixed", "Real", "m", 0.0) for i in V6]
    ),
    "RbfSmcController": (
        [(f"eta[{i}]", "input", "continuous", "Real", "m", 0.0) for i in V6]
        + [(f"eta_d[{i}]", "input", "continuous", "Real", "m", 0.0) for i in V6]
        + [(f"tau[{i}]", "output", "continuous", "Real", "N", None) for i in V6]
        + [("rudder", "output", "continuous", "Real", "rad", None),
           ("propeller_rpm", "output", "continuous", "Real", "rad/s", None),
           ("W_norm", "output", "continuous", "Real", None, None),
           ("mode", "parameter", "fixed", CHOICE("paper_steering", "paper_diving", "auv_6dof"),
            None, "paper_steering"),
           ("Gamma", "parameter", "fixed", "Real", None, 15.0)]
    ),
    "Reference": (
        [(f"eta_d[{i}]", "output", "continuous", "Real", "m", None) for i in V6]
        + [(f"pos[{i}]", "output", "continuous", "Real", "m", None) for i in range(1, 4)]
        + [("trajectory", "parameter", "fixed", ENUM("circle", "constant", "step"), None,
            "circle")]
    ),
    "Bare": [("trim", "input", "continuous", "Real", None, None),
             ("y", "output", "continuous", "Real", None, None)],
}


def model_description_xml(model: str, variables) -> str:
    rows, outputs, types, vendor = [], [], [], []
    for i, (name, caus, var, typ, unit, start) in enumerate(variables, start=1):
        attrs = ""
        if isinstance(typ, tuple):  # a named choice; start is the item's value
            typ, items = typ[0], typ[1:]
            listed = "".join(f'<Item name="{it}" value="{k}"/>' for k, it in enumerate(items, 1))
            if typ == "Enumeration":
                types.append(f'    <SimpleType name="{name}_items"><Enumeration>{listed}'
                             "</Enumeration></SimpleType>")
                attrs += f' declaredType="{name}_items"'
            else:
                vendor.append(f'<Items variable="{name}">{listed}</Items>')
            start = items.index(start) + 1
        if unit:
            attrs += f" unit={quoteattr(unit)}"
        if start is not None:
            s = str(start).lower() if isinstance(start, bool) else str(start)
            attrs += f" start={quoteattr(s)}"
        initial = ' initial="exact"' if start is not None and caus != "input" else ""
        rows.append(f'    <ScalarVariable name={quoteattr(name)} valueReference="{i - 1}" '
                    f'causality="{caus}" variability="{var}"{initial}>'
                    f"<{typ}{attrs}/></ScalarVariable>")
        if caus == "output":
            outputs.append(f'      <Unknown index="{i}"/>')
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="{{fake-{model}}}" '
        'generationTool="tests.fakes" variableNamingConvention="structured">',
        f'  <CoSimulation modelIdentifier="{model}"/>',
        *(["  <TypeDefinitions>", *types, "  </TypeDefinitions>"] if types else []),
        *([f'  <VendorAnnotations><Tool name="remus-cosim"><Choices>{"".join(vendor)}'
           "</Choices></Tool></VendorAnnotations>"] if vendor else []),
        "  <ModelVariables>", *rows, "  </ModelVariables>",
        "  <ModelStructure>", "    <Outputs>", *outputs, "    </Outputs>",
        "  </ModelStructure>", "</fmiModelDescription>", ""])


def write_fake_fmus(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for model, variables in FAKE_MODELS.items():
        with zipfile.ZipFile(folder / f"{model}.fmu", "w") as z:
            z.writestr("modelDescription.xml", model_description_xml(model, variables))
    return folder


# --------------------------------------------------------------------------
# in-memory slaves


def interface(name: str, inputs, outputs, params=()) -> ModelInterface:
    vs = {}
    for n in inputs:
        vs[n] = Variable(n, len(vs), "Real", "input", "continuous", None, 0.0)
    for n in outputs:
        vs[n] = Variable(n, len(vs), "Real", "output", "continuous", None, None)
    for n in params:
        vs[n] = Variable(n, len(vs), "Real", "parameter", "tunable", None, 0.0)
    return ModelInterface(model_name=name, guid="{fake}", fmi_version="2.0",
                          generation_tool="tests", variables=vs, model_identifier=name)


class FakeSlave:
    """A component computing ``outputs = step_fn(t, h, inputs, params, state)``.

    ``calls`` (shared between slaves if given) records ``(name, call, t)``.
    ``fail_at`` makes do_step raise at that step start time.
    """

    def __init__(self, name, inputs, outputs, step_fn, params=(), calls=None, fail_at=None,
                 init_outputs=None, interrupt_at=None):
        self.name = name
        self.interface = interface(name, inputs, outputs, params)
        self.inputs_declared, self.outputs_declared = list(inputs), list(outputs)
        self.step_fn = step_fn
        self.calls = calls if calls is not None else []
        self.fail_at, self.interrupt_at = fail_at, interrupt_at
        self.values = {n: 0.0 for n in list(inputs) + list(params)}
        self.out = dict(init_outputs or {n: 0.0 for n in outputs})
        self.state: dict = {}
        self.seen_inputs: list[tuple[float, dict]] = []
        self.terminated = self.freed = False

    def _log(self, call, t=None):
        self.calls.append((self.name, call, t))

    def instantiate(self, logger):
        self.logger = logger
        self._log("instantiate")

    def setup_experiment(self, start, stop):
        self._log("setup_experiment", start)

    def set_values(self, values):
        self._log("set_values")
        self.values.update(values)

    def enter_initialization_mode(self):
        self._log("enter_initialization_mode")

    def exit_initialization_mode(self):
        self._log("exit_initialization_mode")

    def prepare(self, inputs, u, outputs, y):
        self._in_names, self._u, self._out_names, self._y = list(inputs), u, list(outputs), y

    def set_inputs(self):
        for n, v in zip(self._in_names, self._u, strict=True):
            self.values[n] = float(v)

    def get_outputs(self):
        for i, n in enumerate(self._out_names):
            self._y[i] = self.out[n]

    def do_step(self, t, h):
        self._log("do_step", t)
        if self.interrupt_at is not None and abs(t - self.interrupt_at) < 1e-12:
            raise KeyboardInterrupt
        if self.fail_at is not None and abs(t - self.fail_at) < 1e-12:
            raise RuntimeError("model blew up: eta[1] = nan")
        self.seen_inputs.append((t, dict(self.values)))
        self.out.update(self.step_fn(t, h, self.values, self.state))

    def terminate(self):
        self._log("terminate")
        self.terminated = True

    def free(self):
        self._log("free")
        self.freed = True


def integrator(name="plant", calls=None, **kw):
    """x' = u (explicit Euler over the step): output x, input u."""

    def step(t, h, v, st):
        st["x"] = st.get("x", 0.0) + h * v["u"]
        return {"x": st["x"]}

    return FakeSlave(name, ["u"], ["x"], step, calls=calls, **kw)


def clock(name="clock", calls=None, **kw):
    """Outputs the time at the end of its step: y(t_k + h) = t_k + h."""
    return FakeSlave(name, [], ["y"], lambda t, h, v, st: {"y": t + h}, calls=calls, **kw)


def gain(name="gain", k=2.0, calls=None, **kw):
    """Output y = k * u of the input it held over the step (a sampled gain)."""
    return FakeSlave(name, ["u"], ["y"], lambda t, h, v, st: {"y": k * v["u"]},
                     calls=calls, **kw)


def as_array(x):
    return np.asarray(x, dtype=float)
