"""Crash-safe result folders: claim, stream, finish. Shared by ``run`` and campaigns.

What a result folder promises, whatever happens to the process:

- **Claimed first** (:func:`claim_out_dir`): ``--out`` must be a folder we
  can write into (checked by writing a probe file, before any simulation);
  one holding another run is refused unless ``force`` (which clears it); a
  lock (``flock`` on ``.remus-cosim.lock``, released by the kernel when the
  process dies) keeps two runs out of one folder. Problems raise
  :class:`OutDirError` (the CLI prints it and exits 2).
- **run.json first** (:class:`RunRecord`): written with status
  ``"running"`` (and the pid) before the first step, replaced at the end by
  ``"completed"``, ``"interrupted"`` or ``"failed"`` with the step and time
  reached. Every write goes to a temporary name and is renamed into place,
  so run.json is always complete JSON. After SIGKILL it still says
  ``"running"``: :func:`unfinished_message` tells a later reader so.
- **Rows as the run goes** (:class:`CsvStream`, fed by :class:`StreamRows`):
  rows go to ``results.csv.part`` in blocks of whole lines, flushed to the
  OS at each block (about one simulated second); at the end the file is
  renamed to ``results.csv``. After a kill the ``.part`` file holds a
  readable prefix (:func:`read_rows` drops a cut last line). A write error
  (disk full) truncates the file back to the last whole block and stops the
  run with a message; what was flushed stays readable.
- **Signals** (:class:`SignalGuard`): SIGINT, SIGTERM and SIGHUP end a run
  the same way. During the simulation a signal asks the master to stop at
  the next step boundary (a third one interrupts at once); while the results
  are being written, further signals are only noted, so nothing is cut;
  during start-up and plotting a signal interrupts at once
  (KeyboardInterrupt), and the caller reports it.

Typical use (see ``runner.run.run_scenario``)::

    with claim_out_dir(out, force=force) as folder, SignalGuard() as signals:
        record = RunRecord(folder.path, meta)          # run.json: running
        stream = CsvStream(folder.path / "results.csv", columns)
        ... master.run(observers=[StreamRows(stream, every)]) ...
        stream.close()                                  # -> results.csv
        record.finish(status, steps_done=..., t_end=...)
"""

from __future__ import annotations

import errno
import fcntl
import io
import json
import math
import os
import shutil
import signal
import threading
from contextlib import suppress
from pathlib import Path
from typing import Any

import numpy as np

LOCK_NAME = ".remus-cosim.lock"
RUN_JSON = "run.json"
RESULTS = "results.csv"
PART = ".part"
STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP")
                     if hasattr(signal, n))


class OutDirError(Exception):
    """``--out`` cannot be used: the message says why and what to do."""


# --------------------------------------------------------------------------
# the output folder


class OutDir:
    """A claimed result folder; the lock is held until :meth:`release` (or exit)."""

    def __init__(self, path: Path, lock_fd: int):
        self.path = path
        self._fd: int | None = lock_fd

    def release(self) -> None:
        if self._fd is not None:
            with suppress(OSError):
                os.close(self._fd)  # closing drops the flock
            self._fd = None

    def __enter__(self) -> OutDir:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def holds_a_run(path: Path) -> bool:
    """A run.json or results file here or one level down (a sweep's folders)."""
    names = (RUN_JSON, RESULTS, RESULTS + PART)
    if any((path / n).exists() for n in names):
        return True
    return any(d.is_dir() and any((d / n).exists() for n in names) for d in path.iterdir())


def claim_out_dir(path: str | Path, *, force: bool = False) -> OutDir:
    """Create (if needed), check, lock and (with ``force``) clear a result folder.

    Raises :class:`OutDirError` when ``path`` is a file, cannot be created or
    written, is locked by another run, holds another run and ``force`` is
    false, or is not empty and holds no run (never cleared: it may be anything).
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutDirError(f"--out {p}: exists and is not a folder; choose a folder name")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutDirError(f"--out {p}: cannot create the folder: {e.strerror}") from None
    try:
        fd = os.open(p / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as e:
        raise OutDirError(f"--out {p}: cannot write into the folder: {e.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise OutDirError(f"--out {p}: another run is writing into this folder "
                          f"({_lock_owner(p)}); wait for it or choose another --out") from None
    claimed = OutDir(p, fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        _probe_writable(p)
        others = [q for q in p.iterdir() if q.name != LOCK_NAME]
        if others and not holds_a_run(p):
            raise OutDirError(f"--out {p}: the folder is not empty and holds no run "
                              f"({', '.join(sorted(q.name for q in others)[:5])}); "
                              "choose an empty or new folder")
        if others and not force:
            raise OutDirError(f"--out {p}: already holds a run ({describe_run(p)}); "
                              "pass --force to replace it, or choose another --out")
        for q in others:
            if q.is_dir() and not q.is_symlink():
                shutil.rmtree(q)
            else:
                q.unlink()
    except OutDirError:
        claimed.release()
        raise
    except OSError as e:
        claimed.release()
        raise OutDirError(f"--out {p}: cannot prepare the folder: {e}") from None
    return claimed


def _probe_writable(p: Path) -> None:
    probe = p / f".write-probe-{os.getpid()}"
    try:
        with open(probe, "wb") as f:
            f.write(b"x" * 4096)
            f.flush()
            os.fsync(f.fileno())
    except OSError as e:
        raise OutDirError(f"--out {p}: cannot write into the folder: {e.strerror}") from None
    finally:
        with suppress(OSError):
            probe.unlink()


def _lock_owner(p: Path) -> str:
    with suppress(OSError, ValueError):
        pid = int((p / LOCK_NAME).read_text().split()[0])
        return f"pid {pid}"
    return "another process"


def read_run_json(path: str | Path) -> dict | None:
    """run.json of a result folder, or None if there is none or it is unreadable."""
    try:
        return json.loads((Path(path) / RUN_JSON).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def describe_run(path: Path) -> str:
    meta = read_run_json(path)
    if meta is None:
        return "results without a readable run.json"
    t_end = meta.get("t_end")
    # a run killed before its end has no t_end yet (run.json still says 'running')
    reached = (f"t = {t_end!r} s" if isinstance(t_end, int | float) else
               "killed or still running, no end time" if meta.get("status") == "running"
               else "no end time")
    return (f"scenario {meta.get('scenario_name')!r}, status {meta.get('status')!r}, "
            f"{reached}")


def unfinished_message(path: str | Path) -> str | None:
    """What a reader of ``path`` must know if its run did not finish, else None."""
    p = Path(path)
    meta = read_run_json(p)
    if meta is None or meta.get("status") != "running":
        return None
    part = p / (RESULTS + PART)
    rows = ""
    if part.exists():
        _, data = read_rows(part)
        rows = (f"; {part.name} holds {len(data)} rows up to t = {data[-1, 0]:.10g} s"
                if len(data) else f"; {part.name} holds no rows")
    return (f"{p}: the run did not finish (run.json still says 'running', pid "
            f"{meta.get('pid')}; the process was killed or is still going){rows}")


# --------------------------------------------------------------------------
# files


def write_json_atomic(path: str | Path, obj: Any) -> None:
    """Write JSON to a temporary name beside ``path``, then rename it into place."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(json.dumps(_json_safe(obj), indent=2) + "\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _json_safe(x):
    """NaN and inf -> null: the JSON stays strict for other tools."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


class RunRecord:
    """run.json through a run: ``running`` now, the final status at :meth:`finish`."""

    def __init__(self, folder: str | Path, meta: dict[str, Any]):
        self.path = Path(folder) / RUN_JSON
        self.meta = dict(meta, status="running", pid=os.getpid())
        write_json_atomic(self.path, self.meta)

    def finish(self, _status: str, /, **fields: Any) -> None:
        """Replace run.json by its final form (``fields`` may repeat ``status``)."""
        self.meta.update(fields)
        self.meta["status"] = _status
        write_json_atomic(self.path, self.meta)


class CsvStream:
    """A CSV (``time`` + columns, 17 significant digits) written in blocks of whole rows.

    Rows go to ``<name>.part``; :meth:`close` renames it to ``<name>``. A failed
    write (disk full) truncates the file to the last whole block, sets
    :attr:`error` and drops later rows; the caller stops the run.
    """

    def __init__(self, path: str | Path, columns: list[str]):
        self.final = Path(path)
        self.part = self.final.with_name(self.final.name + PART)
        self._f = open(self.part, "wb")  # noqa: SIM115 - closed in close()
        self.rows = 0
        self.error: str | None = None
        self._good = 0  # bytes known to be whole rows on disk
        self._write(("time," + ",".join(columns) + "\n").encode())

    def _write(self, data: bytes) -> bool:
        if self.error is not None:
            return False
        try:
            self._f.write(data)
            self._f.flush()
        except OSError as e:
            self.error = (f"cannot write {self.part}: {e.strerror or e}"
                          + (" (disk full)" if e.errno in (errno.ENOSPC, errno.EDQUOT) else ""))
            with suppress(OSError):
                # drop the cut block: keep whole rows only
                self._f = _reopen_truncated(self._f, self.part, self._good)
            return False
        self._good += len(data)
        return True

    def write(self, times: np.ndarray, values: np.ndarray) -> bool:
        """Append rows (one block); False if the file could not take them."""
        if len(times) == 0:
            return self.error is None
        buf = io.BytesIO()
        np.savetxt(buf, np.column_stack([times, values]), delimiter=",", fmt="%.17g")
        ok = self._write(buf.getvalue())
        if ok:
            self.rows += len(times)
        return ok

    def close(self) -> Path:
        """Sync, close and rename into place (also after an error: whole rows only)."""
        with suppress(OSError):
            self._f.flush()
            os.fsync(self._f.fileno())
        with suppress(OSError):
            self._f.close()
        os.replace(self.part, self.final)
        return self.final


def _reopen_truncated(f, path: Path, size: int):
    with suppress(OSError):
        f.close()
    g = open(path, "r+b")  # noqa: SIM115 - owned by the stream
    g.truncate(size)
    g.seek(size)
    return g


def read_rows(path: str | Path) -> tuple[list[str], np.ndarray]:
    """Read a results CSV (or a ``.part`` left by a killed run): (columns, array, time first).

    A last line without its newline (the process died while writing it) is dropped.
    """
    text = Path(path).read_bytes().decode("utf-8", errors="replace")
    lines = text.split("\n")
    header = lines[0].strip().split(",")
    body = lines[1:-1]  # the last element is "" after a final newline, else a cut row
    if not body:
        return header[1:], np.empty((0, len(header)))
    data = np.loadtxt(body, delimiter=",", ndmin=2)
    return header[1:], data


class StreamRows:
    """Master observer: hands each block of recorded rows to a :class:`CsvStream`.

    ``every`` steps (about one simulated second) and at the end. If the stream
    fails, the master is asked to stop with the stream's message.
    """

    def __init__(self, stream: CsvStream, every: int):
        self.stream = stream
        self.every = max(1, int(every))
        self._done = 0

    def _flush(self, master) -> None:
        times, values = master.recorded(self._done)
        if not self.stream.write(times, values):
            master.request_stop("failed", self.stream.error)
        self._done += len(times)

    def started(self, master) -> None: ...

    def stepped(self, master, k, t) -> None:
        self._flush(master)

    def finished(self, master, result) -> None:
        self._flush(master)


def rows_per_block(step: float, record_every: int) -> int:
    """Master steps per flushed block: about one simulated second, at most 10 000."""
    return max(1, min(10_000, round(1.0 / (step * max(1, record_every))))) * max(1, record_every)


# --------------------------------------------------------------------------
# signals


class SignalGuard:
    """SIGINT, SIGTERM and SIGHUP handled alike, by phase (see the module docstring).

    ``phase`` is ``"start-up"``, ``"simulating"``, ``"finishing"`` or
    ``"plotting"``; set :attr:`master` while simulating. :attr:`received`
    lists the signal names in order. Outside the main thread nothing is installed.
    ``restore=False`` (the command line) ignores the signals after the block, so a
    signal during interpreter shut-down neither prints a traceback nor kills the exit.
    """

    def __init__(self, restore: bool = True):
        self.restore = restore
        self.phase = "start-up"
        self.master = None
        self.received: list[str] = []
        self.runs_done = 0  # runs finished under this guard (a sweep, a campaign)
        self._previous: dict[int, Any] = {}

    @property
    def first(self) -> str | None:
        return self.received[0] if self.received else None

    def _handler(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        self.received.append(name)
        if self.phase == "finishing":
            return  # the results are being written: nothing may cut them
        if self.phase == "simulating" and self.master is not None and len(self.received) < 3:
            # a stop at the next step boundary (milliseconds away): raising here could
            # land inside an FMU's own Python code
            self.master.request_stop("interrupted", _label(self.first))  # "interrupted" once
            return
        raise KeyboardInterrupt(name)

    def __enter__(self) -> SignalGuard:
        if threading.current_thread() is threading.main_thread():
            for s in STOP_SIGNALS:
                self._previous[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        if not self.restore:
            # a process about to exit: ignore later signals (Python's shut-down would put
            # the default handlers back, and a late Ctrl-C would then kill it mid-exit)
            for s in self._previous:
                signal.signal(s, signal.SIG_IGN)
            self._previous.clear()
            return
        for s, h in self._previous.items():
            signal.signal(s, h)
        self._previous.clear()


def _label(name: str) -> str:
    return "Ctrl-C" if name == "SIGINT" else name
