"""Prestero's (2001) nonlinear 6-DOF REMUS model: pure right-hand side, matrices and a Plant.

Equations of motion (Fossen 1994/2011 coefficient form, Prestero 2001 ch. 3),
body origin at the centre of buoyancy, with the velocity relative to the
water ``nu_r = nu - nu_c``, ``nu_c = [R(Theta)^T v_c; 0]`` for an ocean
current v_c constant in NED:

    eta_dot = J(eta) nu
    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta)
        = tau_fins + tau_prop + tau_ext

with ``nu_r_dot = nu_dot + [omega x v_cb; 0]`` (the body-frame current turns with
the vehicle: d/dt (R^T v_c) = -omega x R^T v_c). The current's own time
derivative in NED is neglected (constant over a step).

- ``M = M_RB + M_A``: M_RB with the CG offset r_g (Fossen 2011 eq. 3.44),
  I_o = diag(I_xx, I_yy, I_zz) about the CB (Prestero's inertia is about the
  CB); M_A = -[Prestero's X_udot, Y_vdot, Y_rdot, Z_wdot, ...] (symmetric).
- ``C(nu) = C_RB(nu) + C_A(nu)``: the skew-symmetric forms (Fossen 2011 eq.
  3.60 and 6.43), so nu^T C(nu) nu = 0.
- ``D(nu)``: everything else of Prestero's velocity-dependent hydrodynamics,
  ``D(nu) nu = -F_P(nu) - C_A(nu) nu``, where F_P is Prestero's sum of
  quadratic drag (X_u|u| u|u|, ...), body and fin lift with the Munk moment
  (Y_uv u v, M_uw u w, ...) and the added-mass cross terms (X_wq w q, Y_ur u r,
  ...). D is therefore not purely dissipative: it carries the lift, the Munk
  moment and any difference between Prestero's cross-term values and the
  ideal-fluid C_A. The right-hand side uses Prestero's terms exactly.
- ``g(eta)``: restoring forces of W at r_g and B at r_b (Fossen 2011 eq. 4.6).
- Fins (Prestero): Y = Y_uudr u_r^2 dr, N = N_uudr u_r^2 dr,
  Z = Z_uuds u_r^2 ds, M = M_uuds u_r^2 ds. Positive stern plane: nose down
  (M_uuds < 0), a dive; positive rudder: stern to starboard, turn to port
  (N_uudr < 0). Prestero's u^2 is kept (fin force sign does not flip astern).
- Propeller: thrust ``T = X_prop_nominal (n / rpm_nominal) |n / rpm_nominal|``
  (thrust quadratic in rpm through Prestero's nominal point 3.86 N at 1500 rpm,
  signed so negative rpm pulls backward), limited to |T| <= thrust_limit;
  roll torque ``K = K_prop T / X_prop_nominal`` (Prestero's K_prop at the
  nominal point, scaled with the thrust).
- Actuators: commands saturate at +/-fin_limit; first-order lags
  ``d delta/dt = (sat(delta_cmd) - delta) / fin_time_constant`` and
  ``dn/dt = (n_cmd - n) / prop_time_constant``; a time constant of 0 means
  no lag (the state follows the command and its derivative is 0).

State ``x`` (15): ``[eta(6), nu(6), rudder, stern_plane, rpm]`` (actual
actuator positions). Input ``u`` (12): ``[rudder_cmd, stern_plane_cmd,
rpm_cmd, tau_ext(6), current_ned(3)]``.

ZYX Euler angles are singular at theta = +/-90 deg; the RHS raises
EulerSingularityError when |theta| exceeds THETA_LIMIT (89 deg) rather than
return derivatives that blow up as 1/cos(theta).

Two implementations: ``rhs`` builds the matrices above (the readable
reference); ``make_fast_rhs`` is the same model expanded into scalar
monomials for the hot path, tested equal to ``rhs`` to 1e-12.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .interface import PlantInputs, PlantOutputs
from .params import RemusParams, load_parameter_set

N_STATES = 15
N_INPUTS = 12
# state layout
ETA = slice(0, 6)
NU = slice(6, 12)
X_RUDDER, X_STERN, X_RPM = 12, 13, 14
# input layout
U_RUDDER, U_STERN, U_RPM = 0, 1, 2
U_TAU = slice(3, 9)
U_CURRENT = slice(9, 12)

INPUT_NAMES = ("rudder", "stern_plane", "propeller_rpm", *(f"tau_ext[{i}]" for i in range(6)),
               *(f"current_ned[{i}]" for i in range(3)))

THETA_LIMIT = math.radians(89.0)  # rad; beyond this the Euler kinematics are refused
_COS_LIMIT = math.cos(THETA_LIMIT)


class EulerSingularityError(ValueError):
    """Pitch reached the ZYX Euler-angle singularity (theta near +/-90 deg)."""


def _check_theta(theta: float) -> None:
    if not abs(math.cos(theta)) > _COS_LIMIT:
        raise EulerSingularityError(
            f"pitch theta = {math.degrees(theta):.3f} deg is within "
            f"{90.0 - math.degrees(THETA_LIMIT):.1f} deg of +/-90 deg: ZYX Euler angles are "
            "singular there (T(Theta) has 1/cos(theta)); the model cannot continue")


def S(a: np.ndarray) -> np.ndarray:
    """Skew-symmetric cross-product matrix: S(a) b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


# ---------------------------------------------------------------- kinematics

def rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """R(Theta) body -> NED, ZYX convention (Fossen 2011 eq. 2.18)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf]])


def J(eta: np.ndarray) -> np.ndarray:
    """J(eta) = diag(R(Theta), T(Theta)) (Fossen 2011 eq. 2.40); raises near theta = +/-90 deg."""
    phi, theta, psi = eta[3], eta[4], eta[5]
    _check_theta(theta)
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    T = np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])
    out = np.zeros((6, 6))
    out[:3, :3] = rotation(phi, theta, psi)
    out[3:, 3:] = T
    return out


# ---------------------------------------------------------------- kinetics

def r_g(p: RemusParams) -> np.ndarray:
    return np.array([p.x_g, p.y_g, p.z_g])


def r_b(p: RemusParams) -> np.ndarray:
    return np.array([p.x_b, p.y_b, p.z_b])


def M_RB(p: RemusParams) -> np.ndarray:
    """Rigid-body inertia about the CB with the CG at r_g (Fossen 2011 eq. 3.44)."""
    out = np.zeros((6, 6))
    Sg = S(r_g(p))
    out[:3, :3] = p.m * np.eye(3)
    out[:3, 3:] = -p.m * Sg
    out[3:, :3] = p.m * Sg
    out[3:, 3:] = np.diag([p.I_xx, p.I_yy, p.I_zz])
    return out


def M_A(p: RemusParams) -> np.ndarray:
    """Added mass, minus Prestero's acceleration derivatives."""
    out = np.zeros((6, 6))
    out[0, 0] = -p.X_udot
    out[1, 1], out[1, 5] = -p.Y_vdot, -p.Y_rdot
    out[2, 2], out[2, 4] = -p.Z_wdot, -p.Z_qdot
    out[3, 3] = -p.K_pdot
    out[4, 2], out[4, 4] = -p.M_wdot, -p.M_qdot
    out[5, 1], out[5, 5] = -p.N_vdot, -p.N_rdot
    return out


def M(p: RemusParams) -> np.ndarray:
    """Total inertia M = M_RB + M_A (constant)."""
    return M_RB(p) + M_A(p)


def C_RB(nu: np.ndarray, p: RemusParams) -> np.ndarray:
    """Rigid-body Coriolis-centripetal matrix, velocity-independent form (Fossen eq. 3.60)."""
    w = np.asarray(nu[3:], dtype=float)
    Sg = S(r_g(p))
    Sw = S(w)
    Io = np.diag([p.I_xx, p.I_yy, p.I_zz])
    out = np.zeros((6, 6))
    out[:3, :3] = p.m * Sw
    out[:3, 3:] = -p.m * Sw @ Sg
    out[3:, :3] = p.m * Sg @ Sw
    out[3:, 3:] = -S(Io @ w)
    return out


def C_A(nu: np.ndarray, p: RemusParams) -> np.ndarray:
    """Added-mass Coriolis-centripetal matrix (Fossen 2011 eq. 6.43), skew-symmetric."""
    A = M_A(p)
    nu = np.asarray(nu, dtype=float)
    a1 = A[:3, :3] @ nu[:3] + A[:3, 3:] @ nu[3:]
    a2 = A[3:, :3] @ nu[:3] + A[3:, 3:] @ nu[3:]
    out = np.zeros((6, 6))
    out[:3, 3:] = -S(a1)
    out[3:, :3] = -S(a1)
    out[3:, 3:] = -S(a2)
    return out


def C(nu: np.ndarray, p: RemusParams) -> np.ndarray:
    """C(nu) = C_RB(nu) + C_A(nu); nu^T C(nu) nu = 0."""
    return C_RB(nu, p) + C_A(nu, p)


def D_prestero(nu: np.ndarray, p: RemusParams) -> np.ndarray:
    """Matrix of minus Prestero's velocity-dependent hydrodynamic terms: D_P(nu) nu = -F_P(nu).

    Each monomial is put in the column of one of its velocity factors:
    X_wq w q -> (X, w), Y_ur u r -> (Y, r), Y_uv u v -> (Y, v), ...
    """
    u, v, w, pp, q, r = (float(a) for a in nu)
    F = np.zeros((6, 6))
    # X: X_u|u| u|u| + X_wq w q + X_qq q q + X_vr v r + X_rr r r
    F[0, 0] = p.X_uabsu * abs(u)
    F[0, 2] = p.X_wq * q
    F[0, 4] = p.X_qq * q
    F[0, 1] = p.X_vr * r
    F[0, 5] = p.X_rr * r
    # Y: Y_v|v| v|v| + Y_r|r| r|r| + Y_ur u r + Y_wp w p + Y_pq p q + Y_uv u v
    F[1, 1] = p.Y_vabsv * abs(v) + p.Y_uv * u
    F[1, 5] = p.Y_rabsr * abs(r) + p.Y_ur * u
    F[1, 2] = p.Y_wp * pp
    F[1, 4] = p.Y_pq * pp
    # Z: Z_w|w| w|w| + Z_q|q| q|q| + Z_uq u q + Z_vp v p + Z_rp r p + Z_uw u w
    F[2, 2] = p.Z_wabsw * abs(w) + p.Z_uw * u
    F[2, 4] = p.Z_qabsq * abs(q) + p.Z_uq * u
    F[2, 1] = p.Z_vp * pp
    F[2, 5] = p.Z_rp * pp
    # K: K_p|p| p|p|
    F[3, 3] = p.K_pabsp * abs(pp)
    # M: M_w|w| w|w| + M_q|q| q|q| + M_uq u q + M_vp v p + M_rp r p + M_uw u w
    F[4, 2] = p.M_wabsw * abs(w) + p.M_uw * u
    F[4, 4] = p.M_qabsq * abs(q) + p.M_uq * u
    F[4, 1] = p.M_vp * pp
    F[4, 5] = p.M_rp * pp
    # N: N_v|v| v|v| + N_r|r| r|r| + N_ur u r + N_wp w p + N_pq p q + N_uv u v
    F[5, 1] = p.N_vabsv * abs(v) + p.N_uv * u
    F[5, 5] = p.N_rabsr * abs(r) + p.N_ur * u
    F[5, 2] = p.N_wp * pp
    F[5, 4] = p.N_pq * pp
    return -F


def D(nu: np.ndarray, p: RemusParams) -> np.ndarray:
    """D(nu) = D_P(nu) - C_A(nu): Prestero's drag, lift, Munk moment beyond the ideal C_A."""
    return D_prestero(nu, p) - C_A(nu, p)


def g(eta: np.ndarray, p: RemusParams) -> np.ndarray:
    """Restoring forces g(eta) (Fossen 2011 eq. 4.6): minus weight at r_g plus buoyancy at r_b."""
    phi, theta = eta[3], eta[4]
    down = np.array([-math.sin(theta), math.cos(theta) * math.sin(phi),
                     math.cos(theta) * math.cos(phi)])  # R^T e_z, NED down in body axes
    f_g, f_b = p.W * down, -p.B * down
    return -np.concatenate([f_g + f_b, np.cross(r_g(p), f_g) + np.cross(r_b(p), f_b)])


# ---------------------------------------------------------------- actuators

def saturate_fin(delta: float, p: RemusParams) -> float:
    return min(max(delta, -p.fin_limit), p.fin_limit)


def thrust_from_rpm(n: float, p: RemusParams) -> float:
    """T = X_prop_nominal (n/rpm_nominal)|n/rpm_nominal|, limited to +/-thrust_limit [N]."""
    a = n / p.rpm_nominal
    return min(max(p.X_prop_nominal * a * abs(a), -p.thrust_limit), p.thrust_limit)


def rpm_for_thrust(T: float, p: RemusParams) -> float:
    """Inverse of thrust_from_rpm (within the thrust limit) [rpm]."""
    if abs(T) > p.thrust_limit:
        raise ValueError(f"rpm_for_thrust: |T| = {abs(T)} N exceeds thrust_limit "
                         f"{p.thrust_limit} N")
    return math.copysign(p.rpm_nominal * math.sqrt(abs(T) / p.X_prop_nominal), T)


def actuator_positions(x: np.ndarray, u: np.ndarray, p: RemusParams) -> tuple[float, float, float]:
    """(rudder, stern_plane, rpm) acting now: the lag states, or the commands if a lag is 0."""
    if p.fin_time_constant > 0.0:
        dr, ds = float(x[X_RUDDER]), float(x[X_STERN])
    else:
        dr, ds = saturate_fin(float(u[U_RUDDER]), p), saturate_fin(float(u[U_STERN]), p)
    n = float(x[X_RPM]) if p.prop_time_constant > 0.0 else float(u[U_RPM])
    return dr, ds, n


def tau_actuators(nu_r: np.ndarray, dr: float, ds: float, n: float,
                  p: RemusParams) -> np.ndarray:
    """Fin and propeller forces [X, Y, Z, K, M, N] (Prestero's fin terms, thrust mapping)."""
    uu = nu_r[0] * nu_r[0]
    T = thrust_from_rpm(n, p)
    return np.array([T, p.Y_uudr * uu * dr, p.Z_uuds * uu * ds, p.K_prop * T / p.X_prop_nominal,
                     p.M_uuds * uu * ds, p.N_uudr * uu * dr])


def actuator_rates(x: np.ndarray, u: np.ndarray, p: RemusParams) -> np.ndarray:
    out = np.zeros(3)
    if p.fin_time_constant > 0.0:
        out[0] = (saturate_fin(float(u[U_RUDDER]), p) - x[X_RUDDER]) / p.fin_time_constant
        out[1] = (saturate_fin(float(u[U_STERN]), p) - x[X_STERN]) / p.fin_time_constant
    if p.prop_time_constant > 0.0:
        out[2] = (u[U_RPM] - x[X_RPM]) / p.prop_time_constant
    return out


def current_body(eta: np.ndarray, current_ned: np.ndarray) -> np.ndarray:
    """nu_c: the NED current in body axes, R(Theta)^T v_c, with zero angular part."""
    R = rotation(eta[3], eta[4], eta[5])
    return np.concatenate([R.T @ np.asarray(current_ned, dtype=float), np.zeros(3)])


# ---------------------------------------------------------------- right-hand side

def rhs(t: float, x: np.ndarray, u: np.ndarray, params: RemusParams) -> np.ndarray:
    """Reference RHS from the matrices: xdot = f(t, x, u, params) (see module docstring)."""
    p = params
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    eta, nu = x[ETA], x[NU]
    Jm = J(eta)  # raises near the singularity
    nu_c = current_body(eta, u[U_CURRENT])
    nu_r = nu - nu_c
    dr, ds, n = actuator_positions(x, u, p)
    tau = tau_actuators(nu_r, dr, ds, n, p) + u[U_TAU]
    # M_A acts on nu_r_dot = nu_dot + [omega x v_cb; 0]
    turn = np.concatenate([np.cross(nu[3:], nu_c[:3]), np.zeros(3)])
    rhs6 = (tau - C_RB(nu, p) @ nu - C_A(nu_r, p) @ nu_r - D(nu_r, p) @ nu_r - g(eta, p)
            - M_A(p) @ turn)
    nu_dot = np.linalg.solve(M(p), rhs6)
    return np.concatenate([Jm @ nu, nu_dot, actuator_rates(x, u, p)])


def _block_inverse(Mm: np.ndarray) -> list[list[float]]:
    """M^-1 computed per decoupled block, so structural zeros stay exactly zero."""
    n = Mm.shape[0]
    coupled = (Mm != 0.0) | (Mm.T != 0.0)
    seen: set[int] = set()
    out = np.zeros_like(Mm)
    for i in range(n):
        if i in seen:
            continue
        block, todo = {i}, [i]
        while todo:
            k = todo.pop()
            for j in np.flatnonzero(coupled[k]).tolist():
                if j not in block:
                    block.add(j)
                    todo.append(j)
        idx = sorted(block)
        seen |= block
        out[np.ix_(idx, idx)] = np.linalg.inv(Mm[np.ix_(idx, idx)])
    return out.tolist()


def _force_monomials(p: RemusParams) -> list[dict[tuple[str, ...], float]]:
    """Generalised forces (without fins, propeller, tau_ext, current turning) as monomials.

    Returns six dicts {factors: coefficient} for Prestero's hydrodynamics in the
    relative velocities (ur, vr, wr; aur = |ur| ...), minus the restoring forces
    g(eta) (in st = sin(theta), ctsf = cos(theta) sin(phi), ctcf = ...) and minus
    C_RB(nu) nu in the absolute velocities (uu, vv, ww, pp, qq, rr).
    """
    F: list[dict[tuple[str, ...], float]] = [{} for _ in range(6)]

    def add(i: int, c: float, *factors: str) -> None:
        key = tuple(factors)
        F[i][key] = F[i].get(key, 0.0) + (c if isinstance(c, _Sym) else float(c))

    # Prestero's hydrodynamic terms
    add(0, p.X_uabsu, "ur", "aur")
    add(0, p.X_wq, "wr", "qq")
    add(0, p.X_qq, "qq", "qq")
    add(0, p.X_vr, "vr", "rr")
    add(0, p.X_rr, "rr", "rr")
    add(1, p.Y_vabsv, "vr", "avr")
    add(1, p.Y_rabsr, "rr", "ar")
    add(1, p.Y_ur, "ur", "rr")
    add(1, p.Y_wp, "wr", "pp")
    add(1, p.Y_pq, "pp", "qq")
    add(1, p.Y_uv, "ur", "vr")
    add(2, p.Z_wabsw, "wr", "awr")
    add(2, p.Z_qabsq, "qq", "aq")
    add(2, p.Z_uq, "ur", "qq")
    add(2, p.Z_vp, "vr", "pp")
    add(2, p.Z_rp, "rr", "pp")
    add(2, p.Z_uw, "ur", "wr")
    add(3, p.K_pabsp, "pp", "ap")
    add(4, p.M_wabsw, "wr", "awr")
    add(4, p.M_qabsq, "qq", "aq")
    add(4, p.M_uq, "ur", "qq")
    add(4, p.M_vp, "vr", "pp")
    add(4, p.M_rp, "rr", "pp")
    add(4, p.M_uw, "ur", "wr")
    add(5, p.N_vabsv, "vr", "avr")
    add(5, p.N_rabsr, "rr", "ar")
    add(5, p.N_ur, "ur", "rr")
    add(5, p.N_wp, "wr", "pp")
    add(5, p.N_pq, "pp", "qq")
    add(5, p.N_uv, "ur", "vr")
    # minus g(eta) (Fossen 2011 eq. 4.6)
    WB = p.W - p.B
    gx, gy, gz = p.W * p.x_g - p.B * p.x_b, p.W * p.y_g - p.B * p.y_b, p.W * p.z_g - p.B * p.z_b
    add(0, -WB, "st")
    add(1, WB, "ctsf")
    add(2, WB, "ctcf")
    add(3, gy, "ctcf")
    add(3, -gz, "ctsf")
    add(4, -gz, "st")
    add(4, -gx, "ctcf")
    add(5, gx, "ctsf")
    add(5, gy, "st")
    # minus C_RB(nu) nu (Fossen 2011 eq. 3.49): force m w x (v + w x r_g),
    # moment m r_g x (w x v) + w x I_o w
    m, xg, yg, zg = p.m, p.x_g, p.y_g, p.z_g
    wxv = [[(1.0, "qq", "ww"), (-1.0, "rr", "vv")],
           [(1.0, "rr", "uu"), (-1.0, "pp", "ww")],
           [(1.0, "pp", "vv"), (-1.0, "qq", "uu")]]
    for i in range(3):
        for c, a, b in wxv[i]:
            add(i, -m * c, a, b)
    # w x (w x r_g) = w (w . r_g) - r_g |w|^2
    w = ("pp", "qq", "rr")
    r = (xg, yg, zg)
    for i in range(3):
        for j in range(3):
            add(i, -m * r[j], w[i], w[j])
            add(i, m * r[i], w[j], w[j])
    # m r_g x (w x v)
    for i, (j, k) in enumerate(((1, 2), (2, 0), (0, 1))):
        for c, a, b in wxv[k]:
            add(3 + i, -m * r[j] * c, a, b)
        for c, a, b in wxv[j]:
            add(3 + i, m * r[k] * c, a, b)
    add(3, -(p.I_zz - p.I_yy), "qq", "rr")
    add(4, -(p.I_xx - p.I_zz), "rr", "pp")
    add(5, -(p.I_yy - p.I_xx), "pp", "qq")
    if isinstance(p, _SymParams):  # a zero is known at run time only: keep every term
        return F
    return [{k: v for k, v in Fi.items() if v != 0.0} for Fi in F]


def _sum_code(terms: list[tuple[float, str]]) -> str:
    parts = [e if c == 1.0 else f"-{e}" if c == -1.0 else f"{c!r} * {e}"
             for c, e in terms if c != 0.0]
    return " + ".join(parts) if parts else "0.0"


_FORCE_NAMES = ("X", "Y", "Z", "K", "Mm", "N")
# eta_dot = J(eta) nu in the body's locals (r.. = R(Theta), sq = sin(phi) q + cos(phi) r)
_KINEMATICS = ("r00 * uu + r01 * vv + r02 * ww",
               "r10 * uu + r11 * vv + r12 * ww",
               "-st * uu + ctsf * vv + ctcf * ww",
               "pp + sq * tt",
               "cf * qq - sf * rr",
               "sq / ct")


def _force_terms(p, F, A, kK) -> list[list[tuple]]:
    """The six generalised forces X..N as (coefficient, factors) terms in summation order:
    the monomials F, then fins, propeller, external tau and minus M_A [w x v_cb; 0]."""
    extra = {
        0: [(1.0, "T"), (1.0, "tX")],
        1: [(p.Y_uudr, "u2 * dr"), (1.0, "tY")],
        2: [(p.Z_uuds, "u2 * ds"), (1.0, "tZ")],
        3: [(kK, "T"), (1.0, "tK")],
        4: [(p.M_uuds, "u2 * ds"), (1.0, "tM")],
        5: [(p.N_uudr, "u2 * dr"), (1.0, "tN")],
    }
    for i in range(6):
        extra[i] += [(-A[i][0], "tx"), (-A[i][1], "ty"), (-A[i][2], "tz")]
    return [[(c, " * ".join(k)) for k, c in F[i].items()] + extra[i] for i in range(6)]


def _rhs_body(p: RemusParams) -> tuple[list[str], list[str]]:
    """Generated RHS code for ``p``: statements reading the state from locals s3..s14 and
    the input list u, and the 15 expressions of x_dot (positions x, y, z are not read)."""
    Mi = _block_inverse(M(p))
    A = M_A(p).tolist()
    F = _force_monomials(p)
    kT = p.X_prop_nominal / (p.rpm_nominal * p.rpm_nominal)
    kK = p.K_prop / p.X_prop_nominal
    Tmax = float(p.thrust_limit)
    Tf, Tp = float(p.fin_time_constant), float(p.prop_time_constant)
    names = _FORCE_NAMES
    L = [
        "uu = s6; vv = s7; ww = s8; pp = s9; qq = s10; rr = s11",
        "cf = cos(s3); sf = sin(s3); ct = cos(s4); st = sin(s4)",
        "cp = cos(s5); sp = sin(s5)",
        f"if not fabs(ct) > {_COS_LIMIT!r}:",
        "    check_theta(s4)",
        "ctsf = ct * sf; ctcf = ct * cf; stsf = st * sf; stcf = st * cf",
        "r00 = cp * ct; r01 = cp * stsf - sp * cf; r02 = sp * sf + cp * stcf",
        "r10 = sp * ct; r11 = cp * cf + sp * stsf; r12 = sp * stcf - cp * sf",
        "if cN or cE or cD:",
        "    ucb = r00 * cN + r10 * cE - st * cD",
        "    vcb = r01 * cN + r11 * cE + ctsf * cD",
        "    wcb = r02 * cN + r12 * cE + ctcf * cD",
        "    ur = uu - ucb; vr = vv - vcb; wr = ww - wcb",
        "    tx = qq * wcb - rr * vcb; ty = rr * ucb - pp * wcb; tz = pp * vcb - qq * ucb",
        "else:",
        "    ur = uu; vr = vv; wr = ww",
        "    tx = ty = tz = 0.0",
        "aur = fabs(ur); avr = fabs(vr); awr = fabs(wr)",
        "ap = fabs(pp); aq = fabs(qq); ar = fabs(rr)",
    ]
    L.append("dr = s12; ds = s13" if Tf > 0.0 else "dr = dr_cmd; ds = ds_cmd")
    L.append("n = s14" if Tp > 0.0 else "n = n_cmd")
    L += [f"T = {kT!r} * n * fabs(n)",
          f"if T > {Tmax!r}:",
          f"    T = {Tmax!r}",
          f"elif T < {-Tmax!r}:",
          f"    T = {-Tmax!r}",
          "u2 = ur * ur"]
    for name, terms in zip(_FORCE_NAMES, _force_terms(p, F, A, kK), strict=True):
        L.append(f"{name} = {_sum_code(terms)}")
    L.append("tt = st / ct; sq = sf * qq + cf * rr")
    out = list(_KINEMATICS)
    out += [_sum_code([(Mi[i][j], names[j]) for j in range(6)]) for i in range(6)]
    if Tf > 0.0:
        out += [f"(dr_cmd - dr) * {1.0 / Tf!r}", f"(ds_cmd - ds) * {1.0 / Tf!r}"]
    else:
        out += ["0.0", "0.0"]
    out.append(f"(n_cmd - n) * {1.0 / Tp!r}" if Tp > 0.0 else "0.0")
    return L, out


def _input_prelude(p: RemusParams) -> list[str]:
    """Statements unpacking the input list u (constant over a step)."""
    lim = float(p.fin_limit)
    return [
        "dr_cmd = u[0]; ds_cmd = u[1]; n_cmd = u[2]",
        f"dr_cmd = {lim!r} if dr_cmd > {lim!r} else {-lim!r} if dr_cmd < {-lim!r} else dr_cmd",
        f"ds_cmd = {lim!r} if ds_cmd > {lim!r} else {-lim!r} if ds_cmd < {-lim!r} else ds_cmd",
        "tX = u[3]; tY = u[4]; tZ = u[5]; tK = u[6]; tM = u[7]; tN = u[8]",
        "cN = u[9]; cE = u[10]; cD = u[11]",
    ]


def _indent(lines: list[str], n: int) -> list[str]:
    return [" " * n + ln for ln in lines]


def fast_rhs_source(p: RemusParams) -> str:
    """Python source of the fast RHS ``f(x, u) -> list`` for ``p``: constants inlined,
    zero terms dropped."""
    body, out = _rhs_body(p)
    L = ["def f(x, u):",
         *_indent(_input_prelude(p), 4),
         "    s3 = x[3]; s4 = x[4]; s5 = x[5]; s6 = x[6]; s7 = x[7]; s8 = x[8]",
         "    s9 = x[9]; s10 = x[10]; s11 = x[11]; s12 = x[12]; s13 = x[13]; s14 = x[14]",
         *_indent(body, 4),
         "    return [",
         *(f"        {e}," for e in out),
         "    ]"]
    return "\n".join(L) + "\n"


def fast_rk4_source(p: RemusParams) -> str:
    """Python source of ``rk4(x, u, h, nsub) -> list``: ``nsub`` classical RK4 steps of
    h/nsub with the fast RHS inlined four times (no calls, no temporary lists)."""
    body, out = _rhs_body(p)
    L = ["def rk4(x, u, h, nsub):",
         *_indent(_input_prelude(p), 4),
         "    " + "; ".join(f"x{i} = x[{i}]" for i in range(15)),
         "    dt = h / nsub; hdt = 0.5 * dt; sixth = dt / 6.0",
         "    for _ in range(nsub):"]
    for stage, (prev, c) in enumerate(((None, None), (1, "hdt"), (2, "hdt"), (3, "dt")),
                                      start=1):
        if prev is None:
            L.append("        " + "; ".join(f"s{i} = x{i}" for i in range(3, 15)))
        else:
            L.append("        " + "; ".join(f"s{i} = x{i} + {c} * k{prev}_{i}"
                                            for i in range(3, 15)))
        L += _indent(body, 8)
        L += [f"        k{stage}_{i} = {e}" for i, e in enumerate(out)]
    L += [f"        x{i} += sixth * (k1_{i} + k4_{i} + 2.0 * (k2_{i} + k3_{i}))"
          for i in range(15)]
    L.append("    return [" + ", ".join(f"x{i}" for i in range(15)) + "]")
    return "\n".join(L) + "\n"


def _compile(source: str, name: str, p: RemusParams):
    namespace = {"cos": math.cos, "sin": math.sin, "fabs": abs, "check_theta": _check_theta}
    code = compile(source, f"<remus6dof {name} for {p.name}>", "exec")
    exec(code, namespace)  # noqa: S102 - generated from numbers only, no user strings
    return namespace[name]


def make_fast_rhs(p: RemusParams):
    """Scalar fast path of ``rhs``: returns ``f(x, u) -> list`` (15 floats) for sequences x, u.

    The same equations as ``rhs`` expanded into monomials with the coefficients
    of ``p`` inlined, structural zeros dropped and M^-1 precomputed per block
    (``fast_rhs_source`` shows the code). Tests check it equals ``rhs`` to
    1e-12 for both shipped sets and for sets with every offset nonzero.
    Numbers are Python floats throughout: numpy scalars are ~10x slower here.
    """
    return _compile(fast_rhs_source(p), "f", p)


def make_fast_rk4(p: RemusParams):
    """``rk4(x, u, h, nsub) -> list``: RK4 with the fast RHS inlined (``fast_rk4_source``);
    tested equal to rk4_step on ``rhs`` to round-off."""
    return _compile(fast_rk4_source(p), "rk4", p)


@lru_cache(maxsize=16)
def _fast_rhs_for(p: RemusParams):
    return make_fast_rhs(p)


def rhs_fast(t: float, x, u, params: RemusParams) -> np.ndarray:
    """The fast path with the ``rhs`` signature (cached per parameter set)."""
    return np.array(_fast_rhs_for(params)(list(map(float, x)), list(map(float, u))))


def inputs_vector(inputs: PlantInputs) -> list[float]:
    """PlantInputs -> the 12-entry input list u of ``rhs``."""
    tau = np.asarray(inputs.tau_ext, dtype=float)
    cur = np.asarray(inputs.current_ned, dtype=float)
    if tau.shape != (6,) or cur.shape != (3,):
        raise ValueError(f"PlantInputs: tau_ext must have 6 entries and current_ned 3, got "
                         f"shapes {tau.shape} and {cur.shape}")
    u = [float(inputs.rudder), float(inputs.stern_plane), float(inputs.propeller_rpm),
         *tau.tolist(), *cur.tolist()]
    if not math.isfinite(sum(u)):
        bad = [f"{name}={v!r}" for name, v in zip(INPUT_NAMES, u, strict=True)
               if not math.isfinite(v)]
        raise ValueError(f"PlantInputs: non-finite input(s) {', '.join(bad)}")
    return u


class Remus6DOFPlant:
    """Prestero's 6-DOF REMUS as a plant.interface.Plant, integrated with fixed-step RK4.

    State: 15 floats ``[eta, nu, rudder, stern_plane, rpm]``. ``step`` holds the
    inputs over h and takes ``substeps`` RK4 steps of h/substeps with the fast RHS.
    """

    n_states = N_STATES

    def __init__(self, params: RemusParams | None = None, substeps: int = 1) -> None:
        if substeps < 1 or int(substeps) != substeps:
            raise ValueError(f"Remus6DOFPlant: substeps must be a positive integer, "
                             f"got {substeps!r}")
        self.params = params or load_parameter_set()
        self.substeps = int(substeps)
        self._f = make_fast_rhs(self.params)
        self._rk4 = make_fast_rk4(self.params)

    def initial_state(self, eta0: np.ndarray, nu0: np.ndarray,
                      actuators: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """[eta0, nu0, rudder, stern_plane, rpm]; the actuators start at ``actuators``
        (default at rest; pass e.g. (0, 0, 1500) to start cruising with the propeller
        already spinning). Fin angles are saturated to the fin limit."""
        eta0 = np.asarray(eta0, dtype=float)
        nu0 = np.asarray(nu0, dtype=float)
        if eta0.shape != (6,) or nu0.shape != (6,):
            raise ValueError(f"Remus6DOFPlant.initial_state: eta0 and nu0 must have 6 entries, "
                             f"got shapes {eta0.shape} and {nu0.shape}")
        if not (np.all(np.isfinite(eta0)) and np.all(np.isfinite(nu0))):
            raise ValueError(f"Remus6DOFPlant.initial_state: non-finite eta0 {eta0} or nu0 {nu0}")
        _check_theta(float(eta0[4]))
        dr, ds, n = (float(a) for a in actuators)
        if not all(math.isfinite(a) for a in (dr, ds, n)):
            raise ValueError(f"Remus6DOFPlant.initial_state: non-finite actuators {actuators}")
        p = self.params
        return np.concatenate([eta0, nu0, [saturate_fin(dr, p), saturate_fin(ds, p), n]])

    def _sync_lagless(self, x: list[float], u: list[float]) -> None:
        """With a zero time constant the actuator state is the (saturated) command."""
        p = self.params
        if p.fin_time_constant == 0.0:
            x[X_RUDDER] = min(max(u[U_RUDDER], -p.fin_limit), p.fin_limit)
            x[X_STERN] = min(max(u[U_STERN], -p.fin_limit), p.fin_limit)
        if p.prop_time_constant == 0.0:
            x[X_RPM] = u[U_RPM]

    def step(self, x: np.ndarray, inputs: PlantInputs, t: float, h: float) -> np.ndarray:
        u = inputs_vector(inputs)
        return self.step_u(x, u, h)

    def step_u(self, x, u: list[float], h: float) -> np.ndarray:
        """``step`` with the input list u of ``rhs`` (the benchmark's hot path)."""
        if not (math.isfinite(h) and h >= 0.0):
            raise ValueError(f"Remus6DOFPlant.step: h must be finite and >= 0, got {h!r}")
        xs = x.tolist() if isinstance(x, np.ndarray) else [float(a) for a in x]
        if len(xs) != N_STATES:
            raise ValueError(f"Remus6DOFPlant.step: state must have {N_STATES} entries, "
                             f"got {len(xs)}")
        self._sync_lagless(xs, u)
        xs = self._rk4(xs, u, float(h), self.substeps)
        if not math.isfinite(sum(xs)):  # any NaN or inf makes the sum non-finite
            raise FloatingPointError(f"Remus6DOFPlant.step: state became non-finite: {xs}")
        return np.array(xs)

    def outputs(self, x: np.ndarray, inputs: PlantInputs) -> PlantOutputs:
        """eta, nu, ``J(eta) nu``, depth, speed and surge speed through the water, actuators.

        ``u_water = nu_r[0] = u - (R^T v_c)[0]`` is computed here, not in the RHS
        (the step cost is unchanged).

        R(Theta) is computed once, inside J (``outputs_reference`` computes it
        twice); the numbers are the same, bit for bit (a test checks it).
        """
        p = self.params
        x = np.asarray(x, dtype=float)
        u = inputs_vector(inputs)
        eta, nu = x[ETA].copy(), x[NU].copy()
        dr, ds, n = actuator_positions(x, u, p)
        Jm = J(eta)
        R = np.ascontiguousarray(Jm[:3, :3])  # rotation(phi, theta, psi), as J copied it in
        v_r = nu[:3] - R.T @ np.array(u[U_CURRENT])
        return PlantOutputs(eta=eta, nu=nu, eta_dot=Jm @ nu, depth=float(eta[2]),
                            speed=math.sqrt(v_r.dot(v_r)), rudder_actual=dr,
                            stern_plane_actual=ds, propeller_rpm_actual=n,
                            u_water=float(v_r[0]))

    def outputs_reference(self, x: np.ndarray, inputs: PlantInputs) -> PlantOutputs:
        """``outputs`` written with current_body and np.linalg.norm (the slower original)."""
        p = self.params
        x = np.asarray(x, dtype=float)
        u = np.array(inputs_vector(inputs))
        eta, nu = x[ETA].copy(), x[NU].copy()
        dr, ds, n = actuator_positions(x, u, p)
        nu_r = nu - current_body(eta, u[U_CURRENT])
        return PlantOutputs(eta=eta, nu=nu, eta_dot=J(eta) @ nu, depth=float(eta[2]),
                            speed=float(np.linalg.norm(nu_r[:3])), rudder_actual=dr,
                            stern_plane_actual=ds, propeller_rpm_actual=n,
                            u_water=float(nu_r[0]))


# ---------------------------------------------------------------- C emitter
# The native RemusPlant runs the same equations as the fast path above: the C source comes
# from the same pieces (_force_monomials, _force_terms, _KINEMATICS, the statement order of
# _rhs_body). The coefficients are FMU parameters there, so the constants the Python folds
# at generation time are folded in C at setup (remus6dof_coef), with the same operations in
# the same order: a _Sym records each operation as C text instead of doing it.

class _Sym:
    """A coefficient known at run time only: the C expression computing it."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:  # how _sum_code writes a coefficient
        return self.text

    def __eq__(self, other: object) -> bool:  # never a known 0.0, 1.0 or -1.0
        return other is self

    def __ne__(self, other: object) -> bool:
        return other is not self

    __hash__ = object.__hash__

    @staticmethod
    def _c(o) -> str:
        return o.text if isinstance(o, _Sym) else repr(float(o))

    def __add__(self, o):
        return _Sym(f"({self.text} + {_Sym._c(o)})")

    def __radd__(self, o):
        return _Sym(f"({_Sym._c(o)} + {self.text})")

    def __sub__(self, o):
        return _Sym(f"({self.text} - {_Sym._c(o)})")

    def __rsub__(self, o):
        return _Sym(f"({_Sym._c(o)} - {self.text})")

    def __mul__(self, o):
        return _Sym(f"({self.text} * {_Sym._c(o)})")

    def __rmul__(self, o):
        return _Sym(f"({_Sym._c(o)} * {self.text})")

    def __truediv__(self, o):
        return _Sym(f"({self.text} / {_Sym._c(o)})")

    def __neg__(self):
        return _Sym(f"(-{self.text})")


class _SymParams:
    """RemusParams whose every coefficient is the C field ``p->name``."""

    def __getattr__(self, name: str) -> _Sym:
        from .params import COEFFICIENTS
        if name not in COEFFICIENTS:
            raise AttributeError(name)
        return _Sym(f"p->{name}")


def _c_added_mass() -> list[list]:
    """M_A(p) with the run-time coefficients, its structural zeros as 0.0 (as M_A builds it)."""
    p = _SymParams()
    A: list[list] = [[0.0] * 6 for _ in range(6)]
    A[0][0] = -p.X_udot
    A[1][1], A[1][5] = -p.Y_vdot, -p.Y_rdot
    A[2][2], A[2][4] = -p.Z_wdot, -p.Z_qdot
    A[3][3] = -p.K_pdot
    A[4][2], A[4][4] = -p.M_wdot, -p.M_qdot
    A[5][1], A[5][5] = -p.N_vdot, -p.N_rdot
    return A


def _c_parts() -> tuple[list[str], list[list[tuple]], int]:
    """(setup statements filling c->k[], the six force term lists over c->k[], slot count)."""
    p = _SymParams()
    F = _force_monomials(p)
    A = _c_added_mass()
    kK = _Sym("c->kK")
    setup: list[str] = []
    forces = []
    for terms in _force_terms(p, F, A, kK):
        row = []
        for c, e in terms:
            if isinstance(c, _Sym) and c.text != "c->kK":
                setup.append(f"c->k[{len(setup)}] = {c.text};")
                c = _Sym(f"c->k[{len(setup) - 1}]")
            row.append((c, e))
        forces.append(row)
    return setup, forces, len(setup)


def _c_body() -> tuple[list[str], list[str]]:
    """The C twin of _rhs_body: statements over s3..s14 and the inputs, the 15 x_dot
    expressions; returns 1 with *theta set when the pitch reaches the singularity."""
    _, forces, _ = _c_parts()
    names = _FORCE_NAMES
    L = [
        "const double uu = s6, vv = s7, ww = s8, pp = s9, qq = s10, rr = s11;",
        "const double cf = cos(s3), sf = sin(s3), ct = cos(s4), st = sin(s4);",
        "const double cp = cos(s5), sp = sin(s5);",
        "double ctsf, ctcf, stsf, stcf, r00, r01, r02, r10, r11, r12, ur, vr, wr, tx, ty, tz;",
        "double aur, avr, awr, ap, aq, ar, dr, ds, n, T, u2, X, Y, Z, K, Mm, N, tt, sq;",
        f"if (!(fabs(ct) > {_COS_LIMIT!r})) {{",
        "    *theta = s4;",
        "    return 1;",
        "}",
        "ctsf = ct * sf; ctcf = ct * cf; stsf = st * sf; stcf = st * cf;",
        "r00 = cp * ct; r01 = cp * stsf - sp * cf; r02 = sp * sf + cp * stcf;",
        "r10 = sp * ct; r11 = cp * cf + sp * stsf; r12 = sp * stcf - cp * sf;",
        "if (cN != 0.0 || cE != 0.0 || cD != 0.0) {",
        "    const double ucb = r00 * cN + r10 * cE - st * cD;",
        "    const double vcb = r01 * cN + r11 * cE + ctsf * cD;",
        "    const double wcb = r02 * cN + r12 * cE + ctcf * cD;",
        "    ur = uu - ucb; vr = vv - vcb; wr = ww - wcb;",
        "    tx = qq * wcb - rr * vcb; ty = rr * ucb - pp * wcb; tz = pp * vcb - qq * ucb;",
        "} else {",
        "    ur = uu; vr = vv; wr = ww;",
        "    tx = ty = tz = 0.0;",
        "}",
        "aur = fabs(ur); avr = fabs(vr); awr = fabs(wr);",
        "ap = fabs(pp); aq = fabs(qq); ar = fabs(rr);",
        "if (c->fin_lag) { dr = s12; ds = s13; } else { dr = dr_cmd; ds = ds_cmd; }",
        "n = c->prop_lag ? s14 : n_cmd;",
        "T = c->kT * n * fabs(n);",
        "if (T > c->thrust_limit) {",
        "    T = c->thrust_limit;",
        "} else if (T < -c->thrust_limit) {",
        "    T = -c->thrust_limit;",
        "}",
        "u2 = ur * ur;",
    ]
    for name, terms in zip(names, forces, strict=True):
        L.append(f"{name} = {_sum_code(terms)};")
    L.append("tt = st / ct; sq = sf * qq + cf * rr;")
    out = list(_KINEMATICS)
    out += [_sum_code([(_Sym(f"c->mi[{i}][{j}]"), names[j]) for j in range(6)])
            for i in range(6)]
    out += ["c->fin_lag ? (dr_cmd - dr) * c->inv_fin_tc : 0.0",
            "c->fin_lag ? (ds_cmd - ds) * c->inv_fin_tc : 0.0",
            "c->prop_lag ? (n_cmd - n) * c->inv_prop_tc : 0.0"]
    return L, out


C_HEADER_NAME = "remus6dof_rhs.h"


def c_rhs_header() -> str:
    """remus6dof_rhs.h: the folded-constant record and the RK4 of the native RemusPlant."""
    _, _, nk = _c_parts()
    return f"""/* Generated by remus_cosim.plant.remus6dof (c_rhs_header); do not edit. */
#ifndef REMUS6DOF_RHS_H
#define REMUS6DOF_RHS_H

#include "remus_params.h"

#define REMUS6DOF_NK {nk}
/* |cos(theta)| must exceed this (THETA_LIMIT = 89 deg): the Euler-angle singularity check */
#define REMUS6DOF_COS_LIMIT {_COS_LIMIT!r}

/* What the Python fast path inlines as constants, folded at setup in the same order. */
typedef struct {{
    double k[REMUS6DOF_NK]; /* coefficients of the generalised forces, generator order */
    double mi[6][6];        /* M^-1 per decoupled block (filled by the caller) */
    double kT, kK, thrust_limit, fin_limit, inv_fin_tc, inv_prop_tc;
    int fin_lag, prop_lag;  /* fin_time_constant > 0, prop_time_constant > 0 */
}} Remus6dofCoef;

/* Every field but mi, from the coefficients p. */
void remus6dof_coef(const RemusParams *p, Remus6dofCoef *c);

/* nsub classical RK4 steps of h / nsub on x (15 states), inputs u (12) held: the Python
 * fast_rk4_source. Returns 0, or 1 (x unchanged, *theta = the pitch) when a stage reached
 * the Euler singularity. */
int remus6dof_rk4(const Remus6dofCoef *c, double x[15], const double u[12], double h,
                  long nsub, double *theta);

#endif
"""


def c_rhs_source() -> str:
    """remus6dof_rhs.c: remus6dof_coef and remus6dof_rk4 (the fast_rk4_source of the Python,
    statement for statement, with the coefficients read from a Remus6dofCoef)."""
    setup, _, _ = _c_parts()
    body, out = _c_body()
    L = ["/* Generated by remus_cosim.plant.remus6dof (c_rhs_source); do not edit. */",
         f'#include "{C_HEADER_NAME}"', "", "#include <math.h>", "",
         "void remus6dof_coef(const RemusParams *p, Remus6dofCoef *c) {",
         *_indent(setup, 4),
         "    c->kT = p->X_prop_nominal / (p->rpm_nominal * p->rpm_nominal);",
         "    c->kK = p->K_prop / p->X_prop_nominal;",
         "    c->thrust_limit = p->thrust_limit;",
         "    c->fin_limit = p->fin_limit;",
         "    c->fin_lag = p->fin_time_constant > 0.0;",
         "    c->prop_lag = p->prop_time_constant > 0.0;",
         "    c->inv_fin_tc = c->fin_lag ? 1.0 / p->fin_time_constant : 0.0;",
         "    c->inv_prop_tc = c->prop_lag ? 1.0 / p->prop_time_constant : 0.0;",
         "}", "",
         "int remus6dof_rk4(const Remus6dofCoef *c, double x[15], const double u[12], double h,",
         "                  long nsub, double *theta) {",
         "    const double lim = c->fin_limit;",
         "    double dr_cmd = u[0], ds_cmd = u[1];",
         "    const double n_cmd = u[2];",
         "    const double tX = u[3], tY = u[4], tZ = u[5], tK = u[6], tM = u[7], tN = u[8];",
         "    const double cN = u[9], cE = u[10], cD = u[11];",
         "    const double dt = h / (double)nsub, hdt = 0.5 * dt, sixth = dt / 6.0;",
         "    double " + ", ".join(f"x{i} = x[{i}]" for i in range(15)) + ";",
         "    long it;",
         "    dr_cmd = dr_cmd > lim ? lim : dr_cmd < -lim ? -lim : dr_cmd;",
         "    ds_cmd = ds_cmd > lim ? lim : ds_cmd < -lim ? -lim : ds_cmd;",
         "    for (it = 0; it < nsub; it++) {"]
    for stage in range(1, 5):
        L.append("        double " + ", ".join(f"k{stage}_{i}" for i in range(15)) + ";")
    for stage, (prev, cf) in enumerate(((None, None), (1, "hdt"), (2, "hdt"), (3, "dt")),
                                       start=1):
        L.append("        {")
        if prev is None:
            L.append("            const double " + ", ".join(f"s{i} = x{i}" for i in range(3, 15))
                     + ";")
        else:
            L.append("            const double " + ", ".join(
                f"s{i} = x{i} + {cf} * k{prev}_{i}" for i in range(3, 15)) + ";")
        L += _indent(body, 12)
        L += [f"            k{stage}_{i} = {e};" for i, e in enumerate(out)]
        L.append("        }")
    L += [f"        x{i} += sixth * (k1_{i} + k4_{i} + 2.0 * (k2_{i} + k3_{i}));"
          for i in range(15)]
    L += ["    }", *(f"    x[{i}] = x{i};" for i in range(15)), "    return 0;", "}"]
    return "\n".join(L) + "\n"
