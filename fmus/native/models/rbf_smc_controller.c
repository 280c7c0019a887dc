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
 * are written out below; exp, expm1 and tanh are libm's, as the Python's (numpy's exp of an
 * array is libm's on x86-64 up to AVX2; its AVX-512 exp, and other BLAS kernels' summation
 * orders, differ from these in the last bit). */
#include <math.h>
#include <stddef.h>

#include "controller_common.h"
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
    double e_max[RBF_MAX_CHANNELS]; /* INFINITY: no clip */
    int has_e_max;                  /* the preset's e_max is not None */
} RbfPreset;

static const RbfPreset PRESETS[3] = {
    {{2.0, 2.0, 0.0}, {100.0, 100.0, 0.0}, {0.75, 0.75, 0.0}, {0.25, 0.25, 0.0},
     {15.0, 15.0, 0.0}, 7, {-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5}, 1.0, ROBUST_SIGN, 0.05,
     LEAKAGE_NONE, {INFINITY, INFINITY, INFINITY}, 0},
    {{2.0, 2.0, 0.0}, {100.0, 100.0, 0.0}, {0.5, 0.5, 0.0}, {0.1, 0.1, 0.0},
     {15.0, 15.0, 0.0}, 5, {-1.0, -0.5, 0.0, 0.5, 1.0, 0.0, 0.0}, 3.0, ROBUST_SIGN, 0.05,
     LEAKAGE_NONE, {INFINITY, INFINITY, INFINITY}, 0},
    {{1.0, 1.0, 1.0}, {20.0, 30.0, 30.0}, {0.2, 0.1, 0.1}, {0.0, 0.0, 0.0},
     {2.0, 2.0, 2.0}, 5, {-1.0, -0.5, 0.0, 0.5, 1.0, 0.0, 0.0}, 3.0, ROBUST_TANH, 0.05,
     LEAKAGE_NONE, {INFINITY, 0.2, 0.2}, 1},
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

/* ------------------------------------------------------------------ the law */

typedef struct {
    CtrlOutputs out;
    double W[RBF_MAX_CHANNELS * RBF_MAX_NODES]; /* the weights after the step */
    double z_depth;
} RbfResult;

/* RbfSmc._step_arrays: the outputs at t from the weights in st and the inputs in, and the
 * state after a step of h with the inputs held. */
static void rbf_law(const ModelState *st, const CtrlInputs *in, double h, RbfResult *r)
{
    const CtrlConfig *cfg = &st->cfg;
    const int n_ch = cfg->n_ch < RBF_MAX_CHANNELS ? cfg->n_ch : RBF_MAX_CHANNELS;
    const size_t m = (size_t)st->n_nodes <= RBF_MAX_NODES ? (size_t)st->n_nodes : RBF_MAX_NODES;
    const size_t n_w = (size_t)n_ch * m;
    CtrlSignals sig;
    double S[RBF_MAX_CHANNELS], R[RBF_MAX_CHANNELS], tau[RBF_MAX_CHANNELS], f[RBF_MAX_CHANNELS];
    double lo[RBF_MAX_CHANNELS], hi[RBF_MAX_CHANNELS];
    double H[RBF_MAX_CHANNELS][RBF_MAX_NODES], prod[RBF_MAX_NODES];
    int sat[RBF_MAX_CHANNELS];
    int has_limits, k;
    size_t j;

    ctrl_signals(cfg, in, st->z_depth, &sig);
    for (k = 0; k < RBF_MAX_CHANNELS; k++) {
        S[k] = R[k] = tau[k] = f[k] = 0.0;
    }
    for (k = 0; k < n_ch; k++) {
        /* s = de + Lambda clip(e, +/-e_max) (s = clip(e) on the first-order surge channel) */
        const double e = st->has_e_max ? ctrl_clip(sig.e[k], -st->e_max[k], st->e_max[k])
                                       : sig.e[k];
        S[k] = sig.first_order[k] ? e : sig.de[k] + st->Lambda[k] * e;
        /* the robust term's shape */
        switch (st->robust) {
        case ROBUST_SIGN:
            R[k] = ctrl_sign(S[k]);
            break;
        case ROBUST_SAT:
            R[k] = ctrl_clip(S[k] / st->phi, -1.0, 1.0);
            break;
        case ROBUST_TANH:
            R[k] = tanh(S[k] / st->phi);
            break;
        default:
            R[k] = 0.0;
            break;
        }
        /* the activations h_j = exp(-||x - c_j||^2 / (2 b^2)) of the unclipped e */
        if (!st->full_input) {
            for (j = 0; j < m; j++) {
                const double a = sig.e[k] - st->centre[j];
                const double b = sig.de[k] - st->centre[j];
                H[k][j] = exp(-(a * a + b * b) / st->den);
            }
        } else {
            double x[RBF_MAX_INPUTS];
            int i;
            x[0] = sig.e[k] / st->scale[0];
            x[1] = sig.de[k] / st->scale[1];
            x[2] = sig.x_d[k] / st->scale[2];
            x[3] = sig.x_d_dot[k] / st->scale[3];
            x[4] = sig.x_d_ddot[k] / st->scale[4];
            for (j = 0; j < m; j++) {
                double d2 = 0.0;
                for (i = 0; i < RBF_MAX_INPUTS; i++) {
                    const double a = x[i] - st->centre[j];
                    d2 += a * a;
                }
                H[k][j] = exp(-d2 / st->den);
            }
        }
        /* f_hat = sum_j W_kj h_j: numpy's row sum ((W * H).sum(axis=1)) */
        for (j = 0; j < m; j++) {
            prod[j] = st->W[(size_t)k * m + j] * H[k][j];
        }
        f[k] = 0.0 + pairwise_sum(prod, m);
        tau[k] = f[k] + st->Kv[k] * S[k] + st->robust_gain[k] * R[k];
    }
    has_limits = ctrl_limits(cfg, sig.u, lo, hi);
    ctrl_saturate(n_ch, tau, has_limits, lo, hi, sat);
    /* the weights over h, exact for h_k and s_k held; a clipped channel's row is held with
     * freeze_when_saturated */
    for (k = 0; k < n_ch; k++) {
        const double *row = &st->W[(size_t)k * m];
        double *row_new = &r->W[(size_t)k * m];
        if (cfg->freeze && sat[k]) {
            for (j = 0; j < m; j++) {
                row_new[j] = row[j];
            }
        } else if (st->leakage == LEAKAGE_NONE) {
            const double hg = h * st->Gamma[k];
            for (j = 0; j < m; j++) {
                row_new[j] = row[j] + hg * H[k][j] * S[k];
            }
        } else {
            const double kappa = st->sigma * (st->leakage == LEAKAGE_E ? fabs(S[k]) : 1.0);
            const double g = st->Gamma[k];
            const double q = phi1(g * kappa * h);
            for (j = 0; j < m; j++) {
                row_new[j] = row[j] + g * (H[k][j] * S[k] - kappa * row[j]) * h * q;
            }
        }
    }
    if (st->W_max > 0.0) {
        const double nrm = frobenius(r->W, n_w);
        if (nrm > st->W_max) {
            const double c = st->W_max / nrm;
            for (j = 0; j < n_w; j++) {
                r->W[j] = r->W[j] * c;
            }
        }
    }
    r->z_depth = ctrl_advance_depth_integral(cfg, st->z_depth, &sig, h);
    ctrl_assemble(cfg, tau, S, f, frobenius(st->W, n_w), &sig, &r->out);
}

/* ------------------------------------------------------------------ parameters */

#define INIT_FAILED "initialization failed: "

/* RbfSmcController.make_controller and RbfSmc.__post_init__: every parameter of the law, -1
 * (or "preset", or 0 nodes) taking the mode preset's value; the checks in the Python's order. */
static int rbf_parameters(Instance *inst, ModelState *st)
{
    const double *v = inst->v;
    CtrlConfig *cfg = &st->cfg;
    const CtrlMode mode = ctrl_mode_of_item((int)v[VR_mode]);
    const RbfPreset *base = &PRESETS[mode == CTRL_AUV_6DOF ? 2 : (mode == CTRL_PAPER_DIVING)];
    double gains[5][RBF_MAX_CHANNELS];
    const double *gain_ports[5];
    const double *base_gains[5];
    double span, width;
    int n, k, robust, leakage;
    char b1[32];

    ctrl_channels(cfg, mode);
    gain_ports[0] = &v[VR_Lambda_1];
    gain_ports[1] = &v[VR_Kv_1];
    gain_ports[2] = &v[VR_eps_N_1];
    gain_ports[3] = &v[VR_b_d_1];
    gain_ports[4] = &v[VR_Gamma_1];
    base_gains[0] = base->Lambda;
    base_gains[1] = base->Kv;
    base_gains[2] = base->eps_N;
    base_gains[3] = base->b_d;
    base_gains[4] = base->Gamma;
    for (k = 0; k < 5; k++) {
        if (ctrl_per_dof(inst, cfg, gain_ports[k], GAIN_NAMES[k], base_gains[k], PRESET,
                         gains[k])) {
            return MODEL_ERROR;
        }
    }
    /* the network: n_nodes centres in every row at linspace(-span, span, n), or exactly the
     * preset's (0.05 times its row) when neither n_nodes nor centre_span is given */
    n = (int)v[VR_n_nodes];
    if (n == 0) {
        n = base->n_nodes;
    }
    if (n < 1 || n > RBF_MAX_NODES) {
        fmu_log_error(inst, INIT_FAILED "parameter n_nodes = %d: at most %d nodes per channel",
                      n, RBF_MAX_NODES);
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
        fmu_log_error(inst, INIT_FAILED "parameter centre_span = %s is negative",
                      fmt_real(b1, v[VR_centre_span]));
        return MODEL_ERROR;
    }
    st->full_input = (int)v[VR_rbf_input] == ITEM_rbf_input_full;
    st->n_nodes = n;
    if (v[VR_n_nodes] == 0.0 && v[VR_centre_span] == PRESET && !st->full_input) {
        for (k = 0; k < n; k++) {
            st->centre[k] = 0.05 * base->centre_units[k];
        }
    } else if (n > 1) {
        for (k = 0; k < n; k++) {
            st->centre[k] = linspace_at(span, n, k);
        }
    } else {
        st->centre[0] = 0.0;
    }
    for (k = 0; k < RBF_MAX_INPUTS; k++) {
        st->scale[k] = st->full_input ? v[VR_rbf_input_scale_1 + k] : 1.0;
    }
    for (k = 0; k < RBF_MAX_INPUTS; k++) {
        if (!(st->scale[k] > 0.0)) {
            char b[RBF_MAX_INPUTS][32];
            int i;
            for (i = 0; i < RBF_MAX_INPUTS; i++) {
                fmt_real(b[i], st->scale[i]);
            }
            fmu_log_error(inst, INIT_FAILED "parameter rbf_input_scale = [%s, %s, %s, %s, %s] "
                          "must be positive", b[0], b[1], b[2], b[3], b[4]);
            return MODEL_ERROR;
        }
    }
    if (ctrl_e_max(inst, cfg, &v[VR_e_max_1], base->has_e_max ? base->e_max : NULL, st->e_max,
                   &st->has_e_max) ||
        ctrl_config_setup(inst, cfg, v[VR_freeze_when_saturated] != 0.0)) {
        return MODEL_ERROR;
    }
    width = v[VR_widths] != PRESET ? v[VR_widths] : base->width;
    robust = (int)v[VR_robust];
    st->robust = robust == ITEM_robust_sign   ? ROBUST_SIGN
                 : robust == ITEM_robust_sat  ? ROBUST_SAT
                 : robust == ITEM_robust_tanh ? ROBUST_TANH
                 : robust == ITEM_robust_none ? ROBUST_NONE
                                              : base->robust;
    st->phi = v[VR_phi] == PRESET ? base->phi : v[VR_phi];
    leakage = (int)v[VR_leakage];
    st->leakage = leakage == ITEM_leakage_none    ? LEAKAGE_NONE
                  : leakage == ITEM_leakage_sigma ? LEAKAGE_SIGMA
                  : leakage == ITEM_leakage_e     ? LEAKAGE_E
                                                  : base->leakage;
    st->sigma = v[VR_sigma];
    st->W_max = v[VR_W_max];
    /* RbfSmc.__post_init__ */
    for (k = 0; k < cfg->n_ch && k < RBF_MAX_CHANNELS; k++) {
        if (!(gains[0][k] > 0.0)) {
            fmu_log_error(inst, INIT_FAILED "parameter Lambda[%d] = %s: Lambda must be positive",
                          cfg->ch[k] + 1, fmt_real(b1, gains[0][k]));
            return MODEL_ERROR;
        }
    }
    if (!(width > 0.0)) {
        fmu_log_error(inst, INIT_FAILED "parameter widths = %s: widths must be positive",
                      fmt_real(b1, width));
        return MODEL_ERROR;
    }
    for (k = 0; k < n; k++) {
        if (!isfinite(st->centre[k])) {
            fmu_log_error(inst, INIT_FAILED "parameter centre_span = %s: centres must be finite",
                          fmt_real(b1, span));
            return MODEL_ERROR;
        }
    }
    if ((st->robust == ROBUST_SAT || st->robust == ROBUST_TANH) && !(st->phi > 0.0)) {
        fmu_log_error(inst, INIT_FAILED "phi must be positive for robust='%s', got %s",
                      st->robust == ROBUST_SAT ? "sat" : "tanh", fmt_real(b1, st->phi));
        return MODEL_ERROR;
    }
    if (st->leakage != LEAKAGE_NONE && !(st->sigma > 0.0)) {
        fmu_log_error(inst, INIT_FAILED "sigma must be positive with leakage='%s'",
                      st->leakage == LEAKAGE_SIGMA ? "sigma" : "e");
        return MODEL_ERROR;
    }
    for (k = 0; k < RBF_MAX_CHANNELS; k++) {
        st->Lambda[k] = gains[0][k];
        st->Kv[k] = gains[1][k];
        st->robust_gain[k] = gains[2][k] + gains[3][k];
        st->Gamma[k] = gains[4][k];
    }
    st->den = 2.0 * (width * width);
    return MODEL_OK;
}

/* ------------------------------------------------------------------ the contract */

int model_setup(Instance *inst)
{
    ModelState *st = &inst->s;
    CtrlInputs in;
    RbfResult r;
    size_t j, n_w;
    if (rbf_parameters(inst, st) != MODEL_OK) {
        return MODEL_ERROR;
    }
    n_w = (size_t)st->cfg.n_ch * (size_t)st->n_nodes;
    for (j = 0; j < RBF_MAX_CHANNELS * RBF_MAX_NODES; j++) {
        st->W[j] = j < n_w ? inst->v[VR_W0] : 0.0;
    }
    st->z_depth = 0.0;
    /* the initial outputs: the law on the inputs set so far, the state left untouched */
    ctrl_read_inputs(inst, &in);
    rbf_law(st, &in, 0.0, &r);
    ctrl_write_outputs(inst, &r.out);
    return MODEL_OK;
}

int model_step(Instance *inst, double t, double h)
{
    ModelState *st = &inst->s;
    CtrlInputs in;
    RbfResult r;
    const size_t n_w = (size_t)st->cfg.n_ch * (size_t)st->n_nodes;
    size_t j;
    ctrl_read_inputs(inst, &in);
    rbf_law(st, &in, h, &r);
    if (!(ctrl_all_finite(r.out.tau, 6) && ctrl_all_finite(r.out.s, 6) &&
          ctrl_all_finite(r.out.f_hat, 6) && ctrl_all_finite(r.W, (int)n_w) &&
          isfinite(r.z_depth))) {
        char bt[32], b[6][32];
        int k;
        fmt_real(bt, t);
        for (k = 0; k < 6; k++) {
            fmt_real(b[k], r.out.tau[k]);
        }
        fmu_log_discard(inst, "step at t = %s discarded: controller output or state became "
                        "non-finite at t = %s: tau = [%s, %s, %s, %s, %s, %s]", bt, bt, b[0],
                        b[1], b[2], b[3], b[4], b[5]);
        return MODEL_DISCARD;
    }
    for (j = 0; j < n_w; j++) {
        st->W[j] = r.W[j];
    }
    st->z_depth = r.z_depth;
    ctrl_write_outputs(inst, &r.out);
    return MODEL_OK;
}
