/* RbfSmcController, native kind: the paper's adaptive RBF neural-network sliding-mode law.
 *
 * The twin of fmus/models/rbf_smc.py over controller/rbf_smc.py (read those for the law
 * and its options). Per channel i, over one communication step [t, t + h]:
 *
 *   e, de from the mode front end          s = de + Lambda clip(e, +/-e_max)  (s = clip(e)
 *   h_j = exp(-||x - c_j||^2 / (2 b^2))      for the first-order surge channel)
 *   f_hat = W_i . h                         tau = sat(f_hat + Kv s + (eps_N + b_d) shape(s))
 *   W_i += exact ZOH integral of Gamma (h s - leakage) over h (held while tau_i is clipped
 *   with freeze_when_saturated), then the projection ||W||_F <= W_max.
 *
 * The floating-point operations are those of the Python in the same order, so both kinds
 * give the same numbers: numpy's sum of a row (pairwise, 8 partial sums from 8 entries on)
 * and OpenBLAS's dot product of the weights with themselves (16 fused multiply-add lanes)
 * are written out below. The one known difference: numpy evaluates tanh on arrays with its
 * own SIMD code, which may differ from libm's tanh in the last bit (robust = "tanh"). */
#include <math.h>
#include <stddef.h>

#include "model.h"

#if defined(__clang__)
/* a * b + c must stay two roundings, as numpy computes it (clang contracts by default) */
#pragma STDC FP_CONTRACT OFF
#endif

enum { ROBUST_SIGN = 1, ROBUST_SAT, ROBUST_TANH, ROBUST_NONE };
enum { LEAKAGE_NONE = 1, LEAKAGE_SIGMA, LEAKAGE_E };

#define PRESET (-1.0)

/* ------------------------------------------------------------------ mode presets
 * controller/rbf_smc.py PAPER_STEERING, PAPER_DIVING, AUV_6DOF, per channel of the mode. */
typedef struct {
    double Lambda[RBF_MAX_CHANNELS], Kv[RBF_MAX_CHANNELS], eps_N[RBF_MAX_CHANNELS],
        b_d[RBF_MAX_CHANNELS], Gamma[RBF_MAX_CHANNELS];
    int n_nodes;
    double centre_units[7]; /* the centres are 0.05 times these (paper_centres(0.05 * row)) */
    double width;
    int robust;
    double phi;
    int leakage;
    double e_max[RBF_MAX_CHANNELS]; /* HUGE_VAL: no clip */
    int has_e_max;                  /* the preset's e_max is not None */
} RbfPreset;

static const RbfPreset PRESETS[3] = {
    {{2.0, 2.0, 0.0}, {100.0, 100.0, 0.0}, {0.75, 0.75, 0.0}, {0.25, 0.25, 0.0},
     {15.0, 15.0, 0.0}, 7, {-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5}, 1.0, ROBUST_SIGN, 0.05,
     LEAKAGE_NONE, {HUGE_VAL, HUGE_VAL, HUGE_VAL}, 0},
    {{2.0, 2.0, 0.0}, {100.0, 100.0, 0.0}, {0.5, 0.5, 0.0}, {0.1, 0.1, 0.0},
     {15.0, 15.0, 0.0}, 5, {-1.0, -0.5, 0.0, 0.5, 1.0, 0.0, 0.0}, 3.0, ROBUST_SIGN, 0.05,
     LEAKAGE_NONE, {HUGE_VAL, HUGE_VAL, HUGE_VAL}, 0},
    {{1.0, 1.0, 1.0}, {20.0, 30.0, 30.0}, {0.2, 0.1, 0.1}, {0.0, 0.0, 0.0},
     {2.0, 2.0, 2.0}, 5, {-1.0, -0.5, 0.0, 0.5, 1.0, 0.0, 0.0}, 3.0, ROBUST_TANH, 0.05,
     LEAKAGE_NONE, {HUGE_VAL, 0.2, 0.2}, 1},
};

static const char *const GAIN_NAMES[5] = {"Lambda", "Kv", "eps_N", "b_d", "Gamma"};

/* ------------------------------------------------------------------ numerics */

/* numpy's pairwise summation of n contiguous doubles (the inner loop of np.add.reduce):
 * sequential below 8 entries, else 8 partial sums combined as a tree, the rest added
 * one by one; above 128 entries split in two halves (a multiple of 8 first). */
static double pairwise_sum(const double *a, size_t n)
{
    if (n < 8) {
        double res = 0.0;
        size_t i;
        for (i = 0; i < n; i++) {
            res += a[i];
        }
        return res;
    }
    if (n <= 128) {
        double r[8];
        double res;
        size_t i;
        int j;
        for (j = 0; j < 8; j++) {
            r[j] = a[j];
        }
        for (i = 8; i < n - (n % 8); i += 8) {
            for (j = 0; j < 8; j++) {
                r[j] += a[i + (size_t)j];
            }
        }
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) {
            res += a[i];
        }
        return res;
    }
    {
        size_t n2 = n / 2;
        n2 -= n2 % 8;
        return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
    }
}

/* x . x as numpy's 1-D dot computes it through OpenBLAS (the Haswell/Zen kernel): the
 * first n - n % 16 entries in 16 fused multiply-add lanes (4 vectors of 4), folded
 * high half onto low half, the 4 vectors pairwise, then the 2 lanes; the rest added
 * one product at a time. math.sqrt of this is _frobenius of controller/rbf_smc.py. */
static double self_dot(const double *x, size_t n)
{
    size_t n1 = n - n % 16;
    size_t i;
    double dot = 0.0;
    if (n1 > 0) {
        double acc[4][4] = {{0.0}};
        double t[4][2];
        double u0, u1;
        int k, l;
        for (i = 0; i < n1; i += 16) {
            for (k = 0; k < 4; k++) {
                for (l = 0; l < 4; l++) {
                    const double v = x[i + (size_t)(4 * k + l)];
                    acc[k][l] = fma(v, v, acc[k][l]);
                }
            }
        }
        for (k = 0; k < 4; k++) {
            t[k][0] = acc[k][0] + acc[k][2];
            t[k][1] = acc[k][1] + acc[k][3];
        }
        u0 = (t[0][0] + t[1][0]) + (t[2][0] + t[3][0]);
        u1 = (t[0][1] + t[1][1]) + (t[2][1] + t[3][1]);
        dot = u0 + u1;
    }
    for (i = n1; i < n; i++) {
        dot += x[i] * x[i];
    }
    return dot;
}

static double frobenius(const double *W, size_t n)
{
    return sqrt(self_dot(W, n));
}

/* np.sign: 0 for +/-0, NaN for NaN */
static double sign_of(double x)
{
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : (x == 0.0 ? 0.0 : x));
}

/* np.maximum(x, b) and np.minimum(x, b) as the Python picks them: the second operand on a
 * tie, NaN in x propagated */
static double max_of(double x, double b)
{
    return (x > b || x != x) ? x : b;
}

static double min_of(double x, double b)
{
    return (x < b || x != x) ? x : b;
}

/* (1 - exp(-x)) / x with its limit at 0 (_phi1 of controller/rbf_smc.py) */
static double phi1(double x)
{
    if (fabs(x) > 1e-8) {
        return -expm1(-x) / x;
    }
    return 1.0 - x / 2.0;
}

/* np.linspace(-span, span, n)[k], n >= 2 (numpy's arithmetic: k * step + start, the
 * last entry exactly stop; a step that underflows to 0 scales k / div by delta) */
static double linspace_at(double span, int n, int k)
{
    const double start = -span;
    const double delta = span - start;
    const double div = (double)(n - 1);
    const double step = delta / div;
    if (k == n - 1) {
        return span;
    }
    if (step == 0.0) {
        return ((double)k / div) * delta + start;
    }
    return (double)k * step + start;
}

/* ------------------------------------------------------------------ mode front end
 * controller/api.py channel_signals, guidance.DepthToPitch, allocation (per channel). */

typedef struct {
    double e[RBF_MAX_CHANNELS], de[RBF_MAX_CHANNELS];
    double x_d[RBF_MAX_CHANNELS], x_d_dot[RBF_MAX_CHANNELS], x_d_ddot[RBF_MAX_CHANNELS];
    int first_order[RBF_MAX_CHANNELS];
    double theta_d, e_z, u;
    int theta_clipped;
} Signals;

/* (a + pi) % (2 pi) - pi with Python's float remainder (the sign of the divisor) */
static double wrap_angle(double a)
{
    const double two_pi = 2.0 * 3.14159265358979323846;
    const double x = a + 3.14159265358979323846;
    double mod = fmod(x, two_pi);
    if (mod != 0.0) {
        if (mod < 0.0) {
            mod += two_pi;
        }
    } else {
        mod = copysign(0.0, two_pi);
    }
    return mod - 3.14159265358979323846;
}

static void front_end(const Instance *inst, Signals *sig)
{
    const ModelState *p = &inst->s;
    const double *v = inst->v;
    const double *eta = &v[VR_eta_1], *eta_dot = &v[VR_eta_dot_1];
    const double *eta_d = &v[VR_eta_d_1], *eta_d_dot = &v[VR_eta_d_dot_1];
    const double *eta_d_ddot = &v[VR_eta_d_ddot_1];
    int k;
    sig->theta_d = 0.0;
    sig->e_z = 0.0;
    sig->u = 0.0;
    sig->theta_clipped = 0;
    if (p->mode != ITEM_mode_auv_6dof) {
        for (k = 0; k < p->n_ch; k++) {
            const int i = p->ch[k];
            sig->e[k] = eta_d[i] - eta[i];
            sig->de[k] = eta_d_dot[i] - eta_dot[i];
            sig->x_d[k] = eta_d[i];
            sig->x_d_dot[k] = eta_d_dot[i];
            sig->x_d_ddot[k] = eta_d_ddot[i];
            sig->first_order[k] = 0;
        }
        return;
    }
    {
        /* DepthToPitch.pitch_command */
        const double ez = eta_d[2] - eta[2];
        const double r = ez / p->depth_lookahead;
        const double theta = -atan(r) - p->depth_ki * p->z_int;
        double theta_d, theta_d_dot;
        int clipped;
        if (fabs(theta) >= p->depth_theta_max) {
            theta_d = sign_of(theta) * p->depth_theta_max;
            theta_d_dot = 0.0;
            clipped = 1;
        } else {
            theta_d = theta;
            theta_d_dot = -(eta_d_dot[2] - eta_dot[2]) / (p->depth_lookahead * (1.0 + r * r))
                          - p->depth_ki * ez;
            clipped = 0;
        }
        sig->u = p->surge_water ? v[VR_u_water] : v[VR_nu_1];
        sig->e[0] = v[VR_u_d] - sig->u;
        sig->e[1] = theta_d - eta[4];
        sig->e[2] = wrap_angle(eta_d[5] - eta[5]);
        sig->de[0] = 0.0;
        sig->de[1] = theta_d_dot - eta_dot[4];
        sig->de[2] = eta_d_dot[5] - eta_dot[5];
        sig->x_d[0] = v[VR_u_d];
        sig->x_d[1] = theta_d;
        sig->x_d[2] = eta_d[5];
        sig->x_d_dot[0] = 0.0;
        sig->x_d_dot[1] = theta_d_dot;
        sig->x_d_dot[2] = eta_d_dot[5];
        sig->x_d_ddot[0] = 0.0;
        sig->x_d_ddot[1] = 0.0;
        sig->x_d_ddot[2] = eta_d_ddot[5];
        sig->first_order[0] = 1;
        sig->first_order[1] = 0;
        sig->first_order[2] = 0;
        sig->theta_d = theta_d;
        sig->e_z = ez;
        sig->theta_clipped = clipped;
    }
}

/* max(u * u, u_min ** 2) as Python's max picks it (the first on a tie) */
static double alloc_u2(const ModelState *p, double u)
{
    const double a = u * u;
    const double b = pow(p->alloc_u_min, 2.0);
    return b > a ? b : a;
}

static double thrust(const ModelState *p, double rpm)
{
    const double r = rpm / p->alloc_rpm_nominal;
    return p->alloc_X_prop_nominal * r * fabs(r);
}

/* AllocationParams.limits_scalar: bounds of (X, M, N) reachable at surge speed u */
static void alloc_limits(const ModelState *p, double u, double lo[3], double hi[3])
{
    const double u2 = alloc_u2(p, u);
    const double m = fabs(p->alloc_M_uuds) * u2 * p->alloc_fin_limit;
    const double n = fabs(p->alloc_N_uudr) * u2 * p->alloc_fin_limit;
    lo[0] = thrust(p, p->alloc_rpm_min);
    lo[1] = -m;
    lo[2] = -n;
    hi[0] = thrust(p, p->alloc_rpm_max);
    hi[1] = m;
    hi[2] = n;
}

/* float(np.clip(x, lo, hi)): a tie keeps x, NaN stays NaN */
static double clip(double x, double lo, double hi)
{
    x = (x >= lo || x != x) ? x : lo;
    return (x <= hi || x != x) ? x : hi;
}

/* allocation.allocate_scalar: (rudder, stern_plane, propeller_rpm) */
static void allocate(const ModelState *p, double X, double M, double N, double u, double *rudder,
                     double *stern, double *rpm)
{
    const double u2 = alloc_u2(p, u);
    const double dr = N / (p->alloc_N_uudr * u2);
    const double ds = M / (p->alloc_M_uuds * u2);
    const double n = p->alloc_rpm_nominal * sign_of(X) * sqrt(fabs(X) / p->alloc_X_prop_nominal);
    *rudder = clip(dr, -p->alloc_fin_limit, p->alloc_fin_limit);
    *stern = clip(ds, -p->alloc_fin_limit, p->alloc_fin_limit);
    *rpm = clip(n, p->alloc_rpm_min, p->alloc_rpm_max);
}

/* ------------------------------------------------------------------ the law */

typedef struct {
    double tau[6], s[6], f_hat[6];
    double rudder, stern_plane, propeller_rpm, W_norm, theta_d;
} Outputs;

/* The outputs at t from the weights in inst->s and the inputs in inst->v; with W_new (and
 * z_new) the state after a step of h (RbfSmc._step_arrays). */
static void law(const Instance *inst, double h, Outputs *out, double *W_new, double *z_new)
{
    const ModelState *p = &inst->s;
    const size_t m = (size_t)p->n_nodes;
    const size_t n_w = (size_t)p->n_ch * m;
    Signals sig;
    double S[RBF_MAX_CHANNELS], R[RBF_MAX_CHANNELS];
    double lo[RBF_MAX_CHANNELS], hi[RBF_MAX_CHANNELS];
    double H[RBF_MAX_NODES], prod[RBF_MAX_NODES];
    int has_bounds = 0;
    int k;
    size_t j;

    front_end(inst, &sig);
    for (j = 0; j < 6; j++) {
        out->tau[j] = 0.0;
        out->s[j] = 0.0;
        out->f_hat[j] = 0.0;
    }
    /* sliding variables */
    for (k = 0; k < p->n_ch; k++) {
        const double ec = min_of(max_of(sig.e[k], p->e_lo[k]), p->e_hi[k]);
        S[k] = sig.first_order[k] ? ec : sig.de[k] + p->Lambda[k] * ec;
    }
    /* robust term's shape */
    for (k = 0; k < p->n_ch; k++) {
        switch (p->robust) {
        case ROBUST_SIGN:
            R[k] = sign_of(S[k]);
            break;
        case ROBUST_SAT:
            R[k] = clip(S[k] / p->phi, -1.0, 1.0);
            break;
        case ROBUST_TANH:
            R[k] = tanh(S[k] / p->phi);
            break;
        default:
            R[k] = 0.0;
            break;
        }
    }
    /* output limits: tau_max and, in auv_6dof, what the actuators reach at u */
    if (p->has_tau_max) {
        for (k = 0; k < p->n_ch; k++) {
            lo[k] = -p->tau_max[k];
            hi[k] = p->tau_max[k];
        }
        has_bounds = 1;
    }
    if (p->mode == ITEM_mode_auv_6dof) {
        double alo[3], ahi[3];
        alloc_limits(p, sig.u, alo, ahi);
        for (k = 0; k < 3; k++) {
            lo[k] = has_bounds ? max_of(lo[k], alo[k]) : alo[k];
            hi[k] = has_bounds ? min_of(hi[k], ahi[k]) : ahi[k];
        }
        has_bounds = 1;
    }
    out->W_norm = frobenius(p->W, n_w);
    for (k = 0; k < p->n_ch; k++) {
        const double *row = &p->W[(size_t)k * m];
        double *row_new = &W_new[(size_t)k * m];
        double f, tau;
        int held = 0;
        /* activations h_j = exp(-||x - c_j||^2 / (2 b^2)) */
        if (!p->full_input) {
            for (j = 0; j < m; j++) {
                const double a = sig.e[k] - p->centre[j];
                const double b = sig.de[k] - p->centre[j];
                H[j] = exp(-(a * a + b * b) / p->den);
            }
        } else {
            double x[RBF_MAX_INPUTS];
            int i;
            x[0] = sig.e[k] / p->scale[0];
            x[1] = sig.de[k] / p->scale[1];
            x[2] = sig.x_d[k] / p->scale[2];
            x[3] = sig.x_d_dot[k] / p->scale[3];
            x[4] = sig.x_d_ddot[k] / p->scale[4];
            for (j = 0; j < m; j++) {
                double d2 = 0.0;
                for (i = 0; i < RBF_MAX_INPUTS; i++) {
                    const double a = x[i] - p->centre[j];
                    d2 += a * a;
                }
                H[j] = exp(-d2 / p->den);
            }
        }
        /* f_hat = sum_j W_kj h_j (numpy's row sum), tau and its limits */
        for (j = 0; j < m; j++) {
            prod[j] = row[j] * H[j];
        }
        f = 0.0 + pairwise_sum(prod, m);
        tau = f + p->Kv[k] * S[k] + p->robust_gain[k] * R[k];
        if (has_bounds) {
            const double y = min_of(max_of(tau, lo[k]), hi[k]);
            held = p->freeze && y != tau;
            tau = y;
        }
        out->tau[p->ch[k]] = tau;
        out->s[p->ch[k]] = S[k];
        out->f_hat[p->ch[k]] = f;
        /* the weights over h (exact for S and h held) */
        if (held) {
            for (j = 0; j < m; j++) {
                row_new[j] = row[j];
            }
        } else if (p->leakage == LEAKAGE_NONE) {
            const double hg = h * p->Gamma[k];
            for (j = 0; j < m; j++) {
                row_new[j] = row[j] + hg * H[j] * S[k];
            }
        } else {
            const double kappa = p->sigma * (p->leakage == LEAKAGE_E ? fabs(S[k]) : 1.0);
            const double g = p->Gamma[k];
            const double q = phi1(g * kappa * h);
            for (j = 0; j < m; j++) {
                row_new[j] = row[j] + g * (H[j] * S[k] - kappa * row[j]) * h * q;
            }
        }
    }
    if (p->W_max > 0.0) {
        const double nrm = frobenius(W_new, n_w);
        if (nrm > p->W_max) {
            const double c = p->W_max / nrm;
            for (j = 0; j < n_w; j++) {
                W_new[j] = W_new[j] * c;
            }
        }
    }
    *z_new = p->z_int;
    out->rudder = 0.0;
    out->stern_plane = 0.0;
    out->propeller_rpm = 0.0;
    out->theta_d = sig.theta_d;
    if (p->mode == ITEM_mode_auv_6dof) {
        if (!sig.theta_clipped) {
            *z_new = p->z_int + h * sig.e_z;
        }
        allocate(p, out->tau[0], out->tau[4], out->tau[5], sig.u, &out->rudder,
                 &out->stern_plane, &out->propeller_rpm);
    }
}

static void write_outputs(Instance *inst, const Outputs *out)
{
    double *v = inst->v;
    int i;
    for (i = 0; i < 6; i++) {
        v[VR_tau_1 + i] = out->tau[i];
        v[VR_s_1 + i] = out->s[i];
        v[VR_f_hat_1 + i] = out->f_hat[i];
    }
    v[VR_rudder] = out->rudder;
    v[VR_stern_plane] = out->stern_plane;
    v[VR_propeller_rpm] = out->propeller_rpm;
    v[VR_W_norm] = out->W_norm;
    v[VR_theta_d] = out->theta_d;
}

/* ------------------------------------------------------------------ parameters */

/* The channel's value of a per-DOF parameter vector (controller_base.per_dof): -1 takes
 * the preset, another negative value is refused. */
static int per_dof(Instance *inst, int vr_first, const char *name, const double *preset,
                   double *out)
{
    const ModelState *p = &inst->s;
    int k;
    for (k = 0; k < p->n_ch; k++) {
        const int i = p->ch[k];
        const double x = inst->v[vr_first + i];
        if (x == PRESET) {
            out[k] = preset[k];
        } else if (x < 0.0) {
            char b[32];
            fmu_log_error(inst, "parameter %s[%d] = %s is negative (use -1.0 for the mode preset)",
                          name, i + 1, fmt_real(b, x));
            return MODEL_ERROR;
        } else {
            out[k] = x;
        }
    }
    return MODEL_OK;
}

static int item_of(const Instance *inst, int vr)
{
    return (int)inst->v[vr];
}

static int setup_parameters(Instance *inst)
{
    ModelState *p = &inst->s;
    const double *v = inst->v;
    const int mode = item_of(inst, VR_mode);
    const RbfPreset *base;
    double gains[5][RBF_MAX_CHANNELS];
    double span, width;
    int n, k, robust, leakage;
    char b1[32];

    if (mode < 1 || mode > 3) { /* the framework checks the items: a bug */
        fmu_log_error(inst, "parameter mode = %d is not one of its items", mode);
        return MODEL_ERROR;
    }
    base = &PRESETS[mode - 1];
    p->mode = mode;
    if (mode == ITEM_mode_paper_steering) {
        p->n_ch = 2;
        p->ch[0] = 0;
        p->ch[1] = 1;
        p->ch[2] = 0;
    } else if (mode == ITEM_mode_paper_diving) {
        p->n_ch = 2;
        p->ch[0] = 2;
        p->ch[1] = 4;
        p->ch[2] = 0;
    } else {
        p->n_ch = 3;
        p->ch[0] = 0;
        p->ch[1] = 4;
        p->ch[2] = 5;
    }
    if (per_dof(inst, VR_Lambda_1, GAIN_NAMES[0], base->Lambda, gains[0]) ||
        per_dof(inst, VR_Kv_1, GAIN_NAMES[1], base->Kv, gains[1]) ||
        per_dof(inst, VR_eps_N_1, GAIN_NAMES[2], base->eps_N, gains[2]) ||
        per_dof(inst, VR_b_d_1, GAIN_NAMES[3], base->b_d, gains[3]) ||
        per_dof(inst, VR_Gamma_1, GAIN_NAMES[4], base->Gamma, gains[4])) {
        return MODEL_ERROR;
    }
    /* the network: n_nodes centres in every row at linspace(-span, span, n), or exactly the
     * preset's (0.05 times its row) when neither n_nodes nor centre_span is given */
    n = (int)v[VR_n_nodes];
    if (n == 0) {
        n = base->n_nodes;
    }
    if (n < 1 || n > RBF_MAX_NODES) {
        fmu_log_error(inst, "parameter n_nodes = %d is outside 0 .. %d", n, RBF_MAX_NODES);
        return MODEL_ERROR;
    }
    if (v[VR_centre_span] == PRESET) {
        span = 0.0;
        for (k = 0; k < base->n_nodes; k++) {
            const double c = fabs(0.05 * base->centre_units[k]);
            span = c > span ? c : span;
        }
    } else {
        span = v[VR_centre_span];
    }
    if (v[VR_centre_span] < 0.0 && v[VR_centre_span] != PRESET) {
        fmu_log_error(inst, "parameter centre_span = %s is negative",
                      fmt_real(b1, v[VR_centre_span]));
        return MODEL_ERROR;
    }
    p->full_input = item_of(inst, VR_rbf_input) == ITEM_rbf_input_full;
    p->n_nodes = n;
    if (v[VR_n_nodes] == 0.0 && v[VR_centre_span] == PRESET && !p->full_input) {
        for (k = 0; k < n; k++) {
            p->centre[k] = 0.05 * base->centre_units[k];
        }
    } else if (n > 1) {
        for (k = 0; k < n; k++) {
            p->centre[k] = linspace_at(span, n, k);
        }
    } else {
        p->centre[0] = 0.0;
    }
    for (k = 0; k < n; k++) {
        if (!isfinite(p->centre[k])) {
            fmu_log_error(inst, "parameter centre_span = %s gives non-finite centres",
                          fmt_real(b1, span));
            return MODEL_ERROR;
        }
    }
    if (p->full_input) {
        int i;
        for (i = 0; i < RBF_MAX_INPUTS; i++) {
            p->scale[i] = v[VR_rbf_input_scale_1 + i];
        }
        for (i = 0; i < RBF_MAX_INPUTS; i++) {
            if (!(p->scale[i] > 0.0)) {
                char b[5][32];
                fmu_log_error(inst, "parameter rbf_input_scale = [%s, %s, %s, %s, %s] must be "
                              "positive", fmt_real(b[0], p->scale[0]), fmt_real(b[1], p->scale[1]),
                              fmt_real(b[2], p->scale[2]), fmt_real(b[3], p->scale[3]),
                              fmt_real(b[4], p->scale[4]));
                return MODEL_ERROR;
            }
        }
    } else {
        int i;
        for (i = 0; i < RBF_MAX_INPUTS; i++) {
            p->scale[i] = 1.0;
        }
    }
    width = v[VR_widths] != PRESET ? v[VR_widths] : base->width;
    robust = item_of(inst, VR_robust);
    p->robust = robust == ITEM_robust_sign   ? ROBUST_SIGN
                : robust == ITEM_robust_sat  ? ROBUST_SAT
                : robust == ITEM_robust_tanh ? ROBUST_TANH
                : robust == ITEM_robust_none ? ROBUST_NONE
                                             : base->robust;
    p->phi = v[VR_phi] == PRESET ? base->phi : v[VR_phi];
    leakage = item_of(inst, VR_leakage);
    p->leakage = leakage == ITEM_leakage_none    ? LEAKAGE_NONE
                 : leakage == ITEM_leakage_sigma ? LEAKAGE_SIGMA
                 : leakage == ITEM_leakage_e     ? LEAKAGE_E
                                                 : base->leakage;
    p->sigma = v[VR_sigma];
    p->W_max = v[VR_W_max];
    /* e_max per channel: -1 the preset, 0 no clip */
    for (k = 0; k < p->n_ch; k++) {
        const int i = p->ch[k];
        const double x = v[VR_e_max_1 + i];
        double e;
        if (x == -1.0) {
            e = base->e_max[k];
        } else if (x == 0.0) {
            e = HUGE_VAL;
        } else if (x < 0.0) {
            fmu_log_error(inst, "parameter e_max[%d] = %s is negative (-1: preset, 0: no clip)",
                          i + 1, fmt_real(b1, x));
            return MODEL_ERROR;
        } else {
            e = x;
        }
        p->e_lo[k] = -e;
        p->e_hi[k] = e;
    }
    /* the options every controller shares */
    {
        int any = 0;
        for (k = 0; k < p->n_ch; k++) {
            const double x = v[VR_tau_max_1 + p->ch[k]];
            p->tau_max[k] = x == 0.0 ? 1.7976931348623157e308 : x;
            any = any || x != 0.0;
        }
        p->has_tau_max = any;
    }
    p->freeze = v[VR_freeze_when_saturated] != 0.0;
    p->surge_water = item_of(inst, VR_surge_speed) == ITEM_surge_speed_water;
    p->depth_lookahead = v[VR_depth_lookahead];
    p->depth_theta_max = v[VR_depth_theta_max];
    p->depth_ki = v[VR_depth_ki];
    p->alloc_Y_uudr = v[VR_alloc_Y_uudr];
    p->alloc_N_uudr = v[VR_alloc_N_uudr];
    p->alloc_Z_uuds = v[VR_alloc_Z_uuds];
    p->alloc_M_uuds = v[VR_alloc_M_uuds];
    p->alloc_X_prop_nominal = v[VR_alloc_X_prop_nominal];
    p->alloc_rpm_nominal = v[VR_alloc_rpm_nominal];
    p->alloc_fin_limit = v[VR_alloc_fin_limit];
    p->alloc_rpm_min = v[VR_alloc_rpm_min];
    p->alloc_rpm_max = v[VR_alloc_rpm_max];
    p->alloc_u_min = v[VR_alloc_u_min];
    /* RbfSmc.__post_init__'s checks */
    for (k = 0; k < p->n_ch; k++) {
        if (!(gains[0][k] > 0.0)) {
            fmu_log_error(inst, "parameter Lambda[%d] = %s must be positive", p->ch[k] + 1,
                          fmt_real(b1, gains[0][k]));
            return MODEL_ERROR;
        }
    }
    if (!(width > 0.0)) {
        fmu_log_error(inst, "parameter widths = %s must be positive", fmt_real(b1, width));
        return MODEL_ERROR;
    }
    if ((p->robust == ROBUST_SAT || p->robust == ROBUST_TANH) && !(p->phi > 0.0)) {
        fmu_log_error(inst, "parameter phi = %s must be positive for robust = %s",
                      fmt_real(b1, p->phi), p->robust == ROBUST_SAT ? "sat" : "tanh");
        return MODEL_ERROR;
    }
    if (p->leakage != LEAKAGE_NONE && !(p->sigma > 0.0)) {
        fmu_log_error(inst, "parameter sigma = %s must be positive with leakage = %s",
                      fmt_real(b1, p->sigma), p->leakage == LEAKAGE_SIGMA ? "sigma" : "e");
        return MODEL_ERROR;
    }
    for (k = 0; k < p->n_ch; k++) {
        p->Lambda[k] = gains[0][k];
        p->Kv[k] = gains[1][k];
        p->robust_gain[k] = gains[2][k] + gains[3][k];
        p->Gamma[k] = gains[4][k];
    }
    p->den = 2.0 * (width * width);
    return MODEL_OK;
}

/* ------------------------------------------------------------------ the contract */

int model_setup(Instance *inst)
{
    ModelState *p = &inst->s;
    Outputs out;
    double W_new[RBF_MAX_CHANNELS * RBF_MAX_NODES];
    double z_new;
    size_t j, n_w;
    int rc = setup_parameters(inst);
    if (rc != MODEL_OK) {
        return rc;
    }
    n_w = (size_t)p->n_ch * (size_t)p->n_nodes;
    for (j = 0; j < n_w; j++) {
        p->W[j] = inst->v[VR_W0];
    }
    p->z_int = 0.0;
    /* the initial outputs: the law on the inputs set so far, the state untouched */
    law(inst, 0.0, &out, W_new, &z_new);
    write_outputs(inst, &out);
    return MODEL_OK;
}

static int all_finite(const double *x, size_t n)
{
    double sum = 0.0;
    size_t i;
    for (i = 0; i < n; i++) {
        sum += x[i] * 0.0;
    }
    return sum == 0.0;
}

int model_step(Instance *inst, double t, double h)
{
    ModelState *p = &inst->s;
    Outputs out;
    double W_new[RBF_MAX_CHANNELS * RBF_MAX_NODES];
    double z_new;
    const size_t n_w = (size_t)p->n_ch * (size_t)p->n_nodes;
    size_t j;
    law(inst, h, &out, W_new, &z_new);
    if (!(all_finite(out.tau, 6) && all_finite(out.s, 6) && all_finite(out.f_hat, 6) &&
          all_finite(W_new, n_w) && all_finite(&z_new, 1))) {
        char bt[32], b[6][32];
        fmu_log_discard(inst, "controller output or state became non-finite at t = %s: tau = "
                        "[%s, %s, %s, %s, %s, %s]", fmt_real(bt, t), fmt_real(b[0], out.tau[0]),
                        fmt_real(b[1], out.tau[1]), fmt_real(b[2], out.tau[2]),
                        fmt_real(b[3], out.tau[3]), fmt_real(b[4], out.tau[4]),
                        fmt_real(b[5], out.tau[5]));
        return MODEL_DISCARD;
    }
    for (j = 0; j < n_w; j++) {
        p->W[j] = W_new[j];
    }
    p->z_int = z_new;
    write_outputs(inst, &out);
    return MODEL_OK;
}
