"""The campaign's result folder: an append-only journal, and the tables made from it.

Each finished (run, variant) is one JSON line of ``journal.jsonl``, written
and fsync'ed as it arrives, never rewritten: a campaign stopped by Ctrl-C,
SIGTERM or SIGKILL keeps every finished run, and ``--resume`` reads the
journal to skip them (a last line cut by SIGKILL is dropped and redone).
``runs.parquet`` and ``traces.parquet`` are rebuilt from the journal, rows
sorted by (run, variant), and renamed into place atomically, so a resumed
campaign ends with the same bytes as an uninterrupted one.

``campaign.json`` says what the folder holds: the campaign, its
fingerprint, status (``running``, ``completed``, ``interrupted``), counts
and timings (timings live only here, never in the tables).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .campaign_spec import CampaignPlan

JOURNAL = "journal.jsonl"
META = "campaign.json"
LOCK = ".campaign.lock"


class StoreError(RuntimeError):
    """The output folder cannot be used; the message says why (exit status 2)."""


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:  # a full disk: no half-written temporary left, the file named
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OSError(e.errno, f"cannot write {path}: {e.strerror}") from None


class CampaignStore:
    """One campaign's output folder (see the module docstring)."""

    def __init__(self, out: str | Path, plan: CampaignPlan, *, resume: bool = False,
                 force: bool = False):
        self.out = Path(out)
        self.plan = plan
        self.fingerprint = plan.fingerprint()
        self._lock_fd: int | None = None
        self._journal = None
        try:
            self._prepare(resume, force)
        except BaseException:
            self.close()  # the lock goes with the refusal
            raise
        self._journal = open(self.out / JOURNAL, "a", encoding="utf-8")  # noqa: SIM115

    # ------------------------------------------------------------------ folder policy
    def _prepare(self, resume: bool, force: bool) -> None:
        out = self.out
        if out.exists() and not out.is_dir():
            raise StoreError(f"{out}: exists and is not a folder")
        if resume and not out.exists():  # never made here: there is nothing to continue
            raise StoreError(f"{out}: --resume, but the folder does not exist: nothing to "
                             "resume")
        try:
            out.mkdir(parents=True, exist_ok=True)
            probe = out / ".write-test"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as e:
            raise StoreError(f"{out}: cannot write there ({e.strerror})") from None
        self._lock()
        meta_path = out / META
        if resume:
            if not meta_path.exists():
                raise StoreError(f"{out}: --resume, but no campaign.json: nothing to resume")
            try:
                meta = json.loads(meta_path.read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
                raise StoreError(f"{meta_path}: cannot be read as a campaign's metadata ({e}); "
                                 "it is damaged: start again in another --out") from None
            if not isinstance(meta, dict):
                raise StoreError(f"{meta_path}: not a campaign's metadata")
            if meta.get("fingerprint") != self.fingerprint:
                raise StoreError(
                    f"{out}: holds campaign {meta.get('name')!r} with fingerprint "
                    f"{meta.get('fingerprint')}, not this one ({self.fingerprint}): the file, "
                    "its base scenario or the FMUs changed; resume needs the same campaign")
            self._repair_journal()
            self._check_journal()
            return
        existing = [p for p in out.iterdir() if p.name != LOCK]
        if existing and not force:
            raise StoreError(f"{out}: not empty ({len(existing)} entries, e.g. "
                             f"{existing[0].name}); use --resume to continue the campaign "
                             "there, --force to clear it, or another --out")
        if force:
            import shutil

            for p in existing:
                shutil.rmtree(p) if p.is_dir() else p.unlink()

    def _lock(self) -> None:
        import fcntl

        fd = os.open(self.out / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise StoreError(f"{self.out}: another campaign is writing there (lock held)") \
                from None
        self._lock_fd = fd

    def _repair_journal(self) -> None:
        """Cut a last line left incomplete by a kill, so appending stays line-aligned."""
        path = self.out / JOURNAL
        if not path.exists():
            return
        data = path.read_bytes()
        end = data.rfind(b"\n") + 1
        if end != len(data):
            with open(path, "r+b") as f:
                f.truncate(end)

    def _check_journal(self) -> None:
        """Every complete line a row of this campaign; else refuse to resume (a damaged
        journal would drop or double runs silently)."""
        path = self.out / JOURNAL
        if not path.exists():
            return
        n_runs, n_variants = self.plan.n_runs, len(self.plan.labels)
        with open(path, "rb") as f:
            for i, raw in enumerate(f, 1):
                try:
                    row = json.loads(raw)
                    ok = (isinstance(row, dict) and type(row.get("run")) is int
                          and type(row.get("variant")) is int)
                except (UnicodeDecodeError, json.JSONDecodeError):
                    ok, row = False, None
                if not ok:
                    raise StoreError(f"{path}: line {i} is not a journal row; the journal is "
                                     "damaged: start again in another --out (or --force)")
                if not (0 <= row["run"] < n_runs and 0 <= row["variant"] < n_variants):
                    raise StoreError(f"{path}: line {i}: run {row['run']}, variant "
                                     f"{row['variant']} is not one of this campaign's "
                                     f"{n_runs} runs x {n_variants} variants; the journal is "
                                     "not this campaign's")

    # ------------------------------------------------------------------ journal
    def done(self) -> set[tuple[int, int]]:
        """The (run, variant) pairs already in the journal."""
        return {(r["run"], r["variant"]) for r in self.rows()}

    def rows(self):
        path = self.out / JOURNAL
        if not path.exists():
            return
        with open(path, encoding="utf-8") as f:
            for line in f:
                if not line.endswith("\n"):
                    break  # cut by a kill: redone on resume
                yield json.loads(line)

    def append(self, row: dict) -> None:
        row = {k: v for k, v in row.items() if k != "result"}
        try:
            self._journal.write(json.dumps(row, separators=(",", ":")) + "\n")
            self._journal.flush()
            os.fsync(self._journal.fileno())
        except OSError as e:  # a full disk: say which file
            raise OSError(e.errno, f"cannot write {self.out / JOURNAL}: {e.strerror}") \
                from None

    def save_result(self, row: dict) -> None:
        """``runs/<run>_<variant>/results.csv`` for --save-runs."""
        res = row.get("result")
        if res is None:
            return
        d = self.out / "runs" / f"{row['run']:06d}_{_safe(self.plan.labels[row['variant']])}"
        d.mkdir(parents=True, exist_ok=True)
        header = ",".join(["time", *res["columns"]])
        lines = [header] + [",".join(repr(float(x)) for x in r) for r in res["table"]]
        _atomic_write(d / "results.csv", ("\n".join(lines) + "\n").encode())

    # ------------------------------------------------------------------ metadata
    def write_meta(self, status: str, **extra: Any) -> None:
        from .run import _versions

        plan = self.plan
        meta = {"name": plan.name, "source": plan.source, "fingerprint": self.fingerprint,
                "status": status, "runs": plan.n_runs, "variants": list(plan.labels),
                "pairs": plan.n_runs * len(plan.labels),
                "campaign": plan.campaign.model_dump(mode="json", by_alias=True),
                "fmus": plan.fmu_paths, "versions": _versions(), **extra}
        _atomic_write(self.out / META, (json.dumps(meta, indent=2) + "\n").encode())

    def close(self) -> None:
        if self._journal is not None:
            with contextlib.suppress(OSError):
                self._journal.close()
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    # ------------------------------------------------------------------ tables
    def tables(self):
        """(runs, traces) as pyarrow Tables, rows sorted by (run, variant), duplicates dropped."""
        import pyarrow as pa

        plan = self.plan
        by_key: dict[tuple[int, int], dict] = {}
        for r in self.rows():
            by_key.setdefault((r["run"], r["variant"]), r)  # the first record of a pair wins
        keys = sorted(by_key)
        rows = [by_key[k] for k in keys]
        cols: dict[str, Any] = {
            "run": pa.array([r["run"] for r in rows], pa.int64()),
            "variant": pa.array([plan.labels[r["variant"]] for r in rows], pa.string()),
            "status": pa.array([r["status"] for r in rows], pa.string()),
            "reason": pa.array([r["reason"] for r in rows], pa.string()),
        }
        for j, f in enumerate(plan.factors):
            # NaN (null for Integers) where the variant's FMU has no such coefficient
            vals = [float(plan.design[r["run"], j]) if f.applies_to(r["variant"]) else math.nan
                    for r in rows]
            if f.is_seed or f.vtype == "Integer":
                cols[f.name] = pa.array([None if v != v else int(v) for v in vals], pa.int64())
            else:
                cols[f.name] = pa.array(vals, pa.float64())
        for k, name in enumerate(plan.metric_names):
            cols[name] = pa.array([_f(r["metrics"][k]) for r in rows], pa.float64())
        criteria = plan.campaign.metrics.pass_
        if criteria:
            cols["pass"] = pa.array([_passes(plan, r) for r in rows], pa.bool_())
        runs = pa.table(cols)
        t_cols: dict[str, list] = {"run": [], "variant": [], "t": []}
        for s in plan.trace_signals:
            t_cols[s] = []
        for r in rows:
            tr = r.get("trace")
            if not tr:
                continue
            n = len(tr["t"])
            t_cols["run"] += [r["run"]] * n
            t_cols["variant"] += [plan.labels[r["variant"]]] * n
            t_cols["t"] += tr["t"]
            for s in plan.trace_signals:
                t_cols[s] += [_f(x) for x in tr[s]]
        traces = pa.table({"run": pa.array(t_cols["run"], pa.int64()),
                           "variant": pa.array(t_cols["variant"], pa.string()),
                           **{k: pa.array(v, pa.float64()) for k, v in t_cols.items()
                              if k not in ("run", "variant")}})
        return runs, traces

    def write_tables(self):
        import pyarrow.parquet as pq

        runs, traces = self.tables()
        for name, table in (("runs.parquet", runs), ("traces.parquet", traces)):
            tmp = self.out / f".{name}.tmp"
            pq.write_table(table, tmp, compression="zstd")
            os.replace(tmp, self.out / name)
        return runs, traces


def _f(x) -> float:
    return math.nan if x is None else float(x)


def _passes(plan: CampaignPlan, row: dict) -> bool:
    if row["status"] != "completed":
        return False
    for name, crit in plan.campaign.metrics.pass_.items():
        v = _f(row["metrics"][plan.metric_names.index(name)])
        if not np.isfinite(v):
            return False  # e.g. never settled
        if crit.min is not None and v < crit.min:
            return False
        if crit.max is not None and v > crit.max:
            return False
    return True


def _safe(label: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in label)
