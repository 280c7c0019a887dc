"""The nominal models of ComputedTorqueController in C, generated at build time.

``nominal_models_header()`` writes ``ct_nominal_models.h``: for every shipped parameter set
(in the order of the ``parameter_set`` items) the constants of the paper's reduced models
(plant.paper_models.DivingModel, SteeringModel: M, the constant C of diving, the D and G
coefficients) and of controller.baselines.Nominal6Dof (G^-1), each computed here by the
same Python expressions the python kind evaluates, so the C holds the very same doubles,
and the free acceleration of the nominal Prestero 6-DOF model as a C function translated
line for line from plant.remus6dof.fast_rhs_source (the code the python kind runs), so the
operations and their order are the same.
"""

from __future__ import annotations

import math
import re

from remus_cosim.controller.baselines import Nominal6Dof
from remus_cosim.plant.paper_models import U_NOMINAL, DivingModel, SteeringModel
from remus_cosim.plant.params import available_sets, load_parameter_set
from remus_cosim.plant.remus6dof import THETA_LIMIT, fast_rhs_source

_COND = re.compile(r"^(\w+) = (\S+) if (.+?) else (\S+) if (.+?) else (\S+)$")
_ASSIGN = re.compile(r"^([A-Za-z_]\w*)((?: = [A-Za-z_]\w*)*) = (.+)$")


def _c_expr(e: str) -> str:
    # the generated Python uses only + - * /, cos, sin, fabs, names, subscripts and float
    # literals, which read the same in C; refuse anything else rather than mistranslate it
    bad = re.search(r"\*\*|//|%|\band\b|\bor\b|\bnot\b|\bif\b|\babs\(", e)
    if bad:
        raise ValueError(f"fast_rhs_source: cannot translate {e!r} to C")
    return e


def _translate_rhs(source: str, fname: str) -> list[str]:
    """fast_rhs_source's ``def f(x, u)`` as ``static int fname(x, u, out)`` (1: the pitch is
    at the Euler singularity, where the Python raises)."""
    lines = source.rstrip("\n").split("\n")
    if lines[0].strip() != "def f(x, u):":
        raise ValueError(f"fast_rhs_source: unexpected first line {lines[0]!r}")
    body: list[str] = []
    names: set[str] = set()
    stack = [4]  # indentation of the open blocks
    outputs: list[str] | None = None
    for raw in lines[1:]:
        indent = len(raw) - len(raw.lstrip())
        text = raw.strip()
        if outputs is not None:
            if text == "]":
                break
            outputs.append(_c_expr(text.rstrip(",")))
            continue
        while indent < stack[-1]:
            stack.pop()
            if not (text.startswith("else") or text.startswith("elif")):
                body.append("    " * (len(stack)) + "}")
        pad = "    " * len(stack)
        if text == "return [":
            outputs = []
            continue
        m = re.fullmatch(r"if not fabs\((\w+)\) > ([0-9.e+-]+):", text)
        if m:
            body.append(f"{pad}if (!(fabs({m[1]}) > {m[2]})) {{")
            stack.append(indent + 4)
            continue
        m = re.fullmatch(r"if (\w+) or (\w+) or (\w+):", text)
        if m:
            body.append(f"{pad}if ({m[1]} != 0.0 || {m[2]} != 0.0 || {m[3]} != 0.0) {{")
            stack.append(indent + 4)
            continue
        m = re.fullmatch(r"if (\w+) ([<>]) ([0-9.e+-]+):", text)
        if m:
            body.append(f"{pad}if ({m[1]} {m[2]} {m[3]}) {{")
            stack.append(indent + 4)
            continue
        m = re.fullmatch(r"elif (\w+) ([<>]) ([0-9.e+-]+):", text)
        if m:
            body.append(f"{pad[4:]}}} else if ({m[1]} {m[2]} {m[3]}) {{")
            stack.append(indent + 4)
            continue
        if text == "else:":
            body.append(f"{pad[4:]}}} else {{")
            stack.append(indent + 4)
            continue
        for stmt in text.split("; "):
            m = re.fullmatch(r"check_theta\((\w+)\)", stmt)
            if m:
                body.append(f"{pad}return 1; /* check_theta: the Python raises here */")
                continue
            c = _COND.match(stmt)
            if c:
                t, a, c1, b, c2, d = c.groups()
                names.add(t)
                body.append(f"{pad}{t} = ({_c_expr(c1)}) ? {_c_expr(a)} : "
                            f"(({_c_expr(c2)}) ? {_c_expr(b)} : {_c_expr(d)});")
                continue
            a = _ASSIGN.match(stmt)
            if not a:
                raise ValueError(f"fast_rhs_source: cannot translate {stmt!r} to C")
            targets = [a[1], *re.findall(r"[A-Za-z_]\w*", a[2])]
            names.update(targets)
            body.append(f"{pad}{' = '.join(targets)} = {_c_expr(a[3])};")
    while len(stack) > 1:
        stack.pop()
        body.append("    " * len(stack) + "}")
    if outputs is None or len(outputs) != 15:
        raise ValueError("fast_rhs_source: expected a return list of 15 entries")
    decl = sorted(names)
    head = [f"static int {fname}(const double x[15], const double u[12], double out[15])",
            "{"]
    decls = [f"    double {', '.join(decl[i:i + 10])};" for i in range(0, len(decl), 10)]
    tail = [f"    out[{i}] = {e};" for i, e in enumerate(outputs)] + ["    return 0;", "}"]
    return head + decls + body + tail


def _r(x: float) -> str:
    return repr(float(x))


def _row(xs) -> str:
    return "{" + ", ".join(_r(x) for x in xs) + "}"


def nominal_models_header() -> str:
    sets = [load_parameter_set(n) for n in available_sets()]
    L = ["/* Generated by remus_cosim.fmus.native.computed_torque_c from plant/paper_models.py,",
         " * controller/baselines.py (Nominal6Dof), plant/remus6dof.py (fast_rhs_source) and",
         " * the shipped plant/data sets; do not edit. Included by computed_torque_controller.c",
         " * only. */",
         "#ifndef REMUS_CT_NOMINAL_MODELS_H", "#define REMUS_CT_NOMINAL_MODELS_H", "",
         "#include <math.h>", "",
         f"#define CT_N_SETS {len(sets)}", "",
         "/* plant.remus6dof.EulerSingularityError's words: math.degrees' factor and the margin */",
         f"#define CT_RAD_TO_DEG {180.0 / math.pi!r}",
         f'#define CT_SINGULAR_MARGIN "{90.0 - math.degrees(THETA_LIMIT):.1f}"', "",
         "/* The constants of one set: the paper models at u_nominal = "
         f"{U_NOMINAL!r} m/s and Nominal6Dof. */",
         "typedef struct {",
         "    const char *name;",
         "    double div_M[2][2], div_C[2][2];     /* DivingModel.M(), C(nu) (constant) */",
         "    double div_D[2][2];                  /* -Z_wabsw, -Z_qabsq; -M_wabsw, -M_qabsq */",
         "    double div_BW, div_gs, div_gc;       /* B - W, B z_b - W z_g, B x_b - W x_g */",
         "    double st_M[2][2];                   /* SteeringModel.M() */",
         "    double st_nY_uv, st_nX_uabsu, st_nY_vabsv; /* -Y_uv, -X_uabsu, -Y_vabsv */",
         "    double G_inv[3][3];                  /* Nominal6Dof.G_inv */",
         "} CtNominal;", "",
         "static const CtNominal CT_NOMINAL[CT_N_SETS] = {"]
    for p in sets:
        dm = DivingModel(p)
        sm = SteeringModel(p)
        L += [f"    {{\"{p.name}\",",
              f"     {{{_row(dm.M()[0])}, {_row(dm.M()[1])}}},",
              f"     {{{_row(dm.C(None)[0])}, {_row(dm.C(None)[1])}}},",
              f"     {{{_row([-p.Z_wabsw, -p.Z_qabsq])}, {_row([-p.M_wabsw, -p.M_qabsq])}}},",
              f"     {_r(p.B - p.W)}, {_r(p.B * p.z_b - p.W * p.z_g)}, "
              f"{_r(p.B * p.x_b - p.W * p.x_g)},",
              f"     {{{_row(sm.M()[0])}, {_row(sm.M()[1])}}},",
              f"     {_r(-p.Y_uv)}, {_r(-p.X_uabsu)}, {_r(-p.Y_vabsv)},",
              "     {" + ", ".join(_row(r) for r in Nominal6Dof(p).G_inv) + "}},"]
    L += ["};", ""]
    fnames = []
    for k, p in enumerate(sets):
        fname = f"ct_nominal_rhs_{k}"
        fnames.append(fname)
        L.append(f"/* plant.remus6dof.fast_rhs_source({p.name}) */")
        L += _translate_rhs(fast_rhs_source(p), fname)
        L.append("")
    L += ["/* The nominal 6-DOF right-hand side of set k (0-based); 1: Euler singularity. */",
          "static int ct_nominal_rhs(int k, const double x[15], const double u[12], "
          "double out[15])", "{"]
    for k, fname in enumerate(fnames):
        L.append(f"    if (k == {k}) return {fname}(x, u, out);")
    L += ["    return 1;", "}", "", "#endif", ""]
    return "\n".join(L)
