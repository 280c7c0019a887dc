"""Campaigns with the real FMUs: reuse, the local pool, failures, timeouts, kill and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
from campaign_cases import SHORT, write_campaign

from remus_cosim.fmus.testing import built_fmus
from remus_cosim.runner.campaign import run_campaign
from remus_cosim.runner.campaign_spec import load_campaign
from remus_cosim.runner.campaign_store import StoreError
from remus_cosim.runner.campaign_worker import WorkerState
from remus_cosim.runner.cli import main

pytestmark = [pytest.mark.fmu, pytest.mark.slow]


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return next(iter(built_fmus(tmp_path_factory.mktemp("fmus")).values())).parent


@pytest.fixture(scope="module")
def reference(fmu_dir, tmp_path_factory):
    """The short campaign, uninterrupted, on the local pool with 2 workers."""
    d = tmp_path_factory.mktemp("campaign")
    plan = load_campaign(write_campaign(d), fmu_dir=fmu_dir)
    meta = run_campaign(plan, d / "out", workers=2, progress=False)
    assert meta["status"] == "completed"
    return d / "out"


def test_reused_instances_give_the_runs_of_fresh_ones(fmu_dir, tmp_path):
    plan = load_campaign(write_campaign(tmp_path, runs=3), fmu_dir=fmu_dir)
    files = dict(plan.fmu_paths)
    fresh = WorkerState(plan, files)
    try:
        alone = fresh.run_pair(2, 1)
    finally:
        fresh.close()
    reused = WorkerState(plan, files)
    try:
        for run, vi in ((0, 0), (0, 1), (1, 1)):
            reused.run_pair(run, vi)
        slave_ids = [id(s) for s in reused.slaves(1)]
        after = reused.run_pair(2, 1)
        assert [id(s) for s in reused.slaves(1)] == slave_ids  # the same instances
    finally:
        reused.close()
    assert alone["status"] == after["status"] == "completed"
    assert alone["metrics"] == after["metrics"]  # bit for bit
    assert alone["trace"] == after["trace"]
    assert np.isfinite(alone["metrics"]).all()


def test_error_traces_are_the_metric_signals(fmu_dir, tmp_path):
    """error.<name> is analysis.metrics' error signal: a heading error wraps, a depth error
    does not. The vehicle starts at psi = 6 rad with psi_d = 0: wrapped 0.283 rad, not 6."""
    text = SHORT.format(runs=1, sampler="random").replace(
        'set = ["simulation.stop=4.0"]',
        'set = ["simulation.stop=4.0", "plant.eta0=[0, 0, 5, 0, 0, 6.0]"]').replace(
        "every = 0.5", 'every = 0.5\nsignals = ["error.heading", "plant.eta[6]", '
                       '"reference.eta_d[6]", "error.depth", "plant.eta[3]", '
                       '"reference.eta_d[3]"]')
    plan = load_campaign(write_campaign(tmp_path, text), fmu_dir=fmu_dir)
    state = WorkerState(plan, dict(plan.fmu_paths))
    try:
        tr = state.run_pair(0, 0)["trace"]
    finally:
        state.close()
    psi, psi_d = np.array(tr["plant.eta[6]"]), np.array(tr["reference.eta_d[6]"])
    assert psi[0] == 6.0 and psi_d[0] == 0.0
    assert tr["error.heading"][0] == pytest.approx(2 * np.pi - 6.0, abs=1e-12)
    wrapped = np.abs(np.angle(np.exp(1j * (psi_d - psi))))
    np.testing.assert_allclose(tr["error.heading"], wrapped, rtol=0, atol=1e-12)
    z, z_d = np.array(tr["plant.eta[3]"]), np.array(tr["reference.eta_d[3]"])
    np.testing.assert_array_equal(tr["error.depth"], np.abs(z_d - z))


def test_results_files_and_their_content(reference):
    runs = pq.read_table(reference / "runs.parquet")
    assert runs.num_rows == 12
    assert runs.column("run").to_pylist() == [i // 2 for i in range(12)]
    assert runs.column("variant").to_pylist() == ["RbfSmcController", "PidController"] * 6
    assert set(runs.column("status").to_pylist()) == {"completed"}
    for name in ("current.speed", "current.seed", "plant.X_udot", "errors.depth.rms_all",
                 "pass"):
        assert name in runs.column_names, name
    # common random numbers: both variants of a run saw the same sample
    speed = runs.column("current.speed").to_pylist()
    assert speed[0::2] == speed[1::2]
    traces = pq.read_table(reference / "traces.parquet")
    assert traces.num_rows == 12 * 9  # t = 0, 0.5, ..., 4.0
    # default traces: the metrics' error signals, then what the settling metrics watch
    assert traces.column_names == ["run", "variant", "t", "error.depth", "error.heading",
                                   "plant.eta[3]", "plant.eta[6]"]
    summary = json.loads((reference / "summary.json").read_text())
    pair = summary["pairs"][0]
    assert (pair["a"], pair["b"]) == ("RbfSmcController", "PidController")
    assert pair["metrics"]["errors.depth.rms_all"]["n"] == 6
    assert summary["variants"]["PidController"]["pass_rate"] is not None
    meta = json.loads((reference / "campaign.json").read_text())
    assert meta["status"] == "completed" and meta["done"] == 12
    html = (reference / "campaign.html").read_text()
    assert "Paired differences" in html and "data:image/png;base64" in html
    assert list((reference / "figures").glob("envelope_*.png"))


def test_dask_local_cluster_gives_the_same_bytes(fmu_dir, reference, tmp_path):
    plan = load_campaign(write_campaign(tmp_path), fmu_dir=fmu_dir)
    meta = run_campaign(plan, tmp_path / "out", workers=2, scheduler="local", progress=False,
                        report=False)
    assert meta["status"] == "completed"
    for name in ("runs.parquet", "traces.parquet", "summary.json"):
        assert (tmp_path / "out" / name).read_bytes() == (reference / name).read_bytes(), name


def test_one_worker_gives_the_same_bytes(fmu_dir, reference, tmp_path):
    plan = load_campaign(write_campaign(tmp_path), fmu_dir=fmu_dir)
    run_campaign(plan, tmp_path / "out", workers=1, progress=False, report=False)
    assert (tmp_path / "out" / "runs.parquet").read_bytes() == \
        (reference / "runs.parquet").read_bytes()


def test_sigkill_then_resume_equals_an_uninterrupted_campaign(fmu_dir, reference, tmp_path):
    path = write_campaign(tmp_path)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "remus_cosim.runner.cli", "campaign", str(path), "--out",
           str(out), "--fmu-dir", str(fmu_dir), "--workers", "2", "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    journal = out / "journal.jsonl"
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if journal.exists() and journal.read_bytes().count(b"\n") >= 4:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()[1].decode()[-2000:]
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the client and its workers
        proc.wait(timeout=60)
    lines = journal.read_bytes().count(b"\n")
    assert 4 <= lines < 12
    assert json.loads((out / "campaign.json").read_text())["status"] == "running"
    assert main(["campaign", str(path), "--out", str(out), "--fmu-dir", str(fmu_dir),
                 "--resume", "--quiet", "--workers", "2"]) == 0
    assert journal.read_bytes().count(b"\n") == 12  # nothing finished was run again
    for name in ("runs.parquet", "traces.parquet", "summary.json"):
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


def _journal(folder):
    """The journal's records by (run, variant), and its lines in order."""
    lines = (folder / "journal.jsonl").read_text().splitlines(keepends=True)
    return {(r["run"], r["variant"]): line for r, line in
            ((json.loads(line), line) for line in lines)}, lines


def _resumable(reference, out, lines):
    """A folder holding the reference's campaign with ``lines`` as its journal."""
    out.mkdir()
    (out / "campaign.json").write_text((reference / "campaign.json").read_text())
    (out / "journal.jsonl").write_text("".join(lines))
    return out


# an odd, asymmetric subset of the 6 x 2 pairs: one variant of some runs, both of one,
# none of others (keyed by run alone, by variant alone or with the two swapped, the
# resume runs a different set)
SUBSET = [(0, 1), (2, 0), (2, 1), (3, 1), (5, 0)]


def test_resume_from_an_asymmetric_subset_runs_exactly_the_missing_pairs(
        fmu_dir, reference, tmp_path):
    records, _ = _journal(reference)
    out = _resumable(reference, tmp_path / "out", [records[k] for k in SUBSET])
    plan = load_campaign(write_campaign(tmp_path), fmu_dir=fmu_dir)
    meta = run_campaign(plan, out, workers=2, resume=True, progress=False,
                        report=False)
    assert meta["status"] == "completed" and meta["done"] == 12
    after, lines = _journal(out)
    assert len(lines) == 12 and set(after) == set(records)  # each pair once
    assert lines[:len(SUBSET)] == [records[k] for k in SUBSET]  # kept, not redone
    for name in ("runs.parquet", "traces.parquet", "summary.json"):
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


def test_a_pair_recorded_twice_counts_by_its_first_record(fmu_dir, reference, tmp_path):
    records, lines = _journal(reference)
    key = (3, 1)
    other = json.loads(records[key])
    other.update(status="failed", reason="a second record of the pair",
                 metrics=[123.0] * len(other["metrics"]))
    other_line = json.dumps(other, separators=(",", ":")) + "\n"
    plan = load_campaign(write_campaign(tmp_path), fmu_dir=fmu_dir)
    # recorded again after the first: the tables are the reference's
    late = _resumable(reference, tmp_path / "late", [*lines, other_line])
    meta = run_campaign(plan, late, resume=True, progress=False, report=False)
    assert meta["status"] == "completed" and meta["done"] == 12
    for name in ("runs.parquet", "traces.parquet", "summary.json"):
        assert (late / name).read_bytes() == (reference / name).read_bytes(), name
    # the other record first: it is the one in the tables, although the later one completed
    first = _resumable(reference, tmp_path / "first",
                       [other_line, *(ln for k, ln in records.items() if k != key),
                        records[key]])
    meta = run_campaign(plan, first, resume=True, progress=False, report=False)
    assert meta["done"] == 12
    rows = pq.read_table(first / "runs.parquet").to_pylist()
    assert len(rows) == 12
    row = rows[2 * key[0] + key[1]]
    assert (row["run"], row["variant"]) == (3, "PidController")
    assert row["status"] == "failed" and row["errors.depth.rms_all"] == 123.0
    assert (first / "journal.jsonl").read_text().count("\n") == 13  # nothing run or dropped


def test_sigterm_stops_cleanly_and_says_how_to_resume(fmu_dir, tmp_path):
    path = write_campaign(tmp_path, runs=40)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "remus_cosim.runner.cli", "campaign",
                             str(path), "--out", str(out), "--fmu-dir", str(fmu_dir),
                             "--workers", "2", "--quiet", "--no-report"],
                            start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        journal = out / "journal.jsonl"
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if journal.exists() and journal.read_bytes().count(b"\n") >= 2:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["status"] == "interrupted" and 2 <= meta["done"] < 80
    assert pq.read_table(out / "runs.parquet").num_rows == meta["done"]  # readable, partial


def test_terminal_ctrl_c_to_the_process_group_stops_like_one_sigint(fmu_dir, tmp_path):
    # a terminal sends SIGINT to the whole foreground group: the client and its workers
    path = write_campaign(tmp_path, runs=40)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "remus_cosim.runner.cli", "campaign",
                             str(path), "--out", str(out), "--fmu-dir", str(fmu_dir),
                             "--workers", "2", "--quiet", "--no-report"],
                            start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        journal = out / "journal.jsonl"
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if journal.exists() and journal.read_bytes().count(b"\n") >= 2:
                break
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "--resume" in err
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["status"] == "interrupted" and 2 <= meta["done"] < 80
    assert pq.read_table(out / "runs.parquet").num_rows == meta["done"]


def test_failures_and_timeouts_are_recorded_and_the_campaign_goes_on(fmu_dir, tmp_path):
    text = SHORT.format(runs=4, sampler="random").replace(
        '"current.seed" = { dist = "seed" }',
        '"current.seed" = { dist = "seed" }\n"plant.divergence_limit" = [1000.0, 0.5]')
    plan = load_campaign(write_campaign(tmp_path, text), fmu_dir=fmu_dir)
    run_campaign(plan, tmp_path / "out", workers=2, progress=False, report=False)
    runs = pq.read_table(tmp_path / "out" / "runs.parquet").to_pylist()
    by_limit = {}
    for r in runs:
        by_limit.setdefault(r["plant.divergence_limit"], set()).add(r["status"])
    assert by_limit[1000.0] == {"completed"}
    assert by_limit[0.5] == {"failed"}  # |nu[1]| = 1.5 m/s > 0.5 at once
    failed = [r for r in runs if r["status"] == "failed"]
    assert all("divergence_limit" in r["reason"] for r in failed)
    assert all(np.isnan(r["errors.depth.rms_all"]) for r in failed)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    n_failed = sum(1 for r in runs
                   if r["variant"] == "PidController" and r["status"] != "completed")
    assert summary["variants"]["PidController"]["failure_rate"] == n_failed / 4

    slow = SHORT.format(runs=2, sampler="random").replace("seed = 11", "seed = 11\ntimeout = 1e-4")
    plan = load_campaign(write_campaign(tmp_path, slow, name="slow"), fmu_dir=fmu_dir)
    run_campaign(plan, tmp_path / "slow", workers=1, progress=False, report=False)
    rows = pq.read_table(tmp_path / "slow" / "runs.parquet").to_pylist()
    assert {r["status"] for r in rows} == {"timeout"}
    assert all("wall-clock limit" in r["reason"] for r in rows)


def test_output_folder_policy(fmu_dir, reference, tmp_path, capsys):
    path = write_campaign(tmp_path, runs=2)
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "something.txt").write_text("keep me")
    args = ["campaign", str(path), "--fmu-dir", str(fmu_dir), "--quiet", "--no-report"]
    assert main([*args, "--out", str(busy)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (busy / "something.txt").exists()
    # resuming another campaign's folder is refused: the fingerprints differ
    assert main([*args, "--out", str(reference), "--resume"]) == 2
    assert "resume needs the same campaign" in capsys.readouterr().err
    assert main([*args, "--out", str(tmp_path / "nothing"), "--resume"]) == 2
    assert "nothing to resume" in capsys.readouterr().err
    assert not (tmp_path / "nothing").exists()  # refused, and not made
    afile = tmp_path / "a_file"
    afile.write_text("")
    assert main([*args, "--out", str(afile)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main([*args, "--out", str(busy), "--force", "--save-runs"]) == 0
    assert not (busy / "something.txt").exists()
    assert pq.read_table(busy / "runs.parquet").num_rows == 4
    # --save-runs: every run's full result, 0.01 s rows over the 4 s
    csvs = sorted((busy / "runs").glob("*/results.csv"))
    assert [c.parent.name for c in csvs] == ["000000_PidController", "000000_RbfSmcController",
                                            "000001_PidController", "000001_RbfSmcController"]
    lines = csvs[0].read_text().splitlines()
    assert lines[0].startswith("time,") and len(lines) == 1 + 401


def test_a_locked_folder_is_refused(fmu_dir, tmp_path):
    from remus_cosim.runner.campaign_store import CampaignStore

    plan = load_campaign(write_campaign(tmp_path, runs=2), fmu_dir=fmu_dir)
    first = CampaignStore(tmp_path / "out", plan)
    try:
        with pytest.raises(StoreError, match="another campaign is writing there"):
            CampaignStore(tmp_path / "out", plan, resume=True)
    finally:
        first.close()


def test_campaign_bench_prints_its_ratios(fmu_dir, capsys):
    from remus_cosim.runner.campaign_bench import bench_campaign

    lines = []
    figs = bench_campaign(fmu_dir, out=lines.append, runs_per_worker=1, stop=1.0,
                          memory_runs=20)
    text = "\n".join(lines)
    assert "2 workers / 1 worker:" in text and "target >= 1.8" in text
    assert "per-run overhead on a reused worker:" in text and "target <= 5 %" in text
    assert "client memory over 20 runs of 1 s" in text
    assert figs["throughput"][1]["runs"] == figs["throughput"][2]["runs"] == 2
    assert figs["overhead"]["loop_s"] > 0 and figs["overhead"]["rest_s"] > 0
    assert len(figs["memory"]["rss_mb"]) == 3


def test_resume_refuses_a_damaged_journal(fmu_dir, reference, tmp_path, capsys):
    import shutil

    path = write_campaign(tmp_path)
    args = ["campaign", str(path), "--fmu-dir", str(fmu_dir), "--quiet", "--no-report",
            "--workers", "2", "--resume"]
    lines = (reference / "journal.jsonl").read_text().splitlines(keepends=True)
    for case, edit, words in (
            ("a corrupt middle line", lambda ls: ls[:3] + ['{"run": 1, "vari\n'] + ls[4:],
             "line 4 is not a journal row"),
            ("an unknown run index", lambda ls: ls[:5] + [ls[5].replace('"run":', '"run":9', 1)]
             + ls[6:], "line 6: run 9"),
            ("not JSON at all", lambda ls: ["garbage\n"] + ls, "line 1 is not a journal row")):
        out = tmp_path / case.replace(" ", "_")
        shutil.copytree(reference, out)
        (out / "journal.jsonl").write_text("".join(edit(lines)))
        before = (out / "journal.jsonl").read_bytes()
        assert main([*args, "--out", str(out)]) == 2, case
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err, (case, err)
        assert (out / "journal.jsonl").read_bytes() == before  # nothing run, nothing added


def test_a_full_disk_names_the_file_and_leaves_no_temporary(fmu_dir, tmp_path, monkeypatch):
    import errno

    from remus_cosim.runner.campaign_store import JOURNAL, CampaignStore

    plan = load_campaign(write_campaign(tmp_path), fmu_dir=fmu_dir)
    store = CampaignStore(tmp_path / "out", plan)
    try:
        def full(*_a):
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(store._journal, "write", full)
        with pytest.raises(OSError, match=f"cannot write {tmp_path / 'out' / JOURNAL}"):
            store.append({"run": 0, "variant": 0, "status": "completed"})
        monkeypatch.setattr(os, "fsync", full)
        with pytest.raises(OSError, match="cannot write .*campaign.json: No space left"):
            store.write_meta("running")
        assert not list((tmp_path / "out").glob(".*.tmp"))
    finally:
        store.close()
