"""Campaign files: the TOML schema, validation against the base scenario, and the run plan.

A campaign runs one base scenario many times: factors drawn by a sampler,
crossed with variants compared on the same samples (common random numbers).
The format is documented in ``docs/campaigns.md``. Like scenarios, a bad
campaign file lists every problem with its key path (:class:`ScenarioError`,
status 2 on the command line).

:func:`load_campaign` returns a :class:`CampaignPlan`: plain, picklable data
(bound variants, resolved factors, the design) that the executors ship to
their workers; nothing in it refers to a file the workers would need.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from remus_cosim.scenarios import SHIPPED_DIR
from remus_cosim.scenarios.schema import (
    Metrics,
    ModelInterface,
    Problem,
    ScalarConnection,
    Scenario,
    ScenarioError,
    _schema_problems,
    load_scenario,
)

CAMPAIGN_SCHEMA_VERSION = 1
SAMPLERS = ("random", "lhs", "sobol", "grid")
MAX_RUNS = 1_000_000  # runs x variants; beyond this the store and the summary stop being sane
_FACTOR_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\.([A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?)$")
_FREE_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\[\]]*$")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ------------------------------------------------------------------ distributions
class _Dist(_Strict):
    scale: bool = Field(False, description="multiply the variable's nominal value by the draw")


class Uniform(_Dist):
    dist: Literal["uniform"]
    low: float
    high: float
    levels: int | None = Field(None, ge=2, le=MAX_RUNS,
                               description="grid sampler: this many even levels")

    @model_validator(mode="after")
    def _bounds(self) -> Uniform:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"uniform needs finite low < high; got low = {self.low!r}, "
                             f"high = {self.high!r}")
        return self


class Normal(_Dist):
    dist: Literal["normal"]
    mean: float
    std: float

    @model_validator(mode="after")
    def _bounds(self) -> Normal:
        if not (math.isfinite(self.mean) and math.isfinite(self.std) and self.std > 0):
            raise ValueError(f"normal needs a finite mean and std > 0; got mean = {self.mean!r}, "
                             f"std = {self.std!r}")
        return self


class TruncNormal(_Dist):
    dist: Literal["truncnormal"]
    mean: float
    std: float
    low: float
    high: float

    @model_validator(mode="after")
    def _bounds(self) -> TruncNormal:
        vals = (self.mean, self.std, self.low, self.high)
        if not (all(math.isfinite(v) for v in vals) and self.std > 0 and self.low < self.high):
            raise ValueError(f"truncnormal needs std > 0 and finite low < high; got "
                             f"std = {self.std!r}, low = {self.low!r}, high = {self.high!r}")
        return self


class LogNormal(_Dist):
    dist: Literal["lognormal"]
    median: float
    sigma: float = Field(description="standard deviation of the logarithm")

    @model_validator(mode="after")
    def _bounds(self) -> LogNormal:
        if not (math.isfinite(self.median) and self.median > 0 and math.isfinite(self.sigma)
                and self.sigma > 0):
            raise ValueError(f"lognormal needs median > 0 and sigma > 0; got median = "
                             f"{self.median!r}, sigma = {self.sigma!r}")
        return self


class Choice(_Dist):
    dist: Literal["choice"]
    values: list[float | int | bool] = Field(min_length=1)


class Seed(_Strict):
    """An integer seed per run from (campaign seed, run index): for the FMUs' own generators."""

    dist: Literal["seed"]


Distribution = Annotated[Uniform | Normal | TruncNormal | LogNormal | Choice | Seed,
                         Field(discriminator="dist")]
FactorSpec = Distribution | Annotated[list[float | int | bool], Field(min_length=1)]


class Uncertainty(_Strict):
    """``[[uncertainty]]``: scale a group of a plant's coefficients by independent draws."""

    component: str = "plant"
    coefficients: str | list[str] = Field(
        description='"all", a group name ("hydrodynamic", ...) or a list of parameter names')
    scale: Distribution


class Pass(_Strict):
    min: float | None = None
    max: float | None = None

    @model_validator(mode="after")
    def _one(self) -> Pass:
        if self.min is None and self.max is None:
            raise ValueError("a pass criterion needs min, max or both")
        for name, x in (("min", self.min), ("max", self.max)):
            if x is not None and math.isnan(x):  # every comparison with NaN is false
                raise ValueError(f"{name} = nan is not a bound")
        if self.min is not None and self.max is not None and not self.min <= self.max:
            raise ValueError(f"min = {self.min!r} is above max = {self.max!r}")
        return self


class CampaignMetrics(_Strict):
    collect: list[str] | None = Field(None, description="metric paths; default: every one")
    pass_: dict[str, Pass] = Field(default_factory=dict, alias="pass")
    higher_is_better: list[str] = Field(default_factory=list)


class Traces(_Strict):
    every: float = Field(1.0, gt=0, description="seconds between samples of the stored traces")
    signals: list[str] | None = Field(None, description="default: the metrics' signals")


class Campaign(_Strict):
    schema_version: int
    description: str = ""
    base: str | None = Field(None, description="the scenario file (or a shipped scenario name)")
    function: str | None = Field(None, description='"module:function" instead of a scenario')
    set: list[str] = Field(default_factory=list, description="--set overrides of the base")
    runs: int | None = Field(None, ge=1)
    seed: int = Field(0, ge=0, lt=2**63)
    sampler: Literal["random", "lhs", "sobol", "grid"] = "random"
    timeout: float | None = Field(None, gt=0, description="wall-clock limit per run, s")
    factors: dict[str, FactorSpec] = Field(default_factory=dict)
    uncertainty: list[Uncertainty] = Field(default_factory=list)
    variants: dict[str, list[Any] | dict[str, list[str]]] = Field(
        default_factory=dict, description='"comp.var" = [values], or a group: a table of '
                                          "labelled --set lists")
    metrics: CampaignMetrics = Field(default_factory=CampaignMetrics)
    traces: Traces = Field(default_factory=Traces)

    @model_validator(mode="after")
    def _shape(self) -> Campaign:
        if self.schema_version != CAMPAIGN_SCHEMA_VERSION:
            raise ValueError(f"schema_version {self.schema_version!r} is not supported; "
                             f"allowed: {CAMPAIGN_SCHEMA_VERSION}")
        return self


# ------------------------------------------------------------------ the plan
@dataclass(frozen=True)
class Factor:
    """One sampled quantity: ``name`` is ``component.variable`` (or a free name for functions)."""

    name: str
    spec: Any  # a Distribution model or a tuple of levels
    component: str | None = None
    variables: tuple[str, ...] = ()  # the FMU's scalar variables (a vector: every element)
    vtype: str = "Real"
    nominal: tuple[float, ...] | None = None  # per element, for scale = true
    # an [[uncertainty]] coefficient over variants of different FMUs: per variant its own
    # nominal, or None where that variant's FMU has no such coefficient (not applied there)
    per_variant: tuple[tuple[float, ...] | None, ...] | None = None

    def nominal_in(self, vi: int) -> tuple[float, ...] | None:
        return self.nominal if self.per_variant is None else self.per_variant[vi]

    def applies_to(self, vi: int) -> bool:
        return self.per_variant is None or self.per_variant[vi] is not None

    @property
    def is_seed(self) -> bool:
        return isinstance(self.spec, Seed)

    @property
    def levels(self) -> tuple | None:
        if isinstance(self.spec, tuple):
            return self.spec
        if isinstance(self.spec, Choice):
            return tuple(self.spec.values)
        if isinstance(self.spec, Uniform) and self.spec.levels:
            n = self.spec.levels
            return tuple(self.spec.low + (self.spec.high - self.spec.low) * i / (n - 1)
                         for i in range(n))
        return None


@dataclass(frozen=True)
class VariantPlan:
    """One bound variant of the base scenario, as plain data a worker can run."""

    label: str
    overrides: tuple[str, ...]
    fmus: dict[str, str]  # component -> FMU file name (the worker maps it to its copy)
    interfaces: dict[str, ModelInterface]
    connections: list[ScalarConnection]
    starts: dict[str, dict[str, Any]]
    events: list[tuple[int, str, str, Any]]
    outputs: list[tuple[str, str]]  # recorded: what the metrics and traces read
    algorithm: str
    start: float
    stop: float
    step: float
    step_multiples: dict[str, int]
    metrics: Metrics


@dataclass(frozen=True)
class CampaignPlan:
    """Everything needed to run and report a campaign; picklable."""

    name: str
    source: str
    campaign: Campaign
    factors: tuple[Factor, ...]
    variants: tuple[VariantPlan, ...]
    function: str | None
    fmu_paths: dict[str, str]  # FMU file name -> path on the client
    metric_names: tuple[str, ...]
    trace_signals: tuple[str, ...]
    trace_every_steps: int
    design: Any = field(default=None, repr=False)  # numpy array (runs x factors), from sampling
    warnings: tuple[str, ...] = ()  # accepted, but worth saying (printed by the CLI)

    @property
    def n_runs(self) -> int:
        return 0 if self.design is None else int(self.design.shape[0])

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(v.label for v in self.variants) if self.variants else ("function",)

    def fingerprint(self) -> str:
        """Hash of what decides the results: a resumed campaign must match it."""
        h = hashlib.sha256()
        h.update(self.campaign.model_dump_json(by_alias=True).encode())
        for name in sorted(self.fmu_paths):
            h.update(name.encode())
            h.update(hashlib.sha256(Path(self.fmu_paths[name]).read_bytes()).digest())
        for v in self.variants:
            h.update(json.dumps([v.label, v.starts, v.start, v.stop, v.step, v.algorithm],
                                sort_keys=True, default=str).encode())
        if self.design is not None:
            h.update(self.design.tobytes())
        return h.hexdigest()[:16]


# ------------------------------------------------------------------ loading
class _Problems(list):
    """Every problem of one file, collected before raising."""

    def __init__(self, file: str):
        super().__init__()
        self.file = file

    def add(self, key: str, msg: str) -> None:
        self.append(Problem(self.file, key, msg))


def _read(path: Path) -> dict:
    from remus_cosim.scenarios.schema import parse_toml_file

    return parse_toml_file(path)


def is_campaign_file(path: str | Path) -> bool:
    """A TOML file with a ``base`` or ``function`` and no ``components``: a campaign."""
    from remus_cosim.scenarios.schema import parse_toml_file

    try:
        data = parse_toml_file(Path(path))
    except ScenarioError:  # the scenario loader reports it
        return False
    return ("base" in data or "function" in data) and "components" not in data


def resolve_base(base: str, campaign_dir: Path) -> Path:
    """A path relative to the campaign file, else a shipped scenario by name."""
    p = (campaign_dir / base)
    if p.exists():
        return p.resolve()
    shipped = SHIPPED_DIR / (base if base.endswith(".toml") else f"{base}.toml")
    return shipped if "/" not in base and shipped.exists() else p


def load_campaign(path: str | Path, fmu_dir: str | Path | None = None,
                  runs: int | None = None) -> CampaignPlan:
    """Read and validate a campaign file, bind its variants, draw its design.

    ``runs`` replaces the file's ``runs`` (tests and quick looks). Raises
    :class:`ScenarioError` listing every problem.
    """
    from .sampling import design_matrix, planned_rows

    path = Path(path)
    file = str(path)
    data = _read(path)
    if runs is not None:
        data["runs"] = runs
    try:
        campaign = Campaign.model_validate(data)
    except ValidationError as e:
        raise ScenarioError(_schema_problems(e, file, Campaign)) from None
    problems = _Problems(file)
    add = problems.add

    if (campaign.base is None) == (campaign.function is None):
        add("base", "give exactly one of base (a scenario file) and function (module:function)")
        raise ScenarioError(problems)
    _check_sampler(campaign, add)

    variants: list[VariantPlan] = []
    fmu_paths: dict[str, str] = {}
    factors: list[Factor] = []
    metric_names: tuple[str, ...] = ()
    signals: tuple[str, ...] = ()
    every_steps = 1
    warnings: tuple[str, ...] = ()
    if campaign.function is not None:
        _check_function(campaign, add)
        for name, spec in campaign.factors.items():
            if not _FREE_NAME_RE.match(name):
                add(f"factors.{name}", "a factor name is letters, digits, _ . [ ]")
            factors.append(Factor(name, _spec(spec)))
        if campaign.variants:
            add("variants", "a function campaign has no variants")
        if campaign.uncertainty:
            add("uncertainty", "model uncertainty needs a scenario (base), not a function")
        metric_names = tuple(campaign.metrics.collect or ())
        if not metric_names:
            add("metrics.collect", "a function campaign must list the metrics its function "
                                   "returns")
    else:
        base = resolve_base(campaign.base, path.parent)
        if not base.exists():
            add("base", f"scenario {campaign.base!r} not found (looked in {path.parent} and "
                        "among the shipped scenarios)")
            raise ScenarioError(problems)
        variants, fmu_paths = _bind_variants(campaign, base, fmu_dir, file, add)
        if variants:
            factors = _scenario_factors(campaign, variants, add)
            _check_overlaps(campaign, factors, variants, add)
            metric_names = _metric_names(campaign, variants[0], add)
            warnings = _check_transient(campaign, variants, metric_names, add)
            signals, every_steps = _trace_signals(campaign, variants[0], add)
            variants = [_with_outputs(v, signals) for v in variants]
    for key in campaign.metrics.pass_:
        if metric_names and key not in metric_names:
            add(f"metrics.pass.{key}", f"{key!r} is not a collected metric; collected: "
                                       f"{', '.join(metric_names)}")
    for key in campaign.metrics.higher_is_better:
        if metric_names and key not in metric_names:
            add("metrics.higher_is_better", f"{key!r} is not a collected metric")
    if problems:
        raise ScenarioError(problems)
    # counted before the design is drawn: a design of 10**9 rows would not fit in memory
    n_rows = planned_rows(campaign, factors)
    if n_rows * max(1, len(variants)) > MAX_RUNS:
        what = "the grid's points" if campaign.sampler == "grid" else "runs"
        raise ScenarioError([Problem(file, "runs", f"{n_rows} {what} x "
                                                   f"{max(1, len(variants))} variants = "
                                                   f"{n_rows * max(1, len(variants))} runs: "
                                                   f"more than the {MAX_RUNS} a campaign may "
                                                   "have")])
    try:
        design = design_matrix(campaign, factors)
    except ValueError as e:
        raise ScenarioError([Problem(file, "sampler", str(e))]) from None
    n_total = design.shape[0] * max(1, len(variants))
    if n_total > MAX_RUNS:
        raise ScenarioError([Problem(file, "runs", f"{design.shape[0]} runs x "
                                                   f"{max(1, len(variants))} variants = "
                                                   f"{n_total} exceeds {MAX_RUNS}")])
    return CampaignPlan(name=path.stem, source=str(path.resolve()), campaign=campaign,
                        factors=tuple(factors), variants=tuple(variants),
                        function=campaign.function, fmu_paths=fmu_paths,
                        metric_names=metric_names, trace_signals=signals,
                        trace_every_steps=every_steps, design=design, warnings=warnings)


def _spec(spec: Any) -> Any:
    return tuple(spec) if isinstance(spec, list) else spec


def _check_sampler(c: Campaign, add) -> None:
    specs = {**c.factors, **{f"uncertainty[{i}]": u.scale for i, u in enumerate(c.uncertainty)}}
    if c.sampler == "grid":
        for name, spec in specs.items():
            levels = Factor(name, _spec(spec)).levels
            if levels is None and not isinstance(spec, Seed):
                add(f"factors.{name}" if not name.startswith("uncertainty") else name,
                    "the grid sampler needs levels: a list, a choice, or uniform with levels")
        if c.uncertainty:
            add("uncertainty", "the grid sampler cannot scale a coefficient group (one level "
                               "per coefficient would explode the grid); use random or lhs")
    elif c.runs is None:
        add("runs", f"required with sampler = {c.sampler!r}")
    if c.sampler == "sobol":
        if any(isinstance(s, list) or isinstance(s, Choice) for s in specs.values()):
            add("factors", "the sobol sampler needs continuous factors (uniform, normal, "
                           "truncnormal, lognormal); lists and choices belong to grid or random")
        if not [s for s in specs.values() if not isinstance(s, Seed)]:
            add("factors", "the sobol sampler needs at least one continuous factor")


# Functions shipped with remus-cosim that a campaign may name without an opt-in; any
# other "module:function" is code the campaign file's author chose, run only when the
# command line names it too (--allow-function, docs/campaigns.md "Security").
SHIPPED_FUNCTIONS = ("remus_cosim.runner.testfunctions:ishigami",)
_FUNCTION_RE = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*")


def _check_function(c: Campaign, add) -> None:
    # the form only: validating a file never imports what it names
    if not _FUNCTION_RE.fullmatch(c.function or ""):
        add("function", f"{c.function!r} is not of the form module:function (dotted names)")


def function_refusal(function: str | None, allowed: list[str] | None) -> str | None:
    """Why a campaign's function may not run (None if it may): not shipped, not allowed."""
    if function is None or function in SHIPPED_FUNCTIONS or function in (allowed or ()):
        return None
    return (f"function = {function!r} names code to import and run; it is not one of the "
            f"shipped functions ({', '.join(SHIPPED_FUNCTIONS)}): run it only if you trust "
            f"the file, with --allow-function {function}")


def import_function(function: str):
    """The callable a campaign names; ValueError saying why not."""
    import importlib

    mod, _, fn = function.partition(":")
    try:
        obj = getattr(importlib.import_module(mod), fn, None)
    except ImportError as e:
        raise ValueError(f"function: cannot import {mod!r}: {e}") from None
    if not callable(obj):
        raise ValueError(f"function: {mod} has no function {fn!r}")
    return obj


def _variant_overrides(c: Campaign) -> list[tuple[str, tuple[str, ...]]]:
    """(label, --set strings) of every combination of the variant keys, in file order.

    A key's alternatives are its values (``"controller.fmu" = [...]``: label the value) or,
    for a group (``[variants.controller]``), its labelled lists of --set strings."""
    import itertools

    if not c.variants:
        return [("base", ())]
    axes = []
    for key, values in c.variants.items():
        if isinstance(values, dict):
            axes.append([(label, tuple(sets)) for label, sets in values.items()])
        else:
            axes.append([(str(v), (f"{key}={json.dumps(v)}",)) for v in values])
    out = []
    for combo in itertools.product(*axes):
        label = "/".join(lab for lab, _ in combo)
        out.append((label, tuple(s for _, sets in combo for s in sets)))
    return out


def _bind_variants(c: Campaign, base: Path, fmu_dir, file: str, add
                   ) -> tuple[list[VariantPlan], dict[str, str]]:
    out: list[VariantPlan] = []
    fmu_paths: dict[str, str] = {}
    bad_keys = False
    for key, values in c.variants.items():
        problem = None
        if isinstance(values, dict):
            if not values:
                problem = "a group needs at least one labelled alternative"
            for label, sets in values.items():
                if not label or "/" in label:
                    add(f"variants.{key}.{label}", "a label is a non-empty name without '/'")
                    bad_keys = True
                for i, text in enumerate(sets):
                    if "=" not in text:
                        add(f"variants.{key}.{label}[{i}]",
                            f"{text!r} is not of the form comp.var=VALUE (as --set)")
                        bad_keys = True
        elif not _FACTOR_RE.match(key):
            problem = "a variant key is component.variable (or component.fmu)"
        elif len(values) < 1:
            problem = "needs at least one value"
        elif len(set(map(json.dumps, values))) != len(values):
            problem = f"repeated values in {values!r}"
        if problem:
            add(f"variants.{key}", problem)
            bad_keys = True
    if bad_keys:
        return [], {}
    def report(where: str, e: ScenarioError, extra: str = "") -> None:
        for p in e.problems:
            add(where, f"{Path(p.file).name}: {p.path}: {p.message}{extra}" if p.path
                else f"{Path(p.file).name}: {p.message}{extra}")

    try:  # the base with the campaign's own overrides first: its problems once, not per variant
        base_sc = load_scenario(base, overrides=list(c.set), fmu_dir=fmu_dir)
    except ScenarioError as e:
        report("base", e, f" (with set = {list(c.set)})" if c.set else "")
        return [], {}
    for label, sets in _variant_overrides(c):
        if not sets:
            out.append(_variant_plan(label, sets, base_sc, fmu_paths))
            continue
        try:
            sc = load_scenario(base, overrides=[*c.set, *sets], fmu_dir=fmu_dir)
        except ScenarioError as e:
            report(f"variants ({label})", e)
            continue
        out.append(_variant_plan(label, sets, sc, fmu_paths))
    return out, fmu_paths


def _variant_plan(label: str, sets: tuple[str, ...], sc: Scenario,
                  fmu_paths: dict[str, str]) -> VariantPlan:
    b = sc.binding
    sim = sc.simulation
    fmus = {}
    for comp, p in b.fmus.items():
        name = Path(p).name
        if name in fmu_paths and Path(fmu_paths[name]).resolve() != Path(p).resolve():
            name = f"{comp}_{name}"  # two different files of one name: keep both
        fmu_paths[name] = str(Path(p).resolve())
        fmus[comp] = name
    return VariantPlan(
        label=label, overrides=sets, fmus=fmus, interfaces=dict(b.interfaces),
        connections=list(b.connections), starts={k: dict(v) for k, v in b.starts.items()},
        events=list(b.events), outputs=list(b.outputs), algorithm=sim.algorithm,
        start=sim.start, stop=sim.stop, step=sim.step,
        step_multiples={n: comp.step_multiple for n, comp in sc.components.items()},
        metrics=resolved_metrics(sc))


def _scenario_factors(c: Campaign, variants: list[VariantPlan], add) -> list[Factor]:
    from remus_cosim.plant.groups import coefficient_group

    out: list[Factor] = []
    seen: set[str] = set()
    for name, spec in c.factors.items():
        f = _bind_factor(f"factors.{name}", name, _spec(spec), variants, add)
        if f is not None:
            out.append(f)
            seen.add(name)
    for i, u in enumerate(c.uncertainty):
        key = f"uncertainty[{i}]"
        v0 = variants[0]
        if u.component not in v0.interfaces:
            add(f"{key}.component", f"unknown component {u.component!r}; components are: "
                                    f"{', '.join(v0.interfaces)}")
            continue
        models = {v.interfaces[u.component].model_name for v in variants}
        names: list[str] = []
        groups: dict[str, list[str]] = {}
        for model in sorted(models):
            try:
                groups[model] = (list(u.coefficients) if isinstance(u.coefficients, list)
                                 else coefficient_group(model, u.coefficients))
            except KeyError as e:
                add(f"{key}.coefficients", str(e.args[0]))
                continue
            for n in groups[model]:
                if n not in names:
                    names.append(n)
        if isinstance(u.scale, Seed):
            add(f"{key}.scale", "a seed cannot scale a coefficient")
            continue
        scale = u.scale.model_copy(update={"scale": True})
        mixed = len(groups) > 1  # plant variants of different FMUs: each its own coefficients
        for n in names:
            fname = f"{u.component}.{n}"
            if fname in seen:
                add(f"{key}.coefficients", f"{fname} is also a factor of its own")
                continue
            having = [vi for vi, v in enumerate(variants)
                      if n in groups.get(v.interfaces[u.component].model_name, ())]
            f = _bind_factor(f"{key}.coefficients", fname, scale,
                             [variants[vi] for vi in having], add, per_variant=mixed)
            if f is None:
                continue
            if mixed:
                per = [None] * len(variants)
                for vi, nom in zip(having, f.per_variant, strict=True):
                    per[vi] = nom
                f = dataclasses.replace(f, nominal=None, per_variant=tuple(per))
            out.append(f)
            seen.add(fname)
    return out


_SET_RE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\.([^=\s]+)\s*=")


def _check_overlaps(c: Campaign, factors: list[Factor], variants: list[VariantPlan],
                    add) -> None:
    """Refuse what runs but misleads: two factors, or a factor and a variant, setting one
    variable (one silently wins: the variants come out identical, or a factor is not
    the one drawn), and a factor on the parameter set of a plant whose coefficients are
    scaled (their nominal values are those of the default set)."""
    ifaces = variants[0].interfaces

    def scalars(comp: str, var: str) -> set[tuple[str, str]]:
        iface = ifaces.get(comp)
        return {(comp, n) for n in iface.expand(var)} if iface is not None else set()

    owner: dict[tuple[str, str], str] = {}
    for f in factors:
        if f.name not in c.factors:
            continue  # an uncertainty coefficient: checked against the factors already
        for sc in {(f.component, n) for n in f.variables}:
            if sc in owner and owner[sc] != f.name:
                add(f"factors.{f.name}", f"{sc[0]}.{sc[1]} is also set by the factor "
                                         f"{owner[sc]}; give each variable one factor")
                break
            owner[sc] = f.name
    for key, values in c.variants.items():
        sets = ([t for texts in values.values() for t in texts] if isinstance(values, dict)
                else [f"{key}=0"])
        for text in sets:
            m = _SET_RE.match(text)
            if not m:
                continue
            for sc in scalars(m.group(1), m.group(2)):
                if sc in owner:
                    add(f"factors.{owner[sc]}", f"{sc[0]}.{sc[1]} is also a variant "
                                                f"(variants.{key}): the factor's draw would "
                                                "replace the variant's value and make the "
                                                "variants identical; keep one of them")
                    break
    scaled = {u.component for u in c.uncertainty}
    for comp in sorted(scaled):
        key = f"{comp}.parameter_set"
        if key in c.factors:
            add(f"factors.{key}", f"{comp}'s coefficients are scaled by [[uncertainty]], "
                                  "whose nominal values are those of the FMU's default "
                                  "parameter set: a factor on the set is refused")
        in_variants = key in c.variants or any(
            _SET_RE.match(t) and _SET_RE.match(t).group(1, 2) == (comp, "parameter_set")
            for v in c.variants.values() if isinstance(v, dict)
            for texts in v.values() for t in texts)
        if in_variants:
            add(f"variants.{key}", f"{comp}'s coefficients are scaled by [[uncertainty]], "
                                   "whose nominal values are those of the FMU's default "
                                   "parameter set: a variant of the set is refused")


_AFTER_TRANSIENT = re.compile(r"^(errors|circles)\.[^.]+\.(rms|max)$")


def _check_transient(c: Campaign, variants: list[VariantPlan], metric_names, add
                     ) -> tuple[str, ...]:
    """A run that ends before the metrics' transient judges nothing after it: those
    metrics (errors and circles: rms, max) are NaN. A pass criterion on one would fail
    every run: refused. Merely collected: a warning (the other metrics still mean
    something)."""
    late = [n for n in metric_names if _AFTER_TRANSIENT.match(n)]
    warnings = []
    for v in variants:
        if not late or v.metrics.transient < v.stop:
            continue
        same = len({(u.stop, u.metrics.transient) for u in variants}) == 1
        where = "" if same else f" (variant {v.label})"
        why = (f"simulation.stop = {v.stop:g} s{where} is not after metrics.transient = "
               f"{v.metrics.transient:g} s: {', '.join(late)} judge nothing (NaN)")
        judged = [k for k in c.metrics.pass_ if k in late]
        for k in judged:
            add(f"metrics.pass.{k}", f"{why}; this pass criterion would fail every run: run "
                                     "longer or shorten the transient")
        if not judged:
            warnings.append(why)
        if same:
            break  # said once for all
    return tuple(warnings)


def _bind_factor(key: str, name: str, spec: Any, variants: list[VariantPlan], add,
                 per_variant: bool = False) -> Factor | None:
    """Check a factor against every variant; a vector name sets all its elements.
    ``per_variant``: the variants may differ in nominal values (kept per variant)."""
    m = _FACTOR_RE.match(name)
    if not m:
        add(key, f"{name!r} is not component.variable (e.g. current.speed, plant.eta0[3])")
        return None
    comp, var = m.group(1), m.group(2)
    nominal: tuple[float, ...] | None = None
    nominals_by_variant: list[tuple[float, ...]] = []
    vtype = "Real"
    scalars: tuple[str, ...] = ()
    for v in variants:
        iface = v.interfaces.get(comp)
        where = f" in variant {v.label!r}" if len(variants) > 1 else ""
        if iface is None:
            add(key, f"unknown component {comp!r}{where}; components are: "
                     f"{', '.join(v.interfaces)}")
            return None
        names = tuple(iface.expand(var))
        if not names:
            add(key, f"{comp} ({iface.model_name}) has no scalar variable {var!r}{where}"
                     f"{_vector_hint(iface, var)}")
            return None
        if scalars and names != scalars:
            add(key, f"{comp}.{var} has other elements in variant {v.label!r}")
            return None
        scalars = names
        nominals = []
        for n in names:
            fv = iface.variables[n]
            if fv.causality not in ("parameter", "input"):
                add(key, f"{comp}.{n} is an {fv.causality}; factors set parameters or inputs")
                return None
            if any(c.dst == comp and c.dst_var == n for c in v.connections):
                add(key, f"{comp}.{n} is fed by a connection{where}; a factor would be "
                         "overwritten at the first step")
                return None
            if fv.type not in ("Real", "Integer", "Boolean"):
                add(key, f"{comp}.{n} is of type {fv.type}; a factor samples Real, Integer or "
                         "Boolean variables (alternatives of other types go to [variants])")
                return None
            vtype = fv.type
            if isinstance(spec, Seed) and fv.type != "Integer":
                add(key, f"a seed factor needs an Integer variable; {comp}.{n} is {fv.type}")
                return None
            if getattr(spec, "scale", False):
                ps = iface.variables.get("parameter_set")
                chosen = v.starts.get(comp, {}).get("parameter_set")
                if ps is not None and chosen is not None and str(chosen) != str(ps.start):
                    # the FMU's start values are its default set's; the chosen set's values
                    # are inside the FMU, so the nominal of a scale factor is not known here
                    add(key, f"scale = true on {comp}, whose parameter_set is {chosen!r}: "
                             "the nominal values are those of the FMU's default set; give "
                             f"{comp}.{n} its value in the scenario, or use the default set")
                    return None
                try:
                    nominals.append(float(v.starts.get(comp, {}).get(n, fv.start)))
                except (TypeError, ValueError):
                    add(key, f"{comp}.{n} has no numeric nominal value to scale")
                    return None
            _check_range(key, comp, n, fv, spec, nominals[-1] if nominals else None, add)
        if nominals and per_variant:
            nominals_by_variant.append(tuple(nominals))
            nominal = tuple(nominals)
        elif nominals:
            if nominal is not None and tuple(nominals) != nominal:
                add(key, f"{comp}.{var}: the variants have different nominal values "
                         f"({nominal!r}, {tuple(nominals)!r}); scale = true needs one")
                return None
            nominal = tuple(nominals)
    return Factor(name, spec, comp, scalars, vtype, nominal,
                  tuple(nominals_by_variant) if per_variant else None)


def _vector_hint(iface: ModelInterface, var: str) -> str:
    base = var.split("[", 1)[0]
    elems = iface.expand(base)
    if len(elems) > 1:
        return f" ({base} has the elements {elems[0]} .. {elems[-1]})"
    return ""


def _support(spec: Any) -> tuple[float, float] | None:
    """The range of values a distribution draws (6 sigma for the unbounded ones)."""
    if isinstance(spec, tuple):
        return float(min(spec)), float(max(spec))
    if isinstance(spec, Choice):
        return float(min(spec.values)), float(max(spec.values))
    if isinstance(spec, Uniform | TruncNormal):
        return spec.low, spec.high
    if isinstance(spec, Normal):
        return spec.mean - 6 * spec.std, spec.mean + 6 * spec.std
    if isinstance(spec, LogNormal):
        return spec.median * math.exp(-6 * spec.sigma), spec.median * math.exp(6 * spec.sigma)
    return None


def _check_range(key, comp, var, fv, spec, nominal, add) -> None:
    sup = _support(spec)
    if sup is None:
        return
    lo, hi = sup
    if nominal is not None:
        lo, hi = sorted((lo * nominal, hi * nominal))
    vmin, vmax = getattr(fv, "min", None), getattr(fv, "max", None)
    if vmin is None and vmax is None:
        return
    if (vmin is not None and lo < float(vmin)) or (vmax is not None and hi > float(vmax)):
        span = f"[{'' if vmin is None else vmin}, {'' if vmax is None else vmax}]"
        add(key, f"{comp}.{var} draws values in [{lo:.6g}, {hi:.6g}] (6 sigma for normal "
                 f"and lognormal), outside its declared range {span}; narrow the "
                 "distribution or use truncnormal")


def resolved_metrics(sc) -> Metrics:
    """The scenario's metrics with each path metric's waypoints written out, so a worker
    judges the path without the scenario's component table."""
    from remus_cosim.analysis.metrics import path_waypoints

    m = sc.metrics
    if not any(p.waypoints_from for p in m.paths):
        return m
    paths = []
    for p in m.paths:
        wps, accept = path_waypoints(sc, p)
        paths.append(p.model_copy(update={"waypoints": wps, "waypoints_from": None,
                                          "accept_radius": accept}))
    return m.model_copy(update={"paths": paths})


def _flatten_metric_names(metrics: Metrics) -> list[str]:
    """Every scalar a scenario's [metrics] produces, as ``kind.name.field``."""
    out = []
    for e in metrics.errors:
        out += [f"errors.{e.name}.{f}" for f in ("rms", "max", "rms_all", "final")]
    for s in metrics.settling:
        out += [f"settling.{s.name}.{f}" for f in ("settling_time", "overshoot_percent",
                                                   "final")]
    for c in metrics.circles:
        out += [f"circles.{c.name}.{f}" for f in ("rms", "max", "final")]
    for p in metrics.paths:
        out += [f"paths.{p.name}.{f}" for f in ("rms", "max", "mean", "judged_fraction",
                                                "completion_time", "legs_reached")]
    for c in metrics.controls:
        fields = ["integral_sq", "integral_abs", "total_variation_per_s", "peak"]
        if c in metrics.limits:
            fields += ["peak_fraction_of_limit", "saturated_fraction"]
        out += [f"controls.{c}.{f}" for f in fields]
    for w in metrics.weights:
        out += [f"weights.{w}.{f}" for f in ("max", "final")]
    if metrics.propulsion is not None:
        out.append("propulsion.energy_proxy")
    return out


def _metric_names(c: Campaign, v0: VariantPlan, add) -> tuple[str, ...]:
    available = _flatten_metric_names(v0.metrics)
    if not available:
        add("base", "the base scenario defines no [metrics]; a campaign has nothing to collect")
        return ()
    if c.metrics.collect is None:
        return tuple(available)
    for i, name in enumerate(c.metrics.collect):
        if name not in available:
            import difflib

            close = difflib.get_close_matches(name, available, n=1)
            add(f"metrics.collect[{i}]", f"unknown metric {name!r}"
                                         f"{f' (did you mean {close[0]!r}?)' if close else ''}; "
                                         f"the base scenario gives: {', '.join(available)}")
    return tuple(c.metrics.collect)


def _metric_signals(m: Metrics) -> list[str]:
    out: list[str] = []
    for e in m.errors:
        out += list(e.actual) + [d for d in e.desired if isinstance(d, str)]
    for s in m.settling:
        out.append(s.signal)
    for c in m.circles:
        out += [c.x, c.y]
    for p in m.paths:
        out += [p.x, p.y]
    out += list(m.controls) + list(m.weights)
    if m.propulsion is not None:
        out.append(m.propulsion)
    return list(dict.fromkeys(out))


DERIVED_TRACES = ("error.", "cross_track.")  # the metrics' own signals, computed per run


def derived_traces(m: Metrics) -> list[str]:
    """``error.<name>`` per error metric, ``cross_track.<name>`` per circle or path metric."""
    return [f"error.{e.name}" for e in m.errors] + \
        [f"cross_track.{c.name}" for c in [*m.circles, *m.paths]]


def _trace_signals(c: Campaign, v0: VariantPlan, add) -> tuple[tuple[str, ...], int]:
    m = v0.metrics
    if c.traces.signals is None:
        # the error and cross-track signals the metrics judge (a heading error wraps, a
        # heading does not), then what the settling metrics watch
        signals = list(dict.fromkeys(derived_traces(m) + [st.signal for st in m.settling]))
    else:
        signals = list(c.traces.signals)
        derived = derived_traces(m)
        for i, s in enumerate(signals):
            if s.startswith(DERIVED_TRACES):
                if s not in derived:
                    add(f"traces.signals[{i}]", f"{s!r}: the base scenario's metrics give "
                                                f"{', '.join(derived) or 'no such signals'}")
                continue
            comp, _, var = s.partition(".")
            iface = v0.interfaces.get(comp)
            if iface is None or var not in iface.variables or \
                    iface.variables[var].type != "Real":
                add(f"traces.signals[{i}]", f"{s!r} is not a Real variable of the base scenario "
                                            "(nor error.<metric> / cross_track.<metric>)")
    ratio = c.traces.every / v0.step
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        add("traces.every", f"{c.traces.every!r} s is not a whole multiple of the step "
                            f"{v0.step!r} s")
        steps = 1
    return tuple(signals), steps


def _with_outputs(v: VariantPlan, signals: tuple[str, ...]) -> VariantPlan:
    """Record only what the metrics and traces read: less memory, fewer values per step."""
    from dataclasses import replace

    raw = [s for s in signals if not s.startswith(DERIVED_TRACES)]
    need = list(dict.fromkeys(_metric_signals(v.metrics) + raw))
    outputs = []
    for s in need:
        comp, _, var = s.partition(".")
        if (comp, var) not in outputs:
            outputs.append((comp, var))
    return replace(v, outputs=outputs)
