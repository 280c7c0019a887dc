/* RemusFossenPlant: Fossen's REMUS 100 (plant/fossen.py behind fmus/models/fossen_plant.py and
 * fmus/models/plant_base.py), the C twin of the Python kind.
 *
 * Every expression follows plant/fossen.py term by term and in the same association (Python
 * evaluates a * b * c as (a * b) * c), so the two kinds round alike. Python's `**` is pow(),
 * math.radians multiplies by pi/180. The numpy products (H^T M_CG H, the matrix inverse, the
 * rotations in the outputs) are written out in the order numpy's OpenBLAS evaluates them for
 * these sizes; see the functions below. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"
#include "plant_common.h"

#define PI 3.14159265358979323846
#define LAG_SUBSTEP_RATIO 2.5 /* RK4 is stable on x_dot = -x/T for h < 2.785 T */

/* ------------------------------------------------------------------ small helpers */

/* Python's float ** float for the finite arguments used here (CPython float_pow: x ** 0 is 1,
 * a negative base with an integral exponent is raised as -x and the sign restored). */
static double py_pow(double x, double y) {
    if (y == 0.0) return 1.0;
    if (x < 0.0 && y == floor(y)) {
        double r = pow(-x, y);
        return fmod(y, 2.0) != 0.0 ? -r : r;
    }
    return pow(x, y);
}

/* Python's max(a, b) and min(a, b): the first argument unless the second is strictly beyond */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

/* numpy's A @ x for a C-contiguous 3x3 A (OpenBLAS dgemv_t, the three-row tail of its
 * Haswell kernel as compiled with contraction): fma(a2, x2, fma(a0, x0, a1 x1)). */
static double row_dot_gemv(const double a[3], const double x[3]) {
    return fma(a[2], x[2], fma(a[0], x[0], a[1] * x[1]));
}

/* numpy's A.T @ x and v.dot(v) for three entries: (a0 x0 + a1 x1) + a2 x2, no fused step */
static double dot3_seq(double a0, double a1, double a2, const double x[3]) {
    return a0 * x[0] + a1 * x[1] + a2 * x[2];
}

/* ------------------------------------------------------------------ model matrices */

/* Lamb's k-factors of a prolate spheroid a > b > 0 (plant/fossen.py lamb_k_factors) */
static void lamb_k_factors(double a, double b, double k[3]) {
    double e = sqrt(1.0 - py_pow(b / a, 2.0));
    double log_term = log((1.0 + e) / (1.0 - e));
    double e2 = py_pow(e, 2.0), e3 = py_pow(e, 3.0), e4 = py_pow(e, 4.0);
    double alpha_0 = 2.0 * (1.0 - e2) / e3 * (0.5 * log_term - e);
    double beta_0 = 1.0 / e2 - (1.0 - e2) / (2.0 * e3) * log_term;
    double d = beta_0 - alpha_0;
    k[0] = alpha_0 / (2.0 - alpha_0);
    k[1] = beta_0 / (2.0 - beta_0);
    k[2] = e4 * d / ((2.0 - e2) * (2.0 * e2 - (2.0 - e2) * d));
}

/* numpy's C = A @ B for 6x6 float64 (OpenBLAS dgemm, Haswell kernel): each entry accumulated
 * over k in order with fused multiply-adds, from zero. */
static void matmul6(const double A[36], const double B[36], double C[36]) {
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
            double acc = 0.0;
            for (int k = 0; k < 6; ++k) acc = fma(A[6 * i + k], B[6 * k + j], acc);
            C[6 * i + j] = acc;
        }
}

/* np.linalg.inv(M) as numpy's OpenBLAS computes it: dgesv(M, I), which for a 6x6 matrix is
 * the unblocked left-looking LU getf2 and the blocked triangular solves of getrs (blocks of 4
 * and 2 rows, the Haswell kernels' unroll): the vector kernels' sums fused multiply-adds from
 * zero, the scalar code's (dot products, row tails, the solve within a block) not fused; the
 * diagonal applied as its reciprocal. Matched bit for bit against numpy on the mass matrices
 * of this model (CG on or off the centre line, random sizes: tests/fmus/native).
 * Returns 0 if M is singular (numpy raises LinAlgError). */
static int invert6(const double M[36], double inv[36]) {
    double a[36]; /* a[6 * i + j]: row i, column j; L below the diagonal, U on and above */
    int piv[6];
    memcpy(a, M, sizeof a);
    for (int j = 0; j < 6; ++j) {
        double b[6];
        for (int i = 0; i < 6; ++i) b[i] = a[6 * i + j];
        for (int i = 0; i < j; ++i) { /* the earlier row interchanges, on this column */
            double tmp = b[i];
            b[i] = b[piv[i]];
            b[piv[i]] = tmp;
        }
        for (int i = 1; i < j; ++i) { /* U[0:j, j] = L[0:j, 0:j]^-1 b (dot products) */
            double acc = 0.0;
            for (int k = 0; k < i; ++k) acc += a[6 * i + k] * b[k];
            b[i] -= acc;
        }
        /* b[j:] -= L[j:, 0:j] U[0:j, j] (gemv): rows in whole groups of 4 by the vector
         * kernel (fused), the last (6 - j) mod 4 rows by its scalar tail (not fused) */
        int tail = 6 - ((6 - j) & 3);
        for (int i = j; i < 6 && j > 0; ++i) {
            double acc = 0.0;
            for (int k = 0; k < j; ++k)
                acc = i >= tail ? acc + a[6 * i + k] * b[k] : fma(a[6 * i + k], b[k], acc);
            b[i] -= acc;
        }
        int p = j; /* the first largest |b[i]| */
        for (int i = j + 1; i < 6; ++i)
            if (fabs(b[i]) > fabs(b[p])) p = i;
        piv[j] = p;
        for (int i = 0; i < 6; ++i) a[6 * i + j] = b[i];
        if (a[6 * p + j] == 0.0) return 0;
        if (p != j)
            for (int k = 0; k <= j; ++k) {
                double tmp = a[6 * j + k];
                a[6 * j + k] = a[6 * p + k];
                a[6 * p + k] = tmp;
            }
        double r = 1.0 / a[6 * j + j];
        for (int i = j + 1; i < 6; ++i) a[6 * i + j] *= r;
    }
    for (int col = 0; col < 6; ++col) {
        double y[6];
        for (int i = 0; i < 6; ++i) y[i] = i == col ? 1.0 : 0.0;
        for (int j = 0; j < 6; ++j) {
            double tmp = y[j];
            y[j] = y[piv[j]];
            y[piv[j]] = tmp;
        }
        /* L y = P e_col: rows 0..3, then rows 4..5 after the block update by rows 0..3 */
        for (int i = 0; i < 4; ++i)
            for (int k = i + 1; k < 4; ++k) y[k] -= y[i] * a[6 * k + i];
        for (int rr = 4; rr < 6; ++rr) {
            double acc = 0.0;
            for (int k = 0; k < 4; ++k) acc = fma(a[6 * rr + k], y[k], acc);
            y[rr] -= acc;
        }
        y[5] -= y[4] * a[6 * 5 + 4];
        /* U z = y: rows 5..4, then rows 3..0 after the block update by rows 4..5 */
        y[5] *= 1.0 / a[6 * 5 + 5];
        y[4] -= y[5] * a[6 * 4 + 5];
        y[4] *= 1.0 / a[6 * 4 + 4];
        for (int rr = 0; rr < 4; ++rr) {
            double acc = 0.0;
            for (int k = 4; k < 6; ++k) acc = fma(a[6 * rr + k], y[k], acc);
            y[rr] -= acc;
        }
        for (int i = 3; i >= 0; --i) {
            y[i] *= 1.0 / a[6 * i + i];
            for (int k = 0; k < i; ++k) y[k] -= y[i] * a[6 * k + i];
        }
        for (int i = 0; i < 6; ++i) inv[6 * i + col] = y[i];
    }
    return 1;
}

/* Fossen's cross-flow stations x_i = -L/2 + i L/n as weighted prefix sums (plant/fossen.py
 * crossflow_station_table): Qk[j] = dx sum_{i<j} x_i^k, the sum accumulated in station order.
 * j = n + 1 gives the totals Tk. */
/* Station indices run to n + 1 for an int n (an FMI Integer): long long keeps n + 1 exact. */
static double station(const FossenModel *c, long long i) {
    return c->cf_x0 + (double)i * c->cf_dx;
}

static void station_prefix(const FossenModel *c, long long j, double q[4]) {
    if (c->cf_tabulated) {
        for (int k = 0; k < 4; ++k) q[k] = c->cf_Q[k][j];
        return;
    }
    for (int k = 0; k < 4; ++k) {
        double acc = 0.0;
        for (long long i = 0; i < j; ++i) acc += py_pow(station(c, i), (double)k);
        q[k] = j == 0 ? 0.0 : acc * c->cf_dx;
    }
}

static void crossflow_station_table(FossenModel *c, double length, int n) {
    c->cf_n = n;
    c->cf_tabulated = 0;
    if (n == 0) return;
    c->cf_dx = length / (double)n;
    c->cf_inv_dx = 1.0 / c->cf_dx;
    c->cf_x0 = -length / 2.0;
    if (n <= FOSSEN_CF_TABLE_STRIPS) {
        for (int k = 0; k < 4; ++k) {
            double acc = 0.0;
            c->cf_Q[k][0] = 0.0;
            for (int i = 0; i <= n; ++i) {
                acc += py_pow(station(c, i), (double)k);
                c->cf_Q[k][i + 1] = acc * c->cf_dx;
            }
            c->cf_T[k] = c->cf_Q[k][n + 1];
        }
        c->cf_tabulated = 1;
    } else {
        station_prefix(c, (long long)n + 1, c->cf_T);
    }
}

/* build_model of plant/fossen.py from the FMU parameters; 0 if M is singular */
static int build_model(const double *v, FossenModel *c) {
    double length = v[VR_length], diameter = v[VR_diameter], rho = v[VR_rho];
    double a = length / 2.0, b = diameter / 2.0;
    double m = 4.0 / 3.0 * PI * rho * a * py_pow(b, 2.0);
    double W = m * v[VR_g];
    double B = W; /* neutrally buoyant (Fossen) */
    double I_x = 2.0 / 5.0 * m * py_pow(b, 2.0);
    double I_y = 1.0 / 5.0 * m * (py_pow(a, 2.0) + py_pow(b, 2.0));
    double xg = v[VR_x_g], yg = v[VR_y_g], zg = v[VR_z_g];
    /* H = [[I, S(r_g)^T], [0, I]]; M_RB = H^T diag(m, m, m, I_cg) H (CG -> CO) */
    double H[36] = {0}, HT[36], Dg[36] = {0}, HTD[36], M[36], k[3];
    for (int i = 0; i < 6; ++i) H[6 * i + i] = 1.0;
    /* smtrx(r_g) = [[0, -z, y], [z, 0, -x], [-y, x, 0]], transposed into H[:3, 3:] */
    H[0 * 6 + 4] = zg, H[0 * 6 + 5] = -yg;
    H[1 * 6 + 3] = -zg, H[1 * 6 + 5] = xg;
    H[2 * 6 + 3] = yg, H[2 * 6 + 4] = -xg;
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) HT[6 * i + j] = H[6 * j + i];
    Dg[0] = Dg[7] = Dg[14] = m;
    Dg[21] = I_x, Dg[28] = I_y, Dg[35] = I_y;
    matmul6(HT, Dg, HTD);
    matmul6(HTD, H, M); /* M_RB for now */
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) c->I[3 * i + j] = M[6 * (3 + i) + 3 + j];
    lamb_k_factors(a, b, k);
    c->A[0] = m * k[0];
    c->A[1] = m * k[1];
    c->A[2] = m * k[1];
    c->A[3] = v[VR_roll_added_inertia_ratio] * I_x;
    c->A[4] = k[2] * I_y;
    c->A[5] = k[2] * I_y;
    for (int i = 0; i < 6; ++i) M[6 * i + i] += c->A[i]; /* M = M_RB + M_A */
    if (!invert6(M, c->Minv)) return 0;
    /* CG offset only in z: M^-1 couples surge-pitch and sway-roll, nothing else */
    c->sparse = 1;
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
            int coupled = i == j || (i == 0 && j == 4) || (i == 4 && j == 0) ||
                          (i == 1 && j == 3) || (i == 3 && j == 1);
            if (!coupled && c->Minv[6 * i + j] != 0.0) c->sparse = 0;
        }
    double gm = W * (zg - v[VR_z_b]); /* metacentric restoring, N m */
    double omega_roll = sqrt(gm / M[21]), omega_pitch = sqrt(gm / M[28]);
    c->D[0] = M[0] / v[VR_T_surge];
    c->D[1] = M[7] / v[VR_T_sway];
    c->D[2] = M[14] / v[VR_T_heave];
    c->D[3] = 2.0 * v[VR_zeta_roll] * omega_roll * M[21];
    c->D[4] = 2.0 * v[VR_zeta_pitch] * omega_pitch * M[28];
    c->D[5] = M[35] / v[VR_T_yaw];
    c->fade = v[VR_damping_fade];
    double S = v[VR_lift_area_ratio] * length * diameter;
    double AR = py_pow(diameter, 2.0) / S;
    double half_rho = 0.5 * rho, Dp = v[VR_prop_diameter];
    c->m = m, c->xg = xg, c->yg = yg, c->zg = zg;
    c->WmB = W - B;
    c->gx = W * xg - B * v[VR_x_b];
    c->gy = W * yg - B * v[VR_y_b];
    c->gz = W * zg - B * v[VR_z_b];
    c->qS = half_rho * S;
    c->CL_a = PI * AR / (1.0 + sqrt(1.0 + py_pow(AR / 2.0, 2.0)));
    c->CD_0 = v[VR_hull_cd] * PI * py_pow(b, 2.0) / S;
    c->ind_k = 1.0 / (PI * v[VR_oswald] * AR);
    c->cf_k = -half_rho * diameter * v[VR_crossflow_cd_2d];
    c->half_L = length / 2.0;
    crossflow_station_table(c, length, (int)v[VR_crossflow_strips]);
    c->thrust_k = (1.0 - v[VR_thrust_deduction]) * rho * py_pow(Dp, 4.0);
    c->torque_k = v[VR_prop_roll_torque_scale] * rho * py_pow(Dp, 5.0);
    c->KT_0 = v[VR_KT_0];
    c->KT_J = (v[VR_KT_max] - v[VR_KT_0]) / v[VR_J_max];
    c->KQ_0 = v[VR_KQ_0];
    c->KQ_J = (v[VR_KQ_max] - v[VR_KQ_0]) / v[VR_J_max];
    c->ja_k = v[VR_advance_speed_ratio] / Dp;
    c->k_rud = half_rho * v[VR_rudder_area] * v[VR_CL_rudder];
    c->k_stern = half_rho * v[VR_stern_plane_area] * v[VR_CL_stern_plane];
    c->x_fin = v[VR_x_fin];
    c->inv_Tf = 1.0 / v[VR_fin_time_constant];
    c->inv_Tn = 1.0 / v[VR_prop_time_constant];
    c->fin_limit = v[VR_fin_limit_deg] * (PI / 180.0);
    c->rpm_min = v[VR_rpm_min];
    c->rpm_max = v[VR_rpm_max];
    c->max_substep = LAG_SUBSTEP_RATIO * py_min(v[VR_fin_time_constant],
                                                v[VR_prop_time_constant]);
    return 1;
}

/* ------------------------------------------------------------------ right-hand side */

/* The prepared inputs of prepare_inputs: commands clipped to the limits, tau_ext, current */
typedef struct {
    double rud_c, stern_c, rpm_c, tau[6], cur[3];
} FossenInputs;

#define RHS_OK 0
#define RHS_SINGULAR 1  /* theta at the Euler singularity */
/* Where Python raises on a non-finite intermediate value, so the step fails with its message
 * (the C functions would return NaN and the step would be discarded all the same): */
#define RHS_NOT_FINITE 2 /* math.ceil of the cross-flow station index of a NaN flow */
#define RHS_DOMAIN 3     /* math.cos / math.sin of an infinite angle */
#define RHS_ZERO_DIV 4   /* a float division by zero in crossflow_integrals */

/* Exact int |s| s dx and int x |s| s dx over [-L/2, L/2], s = v_r + x r (crossflow_integrals) */
static int crossflow_integrals(double v_r, double r, double h, double *I0, double *I1) {
    if (fabs(v_r) >= fabs(r) * h) {
        double h3 = h * h * h;
        if (v_r >= 0.0) {
            *I0 = 2.0 * h * v_r * v_r + 2.0 * h3 * r * r / 3.0;
            *I1 = 4.0 * h3 * v_r * r / 3.0;
        } else {
            *I0 = -2.0 * h * v_r * v_r - 2.0 * h3 * r * r / 3.0;
            *I1 = -4.0 * h3 * v_r * r / 3.0;
        }
        return RHS_OK;
    }
    /* reached with r == 0 (or r * r == 0) only when v_r is NaN or tiny: Python divides by 0 */
    if (3.0 * r == 0.0 || r * r == 0.0) return RHS_ZERO_DIV;
    double s1 = v_r - r * h, s2 = v_r + r * h;
    double g1 = s1 * s1 * fabs(s1), g2 = s2 * s2 * fabs(s2);
    *I0 = (g2 - g1) / (3.0 * r);
    *I1 = ((g2 * s2 - g1 * s1) / 4.0 - v_r * (g2 - g1) / 3.0) / (r * r);
    return RHS_OK;
}

/* x_dot of the 15-state model (plant/fossen.py _rhs), term for term */
static int fossen_rhs(const FossenModel *c, const FossenInputs *u, const double x[15],
                      double xd[15], double *theta_out) {
    const double *Mi = c->Minv;
    double phi = x[3], theta = x[4], psi = x[5];
    double uu = x[6], v = x[7], w = x[8], p = x[9], q = x[10], r = x[11];
    double rud = x[12], stern = x[13], rpm = x[14];
    if (isinf(phi) || isinf(theta) || isinf(psi)) return RHS_DOMAIN;
    double cphi = cos(phi), sphi = sin(phi);
    double cth = cos(theta), sth = sin(theta);
    double cpsi = cos(psi), spsi = sin(psi);
    if (fabs(cth) < 1e-9) {
        *theta_out = theta;
        return RHS_SINGULAR;
    }
    double R11 = cpsi * cth, R12 = -spsi * cphi + cpsi * sth * sphi;
    double R13 = spsi * sphi + cpsi * cphi * sth;
    double R21 = spsi * cth, R22 = cpsi * cphi + sphi * sth * spsi;
    double R23 = -cpsi * sphi + sth * spsi * cphi;
    double R31 = -sth, R32 = cth * sphi, R33 = cth * cphi;
    double cN = u->cur[0], cE = u->cur[1], cD = u->cur[2];
    /* current in body axes, v_c^b = R^T v_c^n, and the relative velocity */
    double uc = R11 * cN + R21 * cE + R31 * cD;
    double vc = R12 * cN + R22 * cE + R32 * cD;
    double wc = R13 * cN + R23 * cE + R33 * cD;
    double ur = uu - uc, vr = v - vc, wr = w - wc;
    double Urh2 = ur * ur + vr * vr;
    double Urv2 = ur * ur + wr * wr;
    double Ur2 = Urh2 + wr * wr;
    double Ur = sqrt(Ur2);

    double X = u->tau[0], Y = u->tau[1], Z = u->tau[2];
    double K = u->tau[3], Mm = u->tau[4], N = u->tau[5];

    /* propeller (rpm >= 0 by the limits) */
    double n = rpm / 60.0;
    double jn = c->ja_k * Ur * n;
    X += c->thrust_k * (c->KT_0 * n * n + c->KT_J * jn);
    K += c->torque_k * (c->KQ_0 * n * n + c->KQ_J * jn);

    /* fins: Fossen's delta_r = -rudder (his positive rudder turns to starboard) */
    double fr = c->k_rud * Urh2;
    double fs = c->k_stern * Urv2;
    double Y_r = fr * rud;
    double Z_s = -fs * stern;
    X -= fr * rud * rud + fs * stern * stern;
    Y += Y_r;
    Z += Z_s;
    Mm -= c->x_fin * Z_s;
    N += c->x_fin * Y_r;

    /* hull lift and drag in the vertical plane; flow from astern mirrors the spheroid */
    if (Urv2 > 0.0) {
        double Urv = sqrt(Urv2);
        int aft = ur < 0.0;
        double ua = aft ? -ur : ur;
        double ca = ua / Urv, sa = wr / Urv;
        double CL = c->CL_a * atan2(wr, ua);
        double CD = c->CD_0 + CL * CL * c->ind_k;
        double Fd = c->qS * Ur2 * CD;
        double Fl = c->qS * Ur2 * CL;
        double Xh = -ca * Fd + sa * Fl;
        X += aft ? -Xh : Xh;
        Z += -sa * Fd - ca * Fl;
    } else {
        X -= c->qS * Ur2 * c->CD_0;
    }

    /* cross-flow drag, horizontal plane: Fossen's station sum, or the exact integral */
    if (c->cf_n == 0) {
        double I0, I1;
        int st = crossflow_integrals(vr, r, c->half_L, &I0, &I1);
        if (st != RHS_OK) return st;
        Y += c->cf_k * I0;
        N += c->cf_k * I1;
    } else {
        long long ms = (long long)c->cf_n + 1, j;
        double kk, Q[4];
        if (r == 0.0) {
            j = 0;
            kk = vr > 0.0 ? c->cf_k : -c->cf_k;
        } else {
            double s = py_min(py_max(0.5 * (double)(ms - 1) - vr / r * c->cf_inv_dx, 0.0),
                              (double)ms);
            if (isnan(s)) return RHS_NOT_FINITE; /* Python: ceil(nan) raises */
            j = (long long)ceil(s);
            kk = r > 0.0 ? c->cf_k : -c->cf_k;
        }
        station_prefix(c, j, Q);
        double v2 = vr * vr, vr2 = 2.0 * vr * r, r2 = r * r;
        const double *T = c->cf_T;
        Y += kk * (v2 * T[0] + vr2 * T[1] + r2 * T[2] - 2.0 * (v2 * Q[0] + vr2 * Q[1] + r2 * Q[2]));
        N += kk * (v2 * T[1] + vr2 * T[2] + r2 * T[3] - 2.0 * (v2 * Q[1] + vr2 * Q[2] + r2 * Q[3]));
    }

    /* C_RB(nu_r) nu_r: m (w x v + w x (w x r_g)), w x (I_o w) + m r_g x (w x v) */
    double m = c->m, xg = c->xg, yg = c->yg, zg = c->zg;
    const double *I = c->I;
    double oxv1 = q * wr - r * vr;
    double oxv2 = r * ur - p * wr;
    double oxv3 = p * vr - q * ur;
    double oxg1 = q * zg - r * yg;
    double oxg2 = r * xg - p * zg;
    double oxg3 = p * yg - q * xg;
    double Iw1 = I[0] * p + I[1] * q + I[2] * r;
    double Iw2 = I[3] * p + I[4] * q + I[5] * r;
    double Iw3 = I[6] * p + I[7] * q + I[8] * r;
    X -= m * (oxv1 + q * oxg3 - r * oxg2);
    Y -= m * (oxv2 + r * oxg1 - p * oxg3);
    Z -= m * (oxv3 + p * oxg2 - q * oxg1);
    K -= (q * Iw3 - r * Iw2) + m * (yg * oxv3 - zg * oxv2);
    Mm -= (r * Iw1 - p * Iw3) + m * (zg * oxv1 - xg * oxv3);
    N -= (p * Iw2 - q * Iw1) + m * (xg * oxv2 - yg * oxv1);

    /* C_A(nu_r) nu_r with the Munk moment terms zeroed */
    const double *A = c->A;
    Y += A[2] * wr * p;
    Z -= A[1] * vr * p;
    K -= (A[2] - A[1]) * wr * vr + (A[5] - A[4]) * r * q;
    Mm -= (A[3] - A[5]) * r * p;
    N -= (A[4] - A[3]) * q * p;

    /* linear damping D(nu_r) nu_r */
    double ef = exp(-c->fade * Ur);
    X -= c->D[0] * ef * ur;
    Y -= c->D[1] * ef * vr;
    Z -= c->D[2] * wr;
    K -= c->D[3] * p;
    Mm -= c->D[4] * q;
    N -= c->D[5] * r;

    /* restoring g(eta) of W at r_g and B at r_b */
    X -= c->WmB * sth;
    Y += c->WmB * cth * sphi;
    Z += c->WmB * cth * cphi;
    K -= -c->gy * cth * cphi + c->gz * cth * sphi;
    Mm -= c->gz * sth + c->gx * cth * cphi;
    N -= -c->gx * cth * sphi - c->gy * sth;

    /* nu_dot = M^-1 tau + nu_c_dot, nu_c_dot = -(omega x v_c^b) */
    double nd[6];
    if (c->sparse) {
        nd[0] = Mi[0] * X + Mi[4] * Mm;
        nd[1] = Mi[7] * Y + Mi[9] * K;
        nd[2] = Mi[14] * Z;
        nd[3] = Mi[19] * Y + Mi[21] * K;
        nd[4] = Mi[24] * X + Mi[28] * Mm;
        nd[5] = Mi[35] * N;
    } else {
        for (int i = 0; i < 6; ++i) {
            const double *row = Mi + 6 * i;
            nd[i] = row[0] * X + row[1] * Y + row[2] * Z + row[3] * K + row[4] * Mm + row[5] * N;
        }
    }
    xd[0] = R11 * uu + R12 * v + R13 * w;
    xd[1] = R21 * uu + R22 * v + R23 * w;
    xd[2] = R31 * uu + R32 * v + R33 * w;
    xd[3] = p + (sphi * q + cphi * r) * sth / cth;
    xd[4] = cphi * q - sphi * r;
    xd[5] = (sphi * q + cphi * r) / cth;
    xd[6] = nd[0] + (vc * r - wc * q);
    xd[7] = nd[1] + (wc * p - uc * r);
    xd[8] = nd[2] + (uc * q - vc * p);
    xd[9] = nd[3];
    xd[10] = nd[4];
    xd[11] = nd[5];
    xd[12] = (u->rud_c - rud) * c->inv_Tf;
    xd[13] = (u->stern_c - stern) * c->inv_Tf;
    xd[14] = (u->rpm_c - rpm) * c->inv_Tn;
    return RHS_OK;
}

/* Classical RK4 on the 15 states (plant/fossen.py rk4_advance), into x_out */
static int rk4_advance(const FossenModel *c, const FossenInputs *u, const double x0[15],
                       double h, int substeps, double x_out[15], double *theta_out) {
    double dt = h / (double)substeps;
    double half = 0.5 * dt, sixth = dt / 6.0;
    double x[15], xs[15], k1[15], k2[15], k3[15], k4[15];
    int st;
    memcpy(x, x0, sizeof x);
    for (int s = 0; s < substeps; ++s) {
        if ((st = fossen_rhs(c, u, x, k1, theta_out)) != RHS_OK) return st;
        for (int i = 0; i < 15; ++i) xs[i] = x[i] + half * k1[i];
        if ((st = fossen_rhs(c, u, xs, k2, theta_out)) != RHS_OK) return st;
        for (int i = 0; i < 15; ++i) xs[i] = x[i] + half * k2[i];
        if ((st = fossen_rhs(c, u, xs, k3, theta_out)) != RHS_OK) return st;
        for (int i = 0; i < 15; ++i) xs[i] = x[i] + dt * k3[i];
        if ((st = fossen_rhs(c, u, xs, k4, theta_out)) != RHS_OK) return st;
        for (int i = 0; i < 15; ++i) x[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    }
    memcpy(x_out, x, sizeof x);
    return RHS_OK;
}

/* prepare_inputs: the commands clipped to the actuator limits, in the project's signs */
static void prepare_inputs(const Instance *inst, FossenInputs *u) {
    const FossenModel *c = &inst->s.c;
    PlantInputs in;
    double lim = c->fin_limit;
    plant_read_inputs(inst, &in);
    u->rud_c = py_min(py_max(in.rudder, -lim), lim);
    u->stern_c = py_min(py_max(in.stern_plane, -lim), lim);
    u->rpm_c = py_min(py_max(in.propeller_rpm, c->rpm_min), c->rpm_max);
    memcpy(u->tau, in.tau_ext, sizeof u->tau);
    memcpy(u->cur, in.current_ned, sizeof u->cur);
}

/* ------------------------------------------------------------------ outputs */

/* FossenRemus100Plant.outputs: eta_dot = [R nu[:3], T nu[3:]], nu_r = nu[:3] - R^T v_c,
 * speed = sqrt(nu_r . nu_r), written into the output ports (PlantSlave.write_outputs) */
static void write_outputs(Instance *inst, const double x[15]) {
    const double *nu = x + 6, *cur = inst->v + VR_current_ned_1;
    double R[3][3], T[3][3], vr[3];
    double phi = x[3], theta = x[4];
    PlantOutputs y;
    plant_rotation(phi, theta, x[5], R);
    double cphi = cos(phi), sphi = sin(phi), cth = cos(theta), tth = tan(theta);
    T[0][0] = 1.0, T[0][1] = sphi * tth, T[0][2] = cphi * tth;
    T[1][0] = 0.0, T[1][1] = cphi, T[1][2] = -sphi;
    T[2][0] = 0.0, T[2][1] = sphi / cth, T[2][2] = cphi / cth;
    for (int i = 0; i < 6; ++i) y.eta[i] = x[i], y.nu[i] = nu[i];
    for (int i = 0; i < 3; ++i) y.eta_dot[i] = row_dot_gemv(R[i], nu);
    for (int i = 0; i < 3; ++i) y.eta_dot[3 + i] = row_dot_gemv(T[i], nu + 3);
    for (int i = 0; i < 3; ++i) vr[i] = nu[i] - dot3_seq(R[0][i], R[1][i], R[2][i], cur);
    y.depth = x[2];
    y.speed = sqrt(dot3_seq(vr[0], vr[1], vr[2], vr));
    y.u_water = vr[0];
    y.rudder_actual = x[12];
    y.stern_plane_actual = x[13];
    y.propeller_rpm_actual = x[14];
    plant_write_outputs(inst, &y);
}

/* ------------------------------------------------------------------ parameters */

static void add_problem(char *buf, size_t size, const char *text) {
    size_t used = strlen(buf);
    if (used + 1 >= size) return;
    if (used > 0) {
        strncat(buf, "; ", size - used - 1);
        used = strlen(buf);
    }
    strncat(buf, text, size - used - 1);
}

typedef struct {
    int vr;
    const char *name;
} NamedParam;

/* FossenRemus100Params.__post_init__ after the finiteness check (done by the framework) */
static int check_params(const double *v, char *buf, size_t size) {
    static const NamedParam positive[] = {
        {VR_rho, "rho"}, {VR_g, "g"}, {VR_length, "length"}, {VR_diameter, "diameter"},
        {VR_hull_cd, "hull_cd"}, {VR_lift_area_ratio, "lift_area_ratio"},
        {VR_oswald, "oswald"}, {VR_T_surge, "T_surge"}, {VR_T_sway, "T_sway"},
        {VR_T_heave, "T_heave"}, {VR_T_yaw, "T_yaw"}, {VR_prop_diameter, "prop_diameter"},
        {VR_J_max, "J_max"}, {VR_rudder_area, "rudder_area"},
        {VR_stern_plane_area, "stern_plane_area"}, {VR_fin_limit_deg, "fin_limit_deg"},
        {VR_fin_time_constant, "fin_time_constant"},
        {VR_prop_time_constant, "prop_time_constant"}, {VR_rpm_max, "rpm_max"}};
    static const NamedParam non_negative[] = {
        {VR_roll_added_inertia_ratio, "roll_added_inertia_ratio"}, {VR_zeta_roll, "zeta_roll"},
        {VR_zeta_pitch, "zeta_pitch"}, {VR_damping_fade, "damping_fade"},
        {VR_crossflow_cd_2d, "crossflow_cd_2d"}, {VR_KT_0, "KT_0"}, {VR_KQ_0, "KQ_0"},
        {VR_rpm_min, "rpm_min"}};
    char one[256], a[32], b[32];
    int problems = 0;
    buf[0] = '\0';
    for (size_t i = 0; i < sizeof positive / sizeof positive[0]; ++i)
        if (v[positive[i].vr] <= 0.0) {
            snprintf(one, sizeof one, "%s: must be > 0, got %s", positive[i].name,
                     fmt_real(a, v[positive[i].vr]));
            add_problem(buf, size, one), ++problems;
        }
    for (size_t i = 0; i < sizeof non_negative / sizeof non_negative[0]; ++i)
        if (v[non_negative[i].vr] < 0.0) {
            snprintf(one, sizeof one, "%s: must be >= 0, got %s", non_negative[i].name,
                     fmt_real(a, v[non_negative[i].vr]));
            add_problem(buf, size, one), ++problems;
        }
    if (v[VR_diameter] >= v[VR_length]) {
        snprintf(one, sizeof one, "diameter: must be < length for a prolate spheroid, got %s >= %s",
                 fmt_real(a, v[VR_diameter]), fmt_real(b, v[VR_length]));
        add_problem(buf, size, one), ++problems;
    }
    if (v[VR_rpm_min] > v[VR_rpm_max]) {
        snprintf(one, sizeof one, "rpm_min: must be <= rpm_max, got %s > %s",
                 fmt_real(a, v[VR_rpm_min]), fmt_real(b, v[VR_rpm_max]));
        add_problem(buf, size, one), ++problems;
    }
    if (!(0.0 <= v[VR_thrust_deduction] && v[VR_thrust_deduction] < 1.0)) {
        snprintf(one, sizeof one, "thrust_deduction: must be in [0, 1), got %s",
                 fmt_real(a, v[VR_thrust_deduction]));
        add_problem(buf, size, one), ++problems;
    }
    if (v[VR_z_g] - v[VR_z_b] <= 0.0) {
        snprintf(one, sizeof one, "z_g: the CG must lie below the CB (z_g > z_b) for the roll and "
                 "pitch natural frequencies, got z_g=%s, z_b=%s", fmt_real(a, v[VR_z_g]),
                 fmt_real(b, v[VR_z_b]));
        add_problem(buf, size, one), ++problems;
    }
    return problems;
}

static int all_finite(const double *a, size_t n) {
    for (size_t i = 0; i < n; ++i)
        if (!isfinite(a[i])) return 0;
    return 1;
}

/* ------------------------------------------------------------------ the model contract */

int model_setup(Instance *inst) {
    const double *v = inst->v;
    char buf[2048], a[32];
    if (check_params(v, buf, sizeof buf) > 0) {
        fmu_log_error(inst, "initialization failed: FossenRemus100Params: %s", buf);
        return MODEL_ERROR;
    }
    FossenModel c;
    memset(&c, 0, sizeof c);
    if (!build_model(v, &c)) {
        fmu_log_error(inst, "initialization failed: FossenRemus100Params: the mass matrix is "
                      "singular (length = %s, diameter = %s)", fmt_real(a, v[VR_length]),
                      fmt_real(buf, v[VR_diameter]));
        return MODEL_ERROR;
    }
    const double scalars[] = {c.m, c.fade, c.WmB, c.gx, c.gy, c.gz, c.qS, c.CL_a, c.CD_0,
                              c.ind_k, c.cf_k, c.thrust_k, c.torque_k, c.KT_J, c.KQ_J, c.ja_k,
                              c.k_rud, c.k_stern, c.inv_Tf, c.inv_Tn, c.fin_limit,
                              c.max_substep};
    if (!all_finite(scalars, sizeof scalars / sizeof scalars[0]) || !all_finite(c.I, 9) ||
        !all_finite(c.A, 6) || !all_finite(c.D, 6) || !all_finite(c.Minv, 36) ||
        !all_finite(c.cf_T, 4)) {
        fmu_log_error(inst, "initialization failed: FossenRemus100Params: the derived model "
                      "constants (mass, inertia, damping, propeller and fin gains) are not "
                      "finite for these parameters");
        return MODEL_ERROR;
    }
    /* FossenRemus100Plant.initial_state: [eta0, nu0, 0, 0, 0] */
    double x[15] = {0};
    plant_initial_eta_nu(inst, x, x + 6);
    if (fabs(cos(x[4])) < 1e-6) {
        fmu_log_error(inst, "initialization failed: FossenRemus100Plant.initial_state: eta0[4] "
                      "(theta) at +/-90 deg is the Euler-angle singularity");
        return MODEL_ERROR;
    }
    inst->s.c = c;
    memcpy(inst->s.x, x, sizeof x);
    write_outputs(inst, inst->s.x);
    return MODEL_OK;
}

int model_step(Instance *inst, double t, double h) {
    const FossenModel *c = &inst->s.c;
    int substeps = (int)inst->v[VR_substeps];
    char why[512], a[32], b[32];
    if (h / (double)substeps > c->max_substep) {
        snprintf(why, sizeof why, "FossenRemus100Plant.step: substep h/substeps = %.4g s "
                 "exceeds %.4g s (RK4 would be unstable on the %.4g s actuator lag); raise "
                 "substeps to at least %.0f", h / (double)substeps, c->max_substep,
                 c->max_substep / LAG_SUBSTEP_RATIO, ceil(h / c->max_substep));
        return plant_step_failed(inst, t, h, why);
    }
    FossenInputs u;
    prepare_inputs(inst, &u);
    double x[15], theta = 0.0;
    int st = rk4_advance(c, &u, inst->s.x, h, substeps, x, &theta);
    if (st == RHS_SINGULAR) {
        snprintf(why, sizeof why, "Fossen REMUS 100: pitch theta = %s rad is at the Euler "
                 "singularity (+/-90 deg); J(eta) is undefined", fmt_real(a, theta));
        return plant_step_failed(inst, t, h, why);
    }
    if (st == RHS_NOT_FINITE)
        return plant_step_failed(inst, t, h, "cannot convert float NaN to integer");
    if (st == RHS_DOMAIN) return plant_step_failed(inst, t, h, "math domain error");
    if (st == RHS_ZERO_DIV) return plant_step_failed(inst, t, h, "float division by zero");
    if (!all_finite(x, 15)) { /* FossenRemus100Plant.step names every non-finite entry */
        char list[128] = "[";
        for (int i = 0, n = 0; i < 15; ++i)
            if (!isfinite(x[i])) {
                snprintf(a, sizeof a, "%s%d", n++ ? ", " : "", i);
                strncat(list, a, sizeof list - strlen(list) - 2);
            }
        strncat(list, "]", sizeof list - strlen(list) - 1);
        snprintf(why, sizeof why, "FossenRemus100Plant.step: state diverged at t = %s "
                 "(non-finite entries %s) over a step of %s s", fmt_real(a, t), list,
                 fmt_real(b, h));
        return plant_step_failed(inst, t, h, why);
    }
    if (plant_check_state(inst, x, 15, t, h) != MODEL_OK) return MODEL_DISCARD;
    memcpy(inst->s.x, x, sizeof x);
    write_outputs(inst, inst->s.x);
    return MODEL_OK;
}
