"""The missions and the controller benchmark of issue 14, on the real FMUs.

- every mission runs to completion in the nominal case (no current, exact model) with
  each of the four controllers on both plants (one campaign per mission: 1 run x 8
  variants on the local pool), with the mission's own goals for the RBF-SMC (whole
  missions: marked long, run with --run-long);
- each shipped benchmark campaign runs end to end on the local pool at a reduced size
  (2 samples, the first part of the mission), every variant completing.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from remus_cosim.fmus.testing import built_fmus
from remus_cosim.runner.cli import main

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
MISSIONS = ("mission_survey", "mission_helix", "mission_depth_heading")
PLANTS = ("RemusPlant", "RemusFossenPlant")
CONTROLLERS = ("rbf-smc", "pid", "bl-smc", "computed-torque")

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return next(iter(built_fmus(tmp_path_factory.mktemp("fmus")).values())).parent


def _benchmark(key: str) -> dict:
    return tomllib.loads((SCENARIOS / "campaigns" / f"benchmark_{key}.toml").read_text())


def _variant_tables(key: str) -> str:
    """The shipped benchmark's [variants] tables, as TOML text."""
    v = _benchmark(key)["variants"]
    lines = ["[variants]", f'"plant.fmu" = {json.dumps(v["plant.fmu"])}', "",
             "[variants.controller]"]
    lines += [f'{label} = {json.dumps(sets)}' for label, sets in v["controller"].items()]
    return "\n".join(lines)


def _run_campaign(fmu_dir: Path, folder: Path, text: str) -> tuple[list[dict], dict]:
    path = folder / "c.toml"
    path.write_text(text)
    out = folder / "out"
    assert main(["campaign", str(path), "--out", str(out), "--fmu-dir", str(fmu_dir),
                 "--workers", "2", "--quiet"]) == 0
    rows = pq.read_table(out / "runs.parquet").to_pylist()
    return rows, json.loads((out / "summary.json").read_text())


NOMINAL = """schema_version = 1
description = "{mission}: nominal case, every controller on both plants"
base = "{base}"
set = ["current.current_model=constant", "current.speed=0.0"]
runs = 1
sampler = "random"

{variants}

[metrics]
collect = {collect}
"""


@pytest.mark.long  # the whole of each mission, 8 variants: minutes a mission
@pytest.mark.parametrize("mission", MISSIONS)
def test_mission_completes_nominally_with_every_controller_on_both_plants(
        fmu_dir, tmp_path, mission):
    key = mission.removeprefix("mission_")
    collect = _benchmark(key)["metrics"]["collect"]
    rows, summary = _run_campaign(fmu_dir, tmp_path, NOMINAL.format(
        mission=mission, base=SCENARIOS / f"{mission}.toml", variants=_variant_tables(key),
        collect=json.dumps(collect)))
    labels = [f"{p}/{c}" for p in PLANTS for c in CONTROLLERS]
    assert [r["variant"] for r in rows] == labels
    for r in rows:
        assert r["status"] == "completed", (r["variant"], r["reason"])
        assert np.isfinite(r["errors.depth.rms"]), r["variant"]
        if mission == "mission_survey" and r["variant"] != "RemusFossenPlant/computed-torque":
            assert np.isfinite(r["paths.survey.completion_time"]), r["variant"]
    by = {r["variant"]: r for r in rows}
    rbf = by["RemusPlant/rbf-smc"]
    if mission == "mission_survey":  # the survey goal, met with margin without current
        assert rbf["paths.survey.rms"] < 0.5 and rbf["errors.depth.rms"] < 0.1
        # computed torque on its Prestero model flies Fossen's stable hull with too little
        # rudder (no integral action): wide turns, the survey not done in 700 s (README)
        assert np.isnan(by["RemusFossenPlant/computed-torque"]["paths.survey.completion_time"])
    elif mission == "mission_helix":
        assert rbf["circles.helix.rms"] < 0.5 and rbf["settling.depth.settling_time"] < 260
    else:
        assert rbf["settling.depth.settling_time"] < 60
        assert rbf["settling.heading.settling_time"] < 60


REDUCED = {"survey": 120.0, "helix": 100.0, "depth_heading": 60.0}


@pytest.mark.parametrize("key", sorted(REDUCED))
def test_benchmark_campaign_runs_at_reduced_size(fmu_dir, tmp_path, key):
    """The shipped file with runs = 2 and the first part of the mission only."""
    text = (SCENARIOS / "campaigns" / f"benchmark_{key}.toml").read_text()
    base = f'base = "../mission_{key}_sensors.toml"'
    assert base in text and "runs = 100" in text
    text = text.replace(base, f'base = "{SCENARIOS / f"mission_{key}_sensors.toml"}"\n'
                              f'set = ["simulation.stop={REDUCED[key]}"]')
    text = text.replace("runs = 100", "runs = 2")
    rows, summary = _run_campaign(fmu_dir, tmp_path, text)
    assert len(rows) == 2 * len(PLANTS) * len(CONTROLLERS)
    bad = [(r["run"], r["variant"], r["reason"]) for r in rows if r["status"] != "completed"]
    assert not bad
    # each plant draws its own coefficients: Prestero's rows carry no Fossen coefficient
    pres = next(r for r in rows if r["variant"] == "RemusPlant/rbf-smc")
    assert np.isfinite(pres["plant.X_udot"]) and pres["plant.X_udot"] != 1.0
    assert (tmp_path / "out" / "traces.parquet").is_file()
    assert set(summary["variants"]) == {f"{p}/{c}" for p in PLANTS for c in CONTROLLERS}
