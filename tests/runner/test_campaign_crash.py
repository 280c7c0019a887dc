"""A worker that dies: the local pool is replaced, the lost runs are redone, a run that kills
its worker twice is recorded as ``crashed`` and the campaign goes on (docs/campaigns.md)."""

from __future__ import annotations

import json
import math

import pyarrow.parquet as pq
import pytest
from worker_deaths import ALWAYS, ENV, ONCE

from remus_cosim.runner.cli import main

pytestmark = pytest.mark.slow  # a new pool of spawned workers after each death

LEVELS = [float(x) for x in range(8)]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_run_that_kills_its_worker_twice_is_crashed_and_the_campaign_goes_on(
        tmp_path, monkeypatch, capsys, workers):
    deaths = tmp_path / "deaths"
    deaths.mkdir()
    monkeypatch.setenv(ENV, str(deaths))
    path = tmp_path / "deaths.toml"
    path.write_text('schema_version = 1\nfunction = "worker_deaths:die_on"\nseed = 1\n'
                    f'sampler = "grid"\n[factors]\nx = {LEVELS}\n[metrics]\ncollect = ["y"]\n')
    out = tmp_path / "out"
    status = main(["campaign", str(path), "--out", str(out), "--workers", str(workers),
                   "--quiet", "--no-report", "--allow-function", "worker_deaths:die_on"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert (deaths / "died_once").exists()  # the run of x = 4 did kill a worker once
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["status"] == "completed" and meta["done"] == len(LEVELS)
    rows = pq.read_table(out / "runs.parquet").to_pylist()
    assert [r["x"] for r in rows] == LEVELS
    by_x = {r["x"]: r for r in rows}
    crashed = by_x[ALWAYS]
    assert crashed["status"] == "crashed"
    assert "the worker died twice" in crashed["reason"]
    assert math.isnan(crashed["y"])  # no value
    # every other run completed with its value, the one that died once among them:
    # no run is blamed for a death it only shared a pool with
    for x in LEVELS:
        if x != ALWAYS:
            assert (by_x[x]["status"], by_x[x]["y"]) == ("completed", x), by_x[x]
    assert by_x[ONCE]["status"] == "completed"
    # each run committed once
    assert (out / "journal.jsonl").read_bytes().count(b"\n") == len(LEVELS)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["variants"]["function"]["statuses"] == {"completed": 7, "crashed": 1}
