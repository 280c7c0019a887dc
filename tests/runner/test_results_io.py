"""runner.results_io: the output-folder policy, the streamed CSV, run.json and signals."""

from __future__ import annotations

import errno
import json
import os
import signal

import numpy as np
import pytest

from remus_cosim.runner.results_io import (
    CsvStream,
    OutDirError,
    RunRecord,
    SignalGuard,
    claim_out_dir,
    read_rows,
    rows_per_block,
    unfinished_message,
)


def test_out_naming_a_file_is_refused(tmp_path):
    f = tmp_path / "x"
    f.write_text("hello")
    with pytest.raises(OutDirError, match="exists and is not a folder"):
        claim_out_dir(f)
    assert f.read_text() == "hello"


def test_a_folder_holding_another_run_needs_force(tmp_path):
    (tmp_path / "run.json").write_text(json.dumps({"scenario_name": "old", "status":
                                                   "completed", "t_end": 5.0}))
    (tmp_path / "fig03_path.png").write_bytes(b"old figure")
    with pytest.raises(OutDirError, match=r"already holds a run \(scenario 'old', status "
                                          r"'completed', t = 5.0 s\); pass --force"):
        claim_out_dir(tmp_path)
    assert (tmp_path / "fig03_path.png").exists()
    with claim_out_dir(tmp_path, force=True):
        # cleared first: no old figure stays beside the new results
        assert sorted(p.name for p in tmp_path.iterdir()) == [".remus-cosim.lock"]


def test_a_sweep_folder_counts_as_a_run(tmp_path):
    (tmp_path / "Gamma=5").mkdir()
    (tmp_path / "Gamma=5" / "run.json").write_text("{}")
    with pytest.raises(OutDirError, match="already holds a run"):
        claim_out_dir(tmp_path)


def test_a_non_empty_folder_without_a_run_is_never_cleared(tmp_path):
    (tmp_path / "thesis.tex").write_text("precious")
    for force in (False, True):
        with pytest.raises(OutDirError, match=r"not empty and holds no run \(thesis.tex\)"):
            claim_out_dir(tmp_path, force=force)
    assert (tmp_path / "thesis.tex").read_text() == "precious"


def test_two_runs_cannot_share_a_folder(tmp_path):
    first = claim_out_dir(tmp_path / "out")
    with pytest.raises(OutDirError, match=rf"another run is writing into this folder "
                                          rf"\(pid {os.getpid()}\)"):
        claim_out_dir(tmp_path / "out", force=True)
    first.release()
    claim_out_dir(tmp_path / "out").release()  # free again once released


def test_csv_stream_writes_whole_rows_and_renames_at_the_end(tmp_path):
    s = CsvStream(tmp_path / "results.csv", ["a.x", "b.y"])
    s.write(np.array([0.0, 0.1]), np.array([[1.0, 2.0], [3.0, 1 / 3]]))
    assert not (tmp_path / "results.csv").exists()
    cols, data = read_rows(tmp_path / "results.csv.part")  # readable while running
    assert cols == ["a.x", "b.y"] and data.shape == (2, 3)
    s.write(np.array([0.2]), np.array([[5.0, 6.0]]))
    s.close()
    cols, data = read_rows(tmp_path / "results.csv")
    assert data[:, 0].tolist() == [0.0, 0.1, 0.2]
    assert data[1, 2] == 1 / 3  # 17 digits: exact
    assert not (tmp_path / "results.csv.part").exists()


def test_read_rows_drops_a_cut_last_row(tmp_path):
    p = tmp_path / "results.csv.part"
    p.write_text("time,a\n0,1\n0.1,2\n0.2,3.1415")  # killed while writing the last row
    _, data = read_rows(p)
    assert data.tolist() == [[0.0, 1.0], [0.1, 2.0]]


class _FullDisk:
    """A file that takes ``room`` bytes and then fails like a full disk."""

    def __init__(self, real, room: int):
        self.real, self.room = real, room

    def write(self, b):
        if len(b) > self.room:
            self.real.write(b[: self.room])  # a partial write, as the kernel does
            self.room = 0
            raise OSError(errno.ENOSPC, "No space left on device")
        self.room -= len(b)
        return self.real.write(b)

    def __getattr__(self, name):
        return getattr(self.real, name)


def test_a_full_disk_keeps_the_flushed_rows_readable(tmp_path):
    s = CsvStream(tmp_path / "results.csv", ["a.x"])
    s.write(np.arange(3.0), np.ones((3, 1)))
    s._f = _FullDisk(s._f, room=10)
    assert s.write(np.arange(3.0, 100.0), np.ones((97, 1))) is False
    assert "No space left on device (disk full)" in s.error
    assert s.write(np.array([200.0]), np.ones((1, 1))) is False  # later rows are dropped
    s.close()
    _, data = read_rows(tmp_path / "results.csv")
    assert data[:, 0].tolist() == [0.0, 1.0, 2.0]  # the cut block is gone, whole rows stay
    assert (tmp_path / "results.csv").read_bytes().endswith(b"\n")


def test_run_json_says_running_first_then_the_end(tmp_path):
    r = RunRecord(tmp_path, {"scenario_name": "s", "status": "whatever"})
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["status"] == "running" and meta["pid"] == os.getpid()
    (tmp_path / "results.csv.part").write_text("time,a\n0,1\n0.5,2\n")
    msg = unfinished_message(tmp_path)
    assert "the run did not finish (run.json still says 'running'" in msg
    assert "results.csv.part holds 2 rows up to t = 0.5 s" in msg
    r.finish("interrupted", steps_done=50, t_end=0.5, status="interrupted")
    meta = json.loads((tmp_path / "run.json").read_text())
    assert (meta["status"], meta["steps_done"], meta["t_end"]) == ("interrupted", 50, 0.5)
    assert unfinished_message(tmp_path) is None
    assert not list(tmp_path.glob(".run.json.tmp"))


def test_a_run_json_write_that_fails_half_way_leaves_the_previous_one(tmp_path):
    """The final run.json does not fit under a file-size limit, so its write stops part
    way (EFBIG): the previous, complete run.json is still there."""
    import subprocess
    import sys

    code = (
        "import resource, signal, sys\n"
        "from remus_cosim.runner.results_io import RunRecord\n"
        "rec = RunRecord(sys.argv[1], {'scenario_name': 's'})\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))\n"
        "try:\n"
        "    rec.finish('completed', notes=['x' * 100] * 1000)\n"
        "except OSError as e:\n"
        "    print('refused', e.errno)\n")
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                       text=True, timeout=60)
    assert r.stdout.split() == ["refused", str(errno.EFBIG)], r.stderr
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["status"] == "running" and meta["scenario_name"] == "s"


def test_result_write_csv_is_read_back_exactly(tmp_path):
    """Result.write_csv writes through the run's own CSV writer: every float comes back bit
    for bit (10 significant digits would not: 1/3, 0.1 + 0.2, a subnormal)."""
    import math

    from remus_cosim.runner.master import Result, read_csv

    t = np.array([0.0, 0.1, 0.1 + 0.2, 1.0 / 3.0])
    v = np.array([[math.pi * 1e5, -1e-300], [1.0 / 3.0, 5e-324], [np.nextafter(1.0, 2.0), -0.0],
                  [1e300, 123456789.12345678]])
    spare = np.full((2, 2), np.nan)  # rows the master allocated but did not record
    res = Result(columns=["a.x", "b.y"], time=np.concatenate([t, [9.0, 9.0]]),
                 data=np.vstack([v, spare]), n_rows=4, status="completed", steps_done=3,
                 t_end=t[-1], wall_time=0.0)
    res.write_csv(tmp_path / "r.csv")
    cols, data = read_csv(tmp_path / "r.csv")
    assert cols == ["a.x", "b.y"]
    assert data.shape == (4, 3)
    assert data.tobytes() == np.column_stack([t, v]).tobytes()


def test_rows_per_block_is_about_one_simulated_second():
    assert rows_per_block(0.01, 1) == 100
    assert rows_per_block(0.01, 10) == 100  # recorded every 10th step: still 1 s
    assert rows_per_block(1e-6, 1) == 10_000  # capped
    assert rows_per_block(5.0, 1) == 1


class _Master:
    def __init__(self):
        self.stops = []

    def request_stop(self, status, message):
        self.stops.append((status, message))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_every_stop_signal_is_handled_alike(sig):
    m = _Master()
    with SignalGuard() as g:
        g.phase, g.master = "simulating", m
        os.kill(os.getpid(), sig)
        os.kill(os.getpid(), sig)  # a second one: still a stop at the step boundary
        g.phase = "finishing"
        os.kill(os.getpid(), sig)  # while writing: only noted
        g.phase = "start-up"
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), sig)
    name = signal.Signals(sig).name
    assert g.received == [name] * 4
    label = "Ctrl-C" if name == "SIGINT" else name
    assert m.stops == [("interrupted", label)] * 2  # "interrupted" is the status: said once
    assert signal.getsignal(sig) is not g._handler  # restored


def test_a_killed_run_is_described_without_none(tmp_path):
    from remus_cosim.runner.results_io import describe_run

    (tmp_path / "run.json").write_text(json.dumps({"scenario_name": "x", "status": "running",
                                                   "t_end": None}))
    text = describe_run(tmp_path)
    assert "None" not in text and "killed or still running" in text
