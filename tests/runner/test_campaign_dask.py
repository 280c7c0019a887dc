"""Campaigns on a real Dask cluster: a `dask scheduler` and two `dask worker` processes.

Everything binds to 127.0.0.1 on free ports, every wait is bounded, and the
processes this test starts are stopped (their whole process groups) also
when it fails.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from campaign_cases import write_campaign

from remus_cosim.fmus.testing import built_fmus
from remus_cosim.runner.campaign import run_campaign
from remus_cosim.runner.campaign_spec import load_campaign

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

DASK = str(Path(sys.executable).with_name("dask"))
START_TIMEOUT = 120.0  # s, for the scheduler and both workers to be up (quiet: ~5 s)


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return next(iter(built_fmus(tmp_path_factory.mktemp("fmus")).values())).parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def dask_cluster(tmp_path: Path, n_workers: int = 2, tls: dict | None = None,
                 processes: list | None = None):
    """Yield the address of a scheduler with ``n_workers`` single-thread worker processes
    (their Popen objects, scheduler first, appended to ``processes`` if given)."""
    port = _free_port()
    proto = "tls" if tls else "tcp"
    address = f"{proto}://127.0.0.1:{port}"
    tls_args = []
    if tls:
        tls_args = ["--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"], "--tls-key",
                    tls["key"]]
    procs = processes if processes is not None else []
    logs = []

    def start(cmd, name):
        log = open(tmp_path / f"{name}.log", "w")  # noqa: SIM115
        logs.append(log)
        procs.append(subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                      start_new_session=True, cwd=tmp_path))

    try:
        start([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port),
               "--protocol", proto, "--no-dashboard", *tls_args], "scheduler")
        start([DASK, "worker", address, "--nworkers", str(n_workers), "--nthreads", "1",
               "--host", "127.0.0.1", "--no-dashboard", "--local-directory",
               str(tmp_path / "workers"), *tls_args], "workers")
        _wait_for_workers(address, n_workers, tls, tmp_path)
        yield address
    finally:
        for p in procs[::-1]:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs[::-1]:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=30)
        for log in logs:
            log.close()


def _wait_for_workers(address, n, tls, tmp_path) -> None:
    from distributed import Client

    sec = None
    if tls:
        from distributed.security import Security

        sec = Security(tls_ca_file=tls["ca"], tls_client_cert=tls["cert"],
                       tls_client_key=tls["key"], require_encryption=True)
    deadline = time.monotonic() + START_TIMEOUT
    last = None
    while time.monotonic() < deadline:
        try:
            with Client(address, security=sec, timeout="5s") as c:
                c.wait_for_workers(n, timeout=max(1.0, deadline - time.monotonic()))
                return
        except Exception as e:  # not up yet
            last = e
            time.sleep(0.5)
    logs = "\n".join(p.read_text()[-1500:] for p in tmp_path.glob("*.log"))
    raise AssertionError(f"dask cluster at {address} not up in {START_TIMEOUT} s ({last}):\n"
                         f"{logs}")


@pytest.fixture(scope="module")
def local_pool_result(fmu_dir, tmp_path_factory):
    d = tmp_path_factory.mktemp("pool")
    plan = load_campaign(write_campaign(d), fmu_dir=fmu_dir)
    run_campaign(plan, d / "out", workers=2, progress=False, report=False)
    return d / "out"


def test_external_scheduler_with_two_workers_gives_the_local_pool_bytes(
        fmu_dir, local_pool_result, tmp_path):
    plan = load_campaign(write_campaign(tmp_path), fmu_dir=fmu_dir)
    with dask_cluster(tmp_path) as address:
        meta = run_campaign(plan, tmp_path / "out", scheduler=address, progress=False,
                            report=False)
        # the FMUs reached each worker once, through the plugin, into its own folder
        shipped = list((tmp_path / "workers").rglob("remus-cosim-fmus/*/*.fmu"))
    assert meta["status"] == "completed" and meta["done"] == 12
    for name in ("runs.parquet", "traces.parquet", "summary.json"):
        assert (tmp_path / "out" / name).read_bytes() == \
            (local_pool_result / name).read_bytes(), name
    names = sorted(p.name for p in shipped)
    assert names == sorted(["OceanCurrent.fmu", "PidController.fmu", "RbfSmcController.fmu",
                            "Reference.fmu", "RemusPlant.fmu"] * 2)  # 2 workers


def _self_signed(tmp_path: Path) -> dict:
    """A CA-less self-signed certificate (cryptography), as Security.temporary() makes."""
    import datetime

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "remus-cosim-test")])
    now = datetime.datetime.now(datetime.UTC)
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=1))
            .add_extension(x509.SubjectAlternativeName([x509.DNSName("localhost"),
                                                         x509.IPAddress(
                                                             __import__("ipaddress")
                                                             .ip_address("127.0.0.1"))]),
                           critical=False)
            .sign(key, hashes.SHA256()))
    cert_pem = tmp_path / "cert.pem"
    key_pem = tmp_path / "key.pem"
    cert_pem.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    key_pem.write_bytes(key.private_bytes(serialization.Encoding.PEM,
                                          serialization.PrivateFormat.PKCS8,
                                          serialization.NoEncryption()))
    return {"ca": str(cert_pem), "cert": str(cert_pem), "key": str(key_pem)}


def test_campaign_over_tls_on_a_temporary_certificate(fmu_dir, local_pool_result, tmp_path):
    """LocalCluster with distributed's Security.temporary(): every connection encrypted."""
    from distributed.security import Security

    sec = Security.temporary()
    assert sec.require_encryption
    plan = load_campaign(write_campaign(tmp_path), fmu_dir=fmu_dir)
    meta = run_campaign(plan, tmp_path / "out", scheduler="local", workers=2, security=sec,
                        progress=False, report=False)
    assert meta["status"] == "completed"
    assert (tmp_path / "out" / "runs.parquet").read_bytes() == \
        (local_pool_result / "runs.parquet").read_bytes()


def test_cli_over_tls_to_an_external_scheduler(fmu_dir, local_pool_result, tmp_path):
    """The command line's --tls-* options against `dask scheduler --tls-*` on 127.0.0.1."""
    tls = _self_signed(tmp_path)
    path = write_campaign(tmp_path)
    with dask_cluster(tmp_path, tls=tls) as address:
        assert address.startswith("tls://")
        proc = subprocess.run(
            [sys.executable, "-m", "remus_cosim.runner.cli", "campaign", str(path), "--out",
             str(tmp_path / "out"), "--fmu-dir", str(fmu_dir), "--scheduler", address,
             "--tls-ca", tls["ca"], "--tls-cert", tls["cert"], "--tls-key", tls["key"],
             "--quiet", "--no-report"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "out" / "runs.parquet").read_bytes() == \
        (local_pool_result / "runs.parquet").read_bytes()


def test_tls_options_must_come_together(fmu_dir, tmp_path, capsys):
    from remus_cosim.runner.cli import main

    path = write_campaign(tmp_path)
    assert main(["campaign", str(path), "--out", str(tmp_path / "o"), "--fmu-dir",
                 str(fmu_dir), "--scheduler", "tls://127.0.0.1:1", "--tls-ca", "x.pem"]) == 2
    assert "missing --tls-cert, --tls-key" in capsys.readouterr().err


def test_unreachable_scheduler_is_a_clear_error(fmu_dir, tmp_path, capsys):
    from remus_cosim.runner.cli import main

    path = write_campaign(tmp_path)
    port = _free_port()  # nothing listens there
    status = main(["campaign", str(path), "--out", str(tmp_path / "o"), "--fmu-dir",
                   str(fmu_dir), "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"])
    err = capsys.readouterr().err
    assert status == 1 and "Traceback" not in err
    assert f"127.0.0.1:{port}" in err


def test_losing_the_scheduler_stops_the_campaign_with_what_is_done(fmu_dir, tmp_path):
    """The scheduler killed mid-campaign: one line, the tables, "interrupted", the resume."""
    import json

    import pyarrow.parquet as pq

    path = write_campaign(tmp_path, runs=40)
    out = tmp_path / "out"
    procs: list = []
    with dask_cluster(tmp_path, processes=procs) as address:
        proc = subprocess.Popen([sys.executable, "-m", "remus_cosim.runner.cli", "campaign",
                                 str(path), "--out", str(out), "--fmu-dir", str(fmu_dir),
                                 "--scheduler", address, "--quiet", "--no-report"],
                                start_new_session=True, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        try:
            journal = out / "journal.jsonl"
            deadline = time.monotonic() + 300
            while time.monotonic() < deadline and proc.poll() is None:
                if journal.exists() and journal.read_bytes().count(b"\n") >= 2:
                    break
                time.sleep(0.05)
            os.killpg(procs[0].pid, signal.SIGKILL)  # the scheduler
            _, err = proc.communicate(timeout=180)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "is gone" in err and address in err, err[-2000:]
    assert "--resume" in err
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["status"] == "interrupted" and 2 <= meta["done"] < 80
    assert pq.read_table(out / "runs.parquet").num_rows == meta["done"]


@pytest.mark.parametrize("address, words", [
    ("garbage", "expected an address such as tcp://host:8786"),
    ("tcp://", "missing port number"),
    ("tcp://127.0.0.1:notaport", "expected an address such as"),
    ("tls://127.0.0.1:1", "a tls:// scheduler needs --tls-ca, --tls-cert and --tls-key"),
])
def test_a_scheduler_address_that_cannot_work_is_refused_before_out_is_claimed(
        fmu_dir, tmp_path, capsys, address, words, monkeypatch):
    from remus_cosim.runner.cli import main

    monkeypatch.setenv("DASK_DISTRIBUTED__COMM__TLS__CA_FILE", "")
    path = write_campaign(tmp_path)
    out = tmp_path / "o"
    status = main(["campaign", str(path), "--out", str(out), "--fmu-dir", str(fmu_dir),
                   "--scheduler", address, "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and "Traceback" not in err and words in err, err
    assert not out.exists()
