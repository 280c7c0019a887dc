"""Every FMU, of each kind (``real_fmu_dir``), loads and steps in libcosim (libcosimpy)
and Ecos (ecospy) and gives the library's own numbers. Each host runs in a child
process (fmus.interop): a C++ host crash must not take pytest with it.

Tolerance: rtol 1e-10. The hosts compute the communication times from integer
nanoseconds (libcosim) or their own counter (Ecos), so t differs from the
library's k * h in the last bit; nothing else differs.
"""

from __future__ import annotations

import numpy as np
import pytest

from remus_cosim.controller.api import Measurement, Reference
from remus_cosim.controller.baselines import ComputedTorque, Pid
from remus_cosim.controller.rbf_smc import preset
from remus_cosim.controller.reference import make_reference
from remus_cosim.fmus.interop import HOSTS, run_in_subprocess
from remus_cosim.plant.current import GaussMarkovCurrent
from remus_cosim.plant.fossen import FossenRemus100Plant
from remus_cosim.plant.interface import PlantInputs
from remus_cosim.plant.params import load_parameter_set
from remus_cosim.plant.remus6dof import Remus6DOFPlant
from remus_cosim.plant.sensors import CHANNELS, REMUS100, NavigationSensors

pytestmark = [pytest.mark.interop, pytest.mark.fmu]
N, H = 8, 0.05
V = ("eta", "nu")


def _vec(base, n=6):
    return [f"{base}[{i}]" for i in range(1, n + 1)]


def plant_case(plant):
    inputs = PlantInputs(rudder=0.05, stern_plane=0.02, propeller_rpm=1200.0,
                         current_ned=np.array([0.1, 0.05, 0.0]))
    x = plant.initial_state(np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0]))
    for k in range(N):
        x = plant.step(x, inputs, k * H, H)
    y = plant.outputs(x, inputs)
    start = {"nu0": [1.5, 0, 0, 0, 0, 0], "rudder": 0.05, "stern_plane": 0.02,
             "propeller_rpm": 1200.0, "current_ned": [0.1, 0.05, 0.0]}
    return start, dict(zip(_vec("eta") + _vec("nu"), [*y.eta, *y.nu], strict=True))


def controller_case(ctrl, mode):
    eta, eta_d = np.array([0.5, -0.2, 1.0, 0, 0.05, 0.2]), np.array([1.0, 0.3, 2.0, 0, 0, 0.4])
    meas = Measurement(eta=eta, eta_dot=np.zeros(6), nu=np.array([1.4, 0, 0, 0, 0, 0]))
    ref = Reference(eta_d=eta_d, u_d=1.5)
    state = ctrl.initial_state()
    for k in range(N):
        state, out = ctrl.step(state, meas, ref, k * H, H)
    start = {"mode": mode, "eta": list(eta), "nu": [1.4, 0, 0, 0, 0, 0], "eta_d": list(eta_d),
             "u_d": 1.5}
    return start, dict(zip(_vec("tau") + ["W_norm", "rudder", "propeller_rpm"],
                           [*out.tau, out.W_norm, out.rudder, out.propeller_rpm], strict=True))


def reference_case():
    r = make_reference("circle").evaluate(N * H)
    return ({"trajectory": "circle"},
            dict(zip(_vec("eta_d") + _vec("eta_d_dot"), [*r.eta_d, *r.eta_d_dot], strict=True)))


def current_case():
    model = GaussMarkovCurrent(mean_speed=0.3, speed_time_constant=2.0, seed=11)
    state = model.initial_state()
    for k in range(N):
        state, c = model.step(state, H, t_new=(k + 1) * H)
    return ({"current_model": "gauss_markov", "speed": 0.3, "speed_time_constant": 2.0, "seed": 11},
            dict(zip(_vec("current_ned", 3), c, strict=True)))


def sensors_case():
    eta, nu = [2.0, -1.0, 5.0, 0.01, 0.02, 0.3], [1.5, 0.02, 0.01, 0.001, 0.002, 0.01]
    lib = NavigationSensors(**{n: REMUS100.channel(n) for n in CHANNELS}, seed=5)
    state = lib.initial_state()
    for k in range(N):
        state, (m_eta, m_nu, _) = lib.step(state, eta, nu, k * H, H, t_new=(k + 1) * H)
    return ({"eta_true": eta, "nu_true": nu, "seed": 5},
            dict(zip(_vec("eta") + _vec("nu"), [*m_eta, *m_nu], strict=True)))


CASES = {
    "RemusPlant": lambda: plant_case(Remus6DOFPlant(load_parameter_set())),
    "RemusFossenPlant": lambda: plant_case(FossenRemus100Plant()),
    "RbfSmcController": lambda: controller_case(preset("paper_steering"), "paper_steering"),
    "PidController": lambda: controller_case(Pid(mode="auv_6dof"), "auv_6dof"),
    "ComputedTorqueController": lambda: controller_case(ComputedTorque(mode="paper_diving"),
                                                        "paper_diving"),
    "Reference": reference_case,
    "OceanCurrent": current_case,
    "NavigationSensors": sensors_case,
}


@pytest.fixture(scope="module")
def fmus(real_fmu_dir):
    return {p.stem: p for p in real_fmu_dir.glob("*.fmu")}


def test_every_fmu_has_a_case(fmus):
    assert set(CASES) == set(fmus)


@pytest.mark.parametrize("host", HOSTS)
@pytest.mark.parametrize("model", sorted(CASES))
def test_fmu_in_other_host_gives_library_numbers(fmus, model, host, tmp_path):
    start, expected = CASES[model]()
    got = run_in_subprocess(host, fmus[model], start, N, H, list(expected), tmp_path)
    names = list(expected)
    np.testing.assert_allclose([got[n] for n in names], [expected[n] for n in names],
                               rtol=1e-10, atol=1e-12, err_msg=f"{model} in {host}")
    assert max(abs(x) for x in expected.values()) > 1e-3  # the case is not all zeros
