"""`remus-cosim run` under faults: signals, SIGKILL, a shared or unusable --out, a full disk.

Each case runs the real CLI in a subprocess with the real FMUs and judges
the result folder. Quiet, a paper_steering run takes ~3 s here; the
timeouts are generous (a loaded 2-core machine ran the suite 4x slower) and
a timed-out process reports its output.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from remus_cosim.fmus.testing import built_fmus
from remus_cosim.runner.master import read_csv

pytestmark = [pytest.mark.e2e, pytest.mark.fmu]

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
TIMEOUT = 300  # s; a run here takes 2-5 s quiet


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return next(iter(built_fmus(tmp_path_factory.mktemp("fmus")).values())).parent


def _cmd(fmu_dir, out, *extra, scenario="paper_steering"):
    return [sys.executable, "-m", "remus_cosim.runner.cli", "run",
            str(SCENARIOS / f"{scenario}.toml"), "--out", str(out), "--fmu-dir", str(fmu_dir),
            "--no-plots", *extra]


def _start_and_wait_for_steps(cmd):
    """Start a run and return once its progress line shows simulated time (the loop runs)."""
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen = b""
    deadline = time.monotonic() + TIMEOUT
    while b"t=" not in seen:
        chunk = p.stderr.read(1)
        assert chunk and time.monotonic() < deadline, seen.decode(errors="replace")
        seen += chunk
    return p, seen


def _finish(p, seen=b""):
    try:
        out, err = p.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
        pytest.fail(f"no exit after {TIMEOUT} s; stderr: {(seen + err).decode()[-2000:]}")
    return out.decode(errors="replace"), (seen + err).decode(errors="replace")


def _run(cmd, **kw):
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT, **kw)
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"no exit after {TIMEOUT} s; stderr: {e.stderr!r}"[-2000:])


def _meta(out: Path) -> dict:
    return json.loads((out / "run.json").read_text())


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP", "SIGINT"])
def test_a_stop_signal_ends_the_run_cleanly(fmu_dir, tmp_path, sig):
    p, seen = _start_and_wait_for_steps(_cmd(fmu_dir, tmp_path))
    p.send_signal(getattr(signal, sig))
    _, err = _finish(p, seen)
    label = "Ctrl-C" if sig == "SIGINT" else sig
    assert p.returncode == 130, err
    assert f"interrupted: {label} at t = " in err and "Traceback" not in err
    cols, data = read_csv(tmp_path / "results.csv")
    meta = _meta(tmp_path)
    assert meta["status"] == "interrupted" and meta["signals"] == [sig]
    assert 1 < data.shape[0] == meta["rows"] < 10001
    assert data[-1, 0] <= meta["t_end"] + 1e-9
    assert not (tmp_path / "results.csv.part").exists()


@pytest.mark.parametrize("gap", [0.0, 0.01, 0.05, 0.2])
def test_a_second_ctrl_c_shortly_after_corrupts_nothing(fmu_dir, tmp_path, gap):
    """The second signal lands during the stop, while the files are written, or after."""
    p, seen = _start_and_wait_for_steps(_cmd(fmu_dir, tmp_path))
    p.send_signal(signal.SIGINT)
    time.sleep(gap)
    p.send_signal(signal.SIGINT)
    _, err = _finish(p, seen)
    assert p.returncode == 130, err
    assert "Traceback" not in err
    meta = _meta(tmp_path)  # complete JSON, final status
    assert meta["status"] == "interrupted" and meta["signals"][0] == "SIGINT"
    text = (tmp_path / "results.csv").read_text()
    assert text.endswith("\n")
    _, data = read_csv(tmp_path / "results.csv")
    assert data.shape[0] == meta["rows"]


def test_a_second_signal_while_the_results_are_written(fmu_dir, tmp_path, monkeypatch):
    """In-process, so the second signal lands exactly in the finishing phase."""
    import remus_cosim.analysis.metrics as metrics_module
    from remus_cosim.runner.master import Callback
    from remus_cosim.runner.run import run_scenario
    from remus_cosim.scenarios.schema import load_scenario

    real = metrics_module.compute_metrics

    def compute_with_a_signal(*a, **kw):
        os.kill(os.getpid(), signal.SIGTERM)  # while finishing: noted, nothing cut
        return real(*a, **kw)

    monkeypatch.setattr(metrics_module, "compute_metrics", compute_with_a_signal)
    sc = load_scenario(SCENARIOS / "paper_diving.toml", fmu_dir=fmu_dir)
    first = Callback(lambda m, k, t: k == 300 and os.kill(os.getpid(), signal.SIGINT))
    result, _ = run_scenario(sc, tmp_path, progress=False, plots=False, observers=[first])
    meta = _meta(tmp_path)
    assert result.status == meta["status"] == "interrupted"
    assert meta["signals"] == ["SIGINT", "SIGTERM"]
    # the stop comes at the boundary after step 300
    assert meta["steps_done"] == 300 and meta["rows"] == 301
    _, data = read_csv(tmp_path / "results.csv")
    assert data.shape[0] == 301 and data[-1, 0] == pytest.approx(3.0)


def test_after_sigkill_a_readable_prefix_and_run_json_says_running(fmu_dir, tmp_path):
    p, seen = _start_and_wait_for_steps(_cmd(fmu_dir, tmp_path))
    time.sleep(0.5)  # a few blocks (one per simulated second) are flushed
    p.kill()
    _finish(p, seen)
    assert p.returncode == -signal.SIGKILL
    assert _meta(tmp_path)["status"] == "running"
    cols, data = read_csv(tmp_path / "results.csv.part")
    # whole blocks of one simulated second (100 rows) after the row at t = 0
    assert data.shape[0] >= 101 and (data.shape[0] - 1) % 100 == 0
    assert data[0, 0] == 0.0
    plot = _run([sys.executable, "-m", "remus_cosim.runner.cli", "plot", str(tmp_path)])
    assert plot.returncode == 2 and "Traceback" not in plot.stderr
    assert "the run did not finish (run.json still says 'running'" in plot.stderr
    assert f"results.csv.part holds {data.shape[0]} rows" in plot.stderr
    # and a new run into that folder needs --force (it holds a run)
    again = _run(_cmd(fmu_dir, tmp_path, "--quiet"))
    assert again.returncode == 2 and "already holds a run" in again.stderr


def test_two_runs_into_one_folder_at_once(fmu_dir, tmp_path):
    p, seen = _start_and_wait_for_steps(_cmd(fmu_dir, tmp_path))
    second = _run(_cmd(fmu_dir, tmp_path, "--quiet", "--force"))
    _, err = _finish(p, seen)
    assert p.returncode == 0, err
    assert second.returncode == 2 and "Traceback" not in second.stderr
    assert "another run is writing into this folder (pid " in second.stderr
    assert _meta(tmp_path)["status"] == "completed"


def test_an_old_run_is_kept_unless_force(fmu_dir, tmp_path):
    out = tmp_path / "out"
    first = _run(_cmd(fmu_dir, out, "--quiet", "--set", "simulation.stop=1.0",
                      scenario="paper_diving"))
    assert first.returncode == 0, first.stderr
    (out / "fig08_positions.png").write_bytes(b"an old figure")
    refused = _run(_cmd(fmu_dir, out, "--quiet", scenario="paper_diving"))
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert "already holds a run (scenario 'paper_diving', status 'completed', t = 1.0 s)" \
        in refused.stderr and "--force" in refused.stderr
    assert _meta(out)["t_end"] == 1.0  # untouched
    forced = _run(_cmd(fmu_dir, out, "--quiet", "--force", "--set", "simulation.stop=2.0",
                       scenario="paper_diving"))
    assert forced.returncode == 0, forced.stderr
    assert _meta(out)["t_end"] == 2.0 and not (out / "fig08_positions.png").exists()


def test_out_naming_a_file_fails_before_the_run(fmu_dir, tmp_path):
    f = tmp_path / "results"
    f.write_text("not a folder")
    r = _run(_cmd(fmu_dir, f, "--quiet"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"--out {f}: exists and is not a folder" in r.stderr
    assert "steps to t" not in r.stdout


def _namespace_mount() -> list[str] | None:
    """`unshare` prefix giving a private mount namespace (root or user namespaces)."""
    exe = shutil.which("unshare")
    if exe is None:
        return None
    probe = subprocess.run([exe, "-rm", "true"], capture_output=True)
    return [exe, "-rm"] if probe.returncode == 0 else None


NS = _namespace_mount()
needs_ns = pytest.mark.skipif(NS is None, reason="needs unshare -rm (a private tmpfs mount)")


@needs_ns
def test_read_only_out_fails_before_the_run(fmu_dir, tmp_path):
    mnt = tmp_path / "ro"
    mnt.mkdir()
    script = (f"mount -t tmpfs -o ro,size=1m tmpfs {mnt} && "
              + " ".join(_cmd(fmu_dir, mnt / "out", "--quiet")))
    r = _run([*NS, "sh", "-c", script])
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and "Read-only file system" in r.stderr
    assert f"--out {mnt / 'out'}: cannot create the folder" in r.stderr


@needs_ns
def test_a_full_disk_is_a_clear_error_and_keeps_the_flushed_rows(fmu_dir, tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    out = mnt / "out"
    # 300 kB: the header, run.json and a few seconds of rows, not the 50 s run
    script = (f"mount -t tmpfs -o size=300k tmpfs {mnt} && "
              + " ".join(_cmd(fmu_dir, out, "--quiet", scenario="paper_diving"))
              + f"; echo rc=$?; cat {out}/run.json; echo '<<csv'; cat {out}/results.csv")
    r = _run([*NS, "sh", "-c", script])
    stdout = r.stdout
    assert "rc=1" in stdout, r.stderr
    assert "Traceback" not in r.stderr
    assert "No space left on device (disk full)" in r.stderr
    meta_text, csv_text = stdout.split("rc=1\n", 1)[1].split("<<csv\n")
    meta = json.loads(meta_text)
    assert meta["status"] == "failed" and "disk full" in meta["message"]
    lines = csv_text.splitlines()
    assert csv_text.endswith("\n") and len(lines) - 1 == meta["rows"] > 100
    assert all(len(line.split(",")) == len(lines[0].split(",")) for line in lines)
    assert f"partial results ({meta['rows']} rows," in r.stderr


def test_env_has_no_leftover_lock_holder(tmp_path):
    """The lock is the kernel's: a dead process holds nothing (no stale-lock clean-up)."""
    from remus_cosim.runner.results_io import claim_out_dir

    code = ("import os, sys; from remus_cosim.runner.results_io import claim_out_dir; "
            f"claim_out_dir({str(tmp_path / 'o')!r}); os._exit(0)")
    assert subprocess.run([sys.executable, "-c", code], timeout=TIMEOUT).returncode == 0
    claim_out_dir(tmp_path / "o").release()
    assert os.path.exists(tmp_path / "o" / ".remus-cosim.lock")


def test_a_signal_during_start_up(fmu_dir, tmp_path, monkeypatch, capsys):
    import remus_cosim.runner.run as run_module
    from remus_cosim.runner.cli import main

    real = run_module.load_scenario

    def slow_load(*a, **kw):
        os.kill(os.getpid(), signal.SIGTERM)  # arrives while the scenario is being loaded
        return real(*a, **kw)

    monkeypatch.setattr(run_module, "load_scenario", slow_load)
    out = tmp_path / "out"
    status = main(["run", str(SCENARIOS / "paper_diving.toml"), "--out", str(out),
                   "--fmu-dir", str(fmu_dir), "--quiet", "--no-plots"])
    err = capsys.readouterr().err
    assert status == 130
    assert "interrupted (SIGTERM) during start-up, before the first step; nothing was run" in err
    assert "Traceback" not in err and not out.exists()


def test_ctrl_c_while_drawing_the_figures(fmu_dir, tmp_path, monkeypatch, capsys):
    import remus_cosim.analysis.plots as plots_module
    from remus_cosim.runner.cli import main

    def plot_and_interrupt(folder, say=None):
        os.kill(os.getpid(), signal.SIGINT)
        raise AssertionError("the signal should have interrupted the plotting")

    monkeypatch.setattr(plots_module, "plot_result_dir", plot_and_interrupt)
    status = main(["run", str(SCENARIOS / "paper_diving.toml"), "--out", str(tmp_path),
                   "--fmu-dir", str(fmu_dir), "--quiet", "--set", "simulation.stop=1.0"])
    err = capsys.readouterr().err
    assert status == 130 and "Traceback" not in err
    assert "interrupted (Ctrl-C) while drawing the figures; the simulation completed" in err
    meta = _meta(tmp_path)
    assert meta["status"] == "interrupted" and meta["figures"] == "incomplete"
    assert meta["steps_done"] == 100
    _, data = read_csv(tmp_path / "results.csv")
    assert data.shape[0] == 101
