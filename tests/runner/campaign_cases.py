"""Campaign files shared by the campaign tests: a short real-FMU campaign and helpers."""

from __future__ import annotations

from pathlib import Path

# 4 s of the 6-DOF depth/heading manoeuvre in a Gauss-Markov current: ~0.1 s a run
SHORT = """
schema_version = 1
description = "short test campaign"
base = "remus6dof_depth_heading_gauss_markov"
set = ["simulation.stop=4.0"]
runs = {runs}
seed = 11
sampler = "{sampler}"

[factors]
"current.speed" = {{ dist = "uniform", low = 0.0, high = 0.5 }}
"current.direction" = {{ dist = "uniform", low = 0.0, high = 6.283185307179586 }}
"current.seed" = {{ dist = "seed" }}

[[uncertainty]]
component = "plant"
coefficients = "hydrodynamic"
scale = {{ dist = "normal", mean = 1.0, std = 0.1 }}

[variants]
"controller.fmu" = ["RbfSmcController", "PidController"]

[metrics]
collect = ["errors.depth.rms_all", "errors.heading.rms_all", "errors.depth.final",
           "controls.plant.rudder_actual.total_variation_per_s"]
pass = {{ "errors.depth.rms_all" = {{ max = 5.0 }} }}

[traces]
every = 0.5
"""


def write_campaign(folder: Path, text: str | None = None, name: str = "short", runs: int = 6,
                   sampler: str = "random") -> Path:
    p = Path(folder) / f"{name}.toml"
    p.write_text(text if text is not None else SHORT.format(runs=runs, sampler=sampler))
    return p
