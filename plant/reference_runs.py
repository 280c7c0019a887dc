"""Open-loop reference runs of the 6-DOF model started from solved equilibria.

Each case solves an equilibrium (plant.trim), perturbs it by 1e-3 m/s in v
and w (to excite every mode, so the run exercises the dynamics rather than
sitting still), and integrates open loop with RK4 at 0.01 s for
``duration`` seconds: as long as the unstable vehicle stays near the
equilibrium. Results are committed as ``scenarios/reference/plant_*.csv``
(``python -m remus_cosim.plant.reference_runs --write``) and regression-tested.

Cases (B = W, neutral buoyancy, 1500 rpm, for both parameter sets):

- ``straight``: fins at zero (straight flight at 3.86 N thrust);
- ``turn``: rudder +10 deg, the equilibrium turning to port (the rudder's
  direction); several equilibria coexist, see docs/plant.md;
- ``dive``: stern plane +5 deg (nose down, diving).
"""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .params import load_parameter_set
from .remus6dof import Remus6DOFPlant
from .trim import Equilibrium, solve_equilibrium

DT = 0.01  # s, RK4 step
SAMPLE_EVERY = 5  # steps between CSV rows (0.05 s)
PERTURBATION = 1e-3  # m/s added to v and w at t = 0
COLUMNS = ("t", "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
           "rudder", "stern_plane", "rpm")
DEFAULT_DIR = Path(__file__).resolve().parents[1] / "scenarios" / "reference"
PARAMETER_SETS = ("prestero2001", "prestero2001_printed")


@dataclass(frozen=True)
class Case:
    name: str
    rudder_deg: float
    stern_plane_deg: float
    guess: tuple[float, ...] | None  # equilibrium guess [u, v, w, p, q, r, phi, theta]
    duration: float  # s


CASES = (
    Case("straight", 0.0, 0.0, None, 4.0),
    Case("turn", 10.0, 0.0, (0.45, 0.13, 0.02, 0.008, 0.04, -0.37, -0.1, 0.02), 10.0),
    Case("dive", 0.0, 5.0, (1.5, 0.0, -0.04, 0.0, 0.0, 0.0, -0.1, -0.5), 4.0),
)


def neutral_params(set_name: str):
    p = load_parameter_set(set_name)
    return p.replace(B=p.W)


def case_equilibrium(set_name: str, case: Case) -> Equilibrium:
    p = neutral_params(set_name)
    return solve_equilibrium(p, rudder=math.radians(case.rudder_deg),
                             stern_plane=math.radians(case.stern_plane_deg), guess=case.guess)


def run_case(set_name: str, case: Case) -> np.ndarray:
    """Rows [t, eta, nu, rudder, stern_plane, rpm] every SAMPLE_EVERY RK4 steps."""
    p = neutral_params(set_name)
    eq = case_equilibrium(set_name, case)
    plant = Remus6DOFPlant(p, substeps=1)
    x = eq.state()
    x[7] += PERTURBATION
    x[8] += PERTURBATION
    u = eq.inputs()
    n = int(round(case.duration / DT))
    rows = [np.concatenate([[0.0], x])]
    for k in range(1, n + 1):
        x = plant.step_u(x, u, DT)
        if k % SAMPLE_EVERY == 0:
            rows.append(np.concatenate([[k * DT], x]))
    return np.array(rows)


def csv_path(set_name: str, case: Case, directory: Path = DEFAULT_DIR) -> Path:
    return Path(directory) / f"plant_{set_name}_{case.name}.csv"


def write_csv(path: Path, data: np.ndarray) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for row in data:
            w.writerow([repr(float(v)) for v in row])


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as fh:
        r = csv.reader(fh)
        header = next(r)
        data = np.array([[float(v) for v in row] for row in r])
    return header, data


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m remus_cosim.plant.reference_runs",
                                 description=__doc__)
    ap.add_argument("--write", action="store_true", help="write the CSVs (else only print)")
    ap.add_argument("--dir", type=Path, default=DEFAULT_DIR)
    args = ap.parse_args(argv)
    for set_name in PARAMETER_SETS:
        for case in CASES:
            data = run_case(set_name, case)
            dev = np.max(np.abs(data[:, 7:13] - data[0, 7:13]))
            print(f"{set_name:22s} {case.name:9s} {len(data)} rows, max |nu - nu_eq| "
                  f"{dev:.3g} over {case.duration} s")
            if args.write:
                write_csv(csv_path(set_name, case, args.dir), data)


if __name__ == "__main__":
    main()
