"""The master with fake in-memory components (no FMU needed)."""

import numpy as np
import pytest
from scn_fakes import FakeSlave, clock, gain, integrator

from remus_cosim.runner.master import Callback, Master, gauss_seidel_order, read_csv
from remus_cosim.scenarios.schema import ScalarConnection as C


def run(slaves, conns, **kw):
    kw.setdefault("start", 0.0)
    kw.setdefault("stop", 1.0)
    kw.setdefault("step", 0.01)
    return Master(slaves, conns, **kw).run()


def test_time_grid_is_t0_plus_k_h_exactly():
    c = clock()
    res = run([c], [], start=0.1, stop=1.1, step=0.01)
    assert res.status == "completed"
    k = np.arange(101)
    # t = t0 + k h from the integer counter, bit for bit (never t += h)
    assert np.array_equal(res.times, 0.1 + k * 0.01)
    step_times = [t for (_, call, t) in c.calls if call == "do_step"]
    assert step_times == [0.1 + i * 0.01 for i in range(100)]
    assert res.t_end == 0.1 + 100 * 0.01
    # the accumulated sum drifts off the grid: the test above can tell
    acc, drift = 0.1, 0
    for i in range(100):
        acc += 0.01
        drift += acc != 0.1 + (i + 1) * 0.01
    assert drift > 0


def test_jacobi_sees_outputs_one_step_late():
    res = run([clock(), gain(k=2.0)], [C("clock", "y", "gain", "u")], stop=0.1)
    t = res.times
    y = res.column("gain.y")
    assert np.allclose(res.column("clock.y"), t, atol=1e-15)
    # gain.y(t_{k+1}) = 2 * clock.y(t_k) = 2 t_k
    assert np.allclose(y[1:], 2 * t[:-1], atol=1e-15)


def test_gauss_seidel_takes_fresh_outputs_in_graph_order():
    calls = []
    # listed gain first: the graph must put clock first
    g, c = gain(k=2.0, calls=calls), clock(calls=calls)
    res = run([g, c], [C("clock", "y", "gain", "u")], stop=0.1, algorithm="gauss-seidel")
    assert np.allclose(res.column("gain.y")[1:], 2 * res.times[1:], atol=1e-15)
    steps = [n for (n, call, _) in calls if call == "do_step"]
    assert steps[:4] == ["clock", "gain", "clock", "gain"]


def test_gauss_seidel_order_breaks_loops_by_scenario_order():
    loop = [C("plant", "x", "ctrl", "e"), C("ctrl", "u", "plant", "u")]
    assert gauss_seidel_order(["plant", "ctrl"], loop) == ["plant", "ctrl"]
    assert gauss_seidel_order(["ctrl", "plant"], loop) == ["ctrl", "plant"]
    chain = [C("b", "y", "c", "u"), C("a", "y", "b", "u")]
    assert gauss_seidel_order(["c", "b", "a"], chain) == ["a", "b", "c"]


def test_fmi_startup_order_and_start_values_before_initialization():
    calls = []
    p = integrator(calls=calls)
    run([p], [], stop=0.02, starts={"plant": {"u": 1.0}})
    names = [call for (_, call, _) in calls]
    assert names[:5] == ["instantiate", "setup_experiment", "set_values",
                         "enter_initialization_mode", "exit_initialization_mode"]
    assert names[-2:] == ["terminate", "free"]
    assert p.seen_inputs[0][1]["u"] == 1.0


def test_initial_values_propagate_through_a_chain_before_the_first_step():
    a = FakeSlave("a", [], ["y"], lambda t, h, v, s: {"y": 5.0}, init_outputs={"y": 5.0})
    b = gain("b", k=3.0, init_outputs={"y": 0.0})
    # b's output at init is computed only in do_step, so c sees b's initial output
    c = gain("c", k=1.0)
    run([c, b, a], [C("a", "y", "b", "u"), C("b", "y", "c", "u")], stop=0.01)
    assert b.seen_inputs[0][1]["u"] == 5.0


def test_event_applies_at_its_step():
    p = integrator()
    res = run([p], [], stop=1.0, events=[(50, "plant", "u", 1.0)])
    seen = {round(t, 6): v["u"] for t, v in p.seen_inputs}
    assert seen[0.49] == 0.0 and seen[0.5] == 1.0
    x = res.column("plant.x")
    assert x[50] == 0.0
    assert x[51] == pytest.approx(0.01, abs=1e-15)
    assert x[-1] == pytest.approx(0.5, abs=1e-12)


def test_step_multiple_steps_every_m_with_m_h():
    calls = []
    slow = clock("slow", calls=calls)
    fast = clock("fast", calls=calls)
    res = run([fast, slow], [], stop=0.1, step_multiples={"slow": 2})
    st = [(t, n) for (n, call, t) in calls if call == "do_step" and n == "slow"]
    assert [round(t, 10) for t, _ in st] == [round(0.02 * i, 10) for i in range(5)]
    ys = res.column("slow.y")
    # published when master time reaches the end of its step; held in between
    assert ys[1] == 0.0 and ys[2] == pytest.approx(0.02) and ys[3] == pytest.approx(0.02)
    assert ys[4] == pytest.approx(0.04)


def test_failure_is_wrapped_and_leaves_partial_results(tmp_path):
    p, c = integrator(fail_at=0.3), clock()
    res = run([c, p], [C("clock", "y", "plant", "u")], stop=1.0)
    assert res.status == "failed"
    assert "plant" in res.message and "t = 0.3 s" in res.message and "step 30" in res.message
    assert "model blew up" in res.message
    assert res.n_rows == 31 and res.times[-1] == pytest.approx(0.3)
    assert p.terminated and p.freed and c.terminated and c.freed
    res.write_csv(tmp_path / "r.csv")
    cols, data = read_csv(tmp_path / "r.csv")
    assert cols == ["clock.y", "plant.x"]
    assert data.shape == (31, 3) and data[-1, 0] == pytest.approx(0.3)


def test_ctrl_c_interrupts_cleanly():
    p = integrator(interrupt_at=0.2)
    res = run([p], [], stop=1.0)
    assert res.status == "interrupted"
    assert "t = 0.2 s" in res.message
    assert res.n_rows == 21 and p.freed


def test_record_every_and_selected_outputs():
    res = run([clock(), integrator()], [C("clock", "y", "plant", "u")], stop=1.0,
              record_every=10, outputs=[("plant", "x")])
    assert res.columns == ["plant.x"]
    assert res.n_rows == 11
    assert np.allclose(res.times, np.arange(11) * 0.1)


def test_user_callback_observer():
    seen = []
    obs = Callback(lambda m, k, t: seen.append((k, round(t, 9), m.value("clock", "y"))),
                   every=25)
    run([clock()], [], stop=1.0, observers=[obs])
    assert seen == [(25, 0.25, 0.25), (50, 0.5, 0.5), (75, 0.75, 0.75), (100, 1.0, 1.0)]


def test_fmu_log_messages_carry_component_and_time():
    lines = []

    class Stream:
        def write(self, s):
            lines.append(s)

    def step(t, h, v, st):
        if abs(t - 0.05) < 1e-12:
            slave.logger("noisy", 1, "logWarning", "parameter clipped")
        return {"y": 0.0}

    slave = FakeSlave("noisy", [], ["y"], step)
    res = run([slave], [], stop=0.1, log_stream=Stream())
    assert res.log == ["[WARNING] noisy t=0.05 s: parameter clipped"]
    assert any("noisy t=0.05 s" in s for s in lines)


def test_sigint_stops_at_the_next_step_boundary():
    import os
    import signal

    def step(t, h, v, st):
        if abs(t - 0.3) < 1e-12:
            os.kill(os.getpid(), signal.SIGINT)  # as if the user pressed Ctrl-C here
        return {"y": t + h}

    s = FakeSlave("clock", [], ["y"], step)
    before = signal.getsignal(signal.SIGINT)
    res = run([s], [], stop=1.0)
    assert res.status == "interrupted"
    # the step in progress completes; the master stops before the next one
    assert res.steps_done == 31 and res.n_rows == 32
    assert "t = 0.31 s (step 31)" in res.message
    assert s.terminated and s.freed
    assert signal.getsignal(signal.SIGINT) is before


def test_fmu_cache_reuses_and_prunes_extractions(tmp_path, monkeypatch):
    import zipfile

    from remus_cosim.runner.master import FmuSet

    monkeypatch.setenv("REMUS_COSIM_CACHE", str(tmp_path / "cache"))
    dirs = []
    for i in range(12):  # twelve "rebuilds" of one model, each with other bytes
        fmu = tmp_path / "M.fmu"
        with zipfile.ZipFile(fmu, "w") as z:
            z.writestr("modelDescription.xml", f"<fmiModelDescription build='{i}'/>")
        fs = FmuSet()
        d = fs.unzip(fmu)
        assert fs.unzip(fmu) == d and (d / "modelDescription.xml").exists()
        assert FmuSet().unzip(fmu) == d  # another run finds the same extraction
        fs.close()
        dirs.append(d)
    assert len(set(dirs)) == 12
    left = sorted((tmp_path / "cache").glob("M-*"))
    assert len(left) == FmuSet.KEEP_PER_MODEL and dirs[-1] in left


def test_non_finite_output_stops_the_run_naming_the_variable():
    def step(t, h, v, st):
        return {"y": float("nan") if t >= 0.2 - 1e-12 else t}

    res = run([FakeSlave("bad", [], ["y"], step), clock()], [], stop=1.0)
    assert res.status == "failed"
    assert "bad: output check failed at t = 0.2 s (step 20): bad.y = nan" in res.message
    assert res.n_rows == 21  # rows up to t = 0.2 s; the NaN row is not recorded


def test_the_step_loop_allocates_nothing_that_grows_with_the_run():
    import tracemalloc

    from scn_fakes import interface

    from remus_cosim.runner.master import NullSlave

    e, tau = [f"eta[{i}]" for i in range(1, 7)], [f"tau[{i}]" for i in range(1, 7)]
    conns = [C("plant", v, "ctrl", v) for v in e] + [C("ctrl", v, "plant", v) for v in tau]
    peaks = []
    for stop in (1.0, 100.0):  # 100 and 10 000 steps
        m = Master([NullSlave("plant", interface("P", tau, e)),
                    NullSlave("ctrl", interface("K", e, tau))], conns,
                   start=0.0, stop=stop, step=0.01)
        m.initialize()
        tracemalloc.start()
        m._loop()
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    # a few transient Python objects, never anything per step (measured ~1.3 kB)
    assert peaks[1] < 4096 and peaks[1] <= peaks[0] + 512


@pytest.mark.parametrize("stop, step, n", [(0.58, 0.01, 58), (0.7, 0.1, 7), (0.3, 0.1, 3),
                                           (1.0, 0.1, 10), (2.3, 0.1, 23)])
def test_the_master_takes_exactly_the_schemas_number_of_steps(stop, step, n):
    """stop / step is not a whole number in floating point (0.58 / 0.01 = 57.99999999999999):
    truncating instead of rounding would drop the last step."""
    from remus_cosim.scenarios.schema import Simulation

    assert Simulation(stop=stop, step=step).n_steps == n
    assert Simulation(stop=stop, step=step).problems() == []
    c = clock()
    res = run([c], [], stop=stop, step=step)
    assert res.status == "completed" and res.steps_done == n and res.n_rows == n + 1
    assert [t for (_, call, t) in c.calls if call == "do_step"] == [k * step for k in range(n)]
    assert res.t_end == n * step and res.t_end == pytest.approx(stop, abs=1e-12)
