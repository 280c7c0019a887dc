/* ComputedTorqueController: the twin of fmus/models/computed_torque.py and
 * controller.baselines.ComputedTorque.
 *
 * Paper modes: a = eta_d_ddot + Kd de + Kp clip(e), tau = M J^-1 (a - Jdot nu) + n with
 * n = C(nu) nu + D(nu) nu + G(eta) on the nominal reduced model of the mode (Jdot nu by the
 * Python's directional difference). auv_6dof: the channel accelerations (surge, pitch from the
 * depth outer loop, heading) mapped to (u_dot, q_dot, r_dot) by the exact Euler kinematics and
 * met on the nominal Prestero 6-DOF model, tau = G^-1 (a_body - nu_dot_free[0, 4, 5]), then
 * clipped and allocated. f_hat carries n (paper) or -G^-1 nu_dot_free[0, 4, 5] (auv_6dof).
 *
 * numpy's products of these small matrices (a @ x, OpenBLAS's dgemv) sum a row as
 * 0 + fma(a0, x0, a1 x1) (2 x 2) and 0 + fma(a2, x2, fma(a0, x0, a1 x1)) (3 x 3) on the
 * x86-64 FMA machines numpy's wheels select that kernel for: mv2 and mv3 below do the same,
 * with C99's fma (exactly rounded everywhere). */
#include <math.h>
#include <string.h>

#include "controller_common.h"
#include "ct_nominal_models.h"
#include "model.h"

/* controller.baselines.CT_PRESETS, per channel of each mode */
static const double PAPER_KP[2] = {4.0, 4.0};
static const double PAPER_KD[2] = {4.0, 4.0};
static const double AUV_KP[3] = {0.6, 2.0, 2.0};
static const double AUV_KD[3] = {0.0, 2.0, 2.0};
static const double AUV_E_MAX[3] = {INFINITY, 0.2, 0.2};

/* the step of ComputedTorque.inverse_dynamics' directional difference */
static const double JDOT_STEP = 1e-6;

/* a: row-major (&m[0][0]: C99 does not convert double (*)[2] to const double (*)[2]) */
static void mv2(const double *a, const double x[2], double y[2])
{
    int i;
    for (i = 0; i < 2; i++) y[i] = 0.0 + fma(a[2 * i], x[0], a[2 * i + 1] * x[1]);
}

static void mv3(const double *a, const double x[3], double y[3])
{
    int i;
    for (i = 0; i < 3; i++)
        y[i] = 0.0 + fma(a[3 * i + 2], x[2], fma(a[3 * i], x[0], a[3 * i + 1] * x[1]));
}

/* the reduced model's J(eta): diving diag(cos(theta), 1), steering the identity */
static void model_J(int diving, const double eta[2], double J[2][2])
{
    J[0][0] = diving ? cos(eta[1]) : 1.0;
    J[0][1] = 0.0;
    J[1][0] = 0.0;
    J[1][1] = 1.0;
}

/* ComputedTorque.inverse_dynamics on the paper model of the mode: tau and n */
static void inverse_dynamics(const CtNominal *p, int diving, const double eta[2],
                             const double nu[2], const double a[2], double tau[2],
                             double n_term[2])
{
    double J[2][2], J2[2][2], Jdot[2][2], Jnu[2], eta2[2], Jdot_nu[2], rhs[2], nu_dot[2];
    double C[2][2], D[2][2], Cnu[2], Dnu[2], G[2], Mnd[2];
    int i, j;
    model_J(diving, eta, J);
    mv2(&J[0][0], nu, Jnu);
    for (i = 0; i < 2; i++) eta2[i] = eta[i] + JDOT_STEP * Jnu[i];
    model_J(diving, eta2, J2);
    for (i = 0; i < 2; i++)
        for (j = 0; j < 2; j++) Jdot[i][j] = (J2[i][j] - J[i][j]) / JDOT_STEP;
    mv2(&Jdot[0][0], nu, Jdot_nu);
    for (i = 0; i < 2; i++) rhs[i] = a[i] - Jdot_nu[i];
    /* np.linalg.solve (LAPACK dgesv) of the diagonal J: LU without a row swap, then the
     * substitutions with the zero off-diagonal entries */
    nu_dot[1] = (rhs[1] - J[1][0] / J[0][0] * rhs[0]) / J[1][1];
    nu_dot[0] = (rhs[0] - J[0][1] * nu_dot[1]) / J[0][0];
    if (diving) {
        double aw = fabs(nu[0]), aq = fabs(nu[1]);
        double c = cos(eta[1]), s = sin(eta[1]);
        memcpy(C, p->div_C, sizeof C);
        D[0][0] = p->div_D[0][0] * aw;
        D[0][1] = p->div_D[0][1] * aq;
        D[1][0] = p->div_D[1][0] * aw;
        D[1][1] = p->div_D[1][1] * aq;
        G[0] = c * p->div_BW;
        G[1] = -s * p->div_gs - c * p->div_gc;
    } else {
        C[0][0] = C[0][1] = C[1][0] = 0.0;
        C[1][1] = p->st_nY_uv * nu[0];
        D[0][0] = p->st_nX_uabsu * fabs(nu[0]);
        D[0][1] = D[1][0] = 0.0;
        D[1][1] = p->st_nY_vabsv * fabs(nu[1]);
        G[0] = G[1] = 0.0;
    }
    mv2(&C[0][0], nu, Cnu);
    mv2(&D[0][0], nu, Dnu);
    mv2(diving ? &p->div_M[0][0] : &p->st_M[0][0], nu_dot, Mnd);
    for (i = 0; i < 2; i++) {
        n_term[i] = Cnu[i] + Dnu[i] + G[i];
        tau[i] = Mnd[i] + n_term[i];
    }
}

/* euler_to_body_accelerations: (q_dot, r_dot) giving (theta_ddot, psi_ddot) */
static void euler_to_body(const double eta[6], const double nu[6], double theta_ddot,
                          double psi_ddot, double *qd, double *rd)
{
    double phi = eta[3], theta = eta[4];
    double p = nu[3], q = nu[4], r = nu[5];
    double cf = cos(phi), sf = sin(phi), ct = cos(theta), st = sin(theta);
    double v = q * cf - r * sf;
    double w = q * sf + r * cf;
    double phi_dot = p + w * st / ct;
    double y1 = theta_ddot + w * phi_dot;
    double y2 = psi_ddot * ct - v * phi_dot - w * st * v / ct;
    *qd = cf * y1 + sf * y2;
    *rd = -sf * y1 + cf * y2;
}

typedef struct {
    double z_depth;
    CtrlOutputs out;
} CtResult;

/* ComputedTorque.step; returns 1 at the Euler singularity of the nominal 6-DOF model */
static int ct_law(const ModelState *st, const CtrlInputs *in, double h, CtResult *r)
{
    const CtrlConfig *cfg = &st->cfg;
    const CtNominal *p = &CT_NOMINAL[st->set];
    const int six = cfg->mode == CTRL_AUV_6DOF;
    const int n = cfg->n_ch < CTRL_MAX_CH ? cfg->n_ch : CTRL_MAX_CH;
    CtrlSignals sig;
    double e[CTRL_MAX_CH], a[CTRL_MAX_CH], tau[CTRL_MAX_CH], n_term[CTRL_MAX_CH];
    double s[CTRL_MAX_CH], lo[CTRL_MAX_CH], hi[CTRL_MAX_CH];
    int sat[CTRL_MAX_CH], has, k;

    ctrl_signals(cfg, in, st->z_depth, &sig);
    for (k = 0; k < CTRL_MAX_CH; k++) e[k] = a[k] = tau[k] = n_term[k] = s[k] = 0.0;
    for (k = 0; k < n; k++) {
        e[k] = st->has_e_max ? ctrl_clip(sig.e[k], -st->e_max[k], st->e_max[k]) : sig.e[k];
        a[k] = sig.x_d_ddot[k] + st->Kd[k] * sig.de[k] + st->Kp[k] * e[k];
    }
    if (six) {
        double x[15], u[12], xdot[15], free_ch[3], body[3], Gf[3], Gb[3], qd, rd;
        euler_to_body(in->eta, in->nu, a[1], a[2], &qd, &rd);
        for (k = 0; k < 6; k++) {
            x[k] = in->eta[k];
            x[6 + k] = in->nu[k];
        }
        x[12] = x[13] = x[14] = 0.0;
        for (k = 0; k < 12; k++) u[k] = 0.0;
        if (ct_nominal_rhs(st->set, x, u, xdot)) return 1;
        free_ch[0] = xdot[6];
        free_ch[1] = xdot[10];
        free_ch[2] = xdot[11];
        mv3(&p->G_inv[0][0], free_ch, Gf);
        body[0] = a[0];
        body[1] = qd;
        body[2] = rd;
        mv3(&p->G_inv[0][0], body, Gb);
        for (k = 0; k < 3; k++) {
            n_term[k] = -Gf[k];
            tau[k] = Gb[k] + n_term[k];
        }
    } else {
        double eta2[2], nu2[2];
        for (k = 0; k < 2; k++) {
            eta2[k] = in->eta[cfg->ch[k]];
            nu2[k] = in->nu[cfg->ch[k]];
        }
        inverse_dynamics(p, cfg->mode == CTRL_PAPER_DIVING, eta2, nu2, a, tau, n_term);
    }
    has = ctrl_limits(cfg, sig.u, lo, hi);
    ctrl_saturate(n, tau, has, lo, hi, sat);
    for (k = 0; k < n; k++) {
        double lam = st->Kp[k] / (st->Kd[k] > 0.0 ? st->Kd[k] : 1.0);
        if (six)
            s[k] = sig.first_order[k] ? e[k] : sig.de[k] + lam * e[k];
        else
            s[k] = sig.de[k] + lam * sig.e[k];
    }
    r->z_depth = six ? ctrl_advance_depth_integral(cfg, st->z_depth, &sig, h) : st->z_depth;
    ctrl_assemble(cfg, tau, s, n_term, 0.0, &sig, &r->out);
    return 0;
}

/* plant.remus6dof._check_theta's message */
#define SINGULAR_TEXT "pitch theta = %.3f deg is within " CT_SINGULAR_MARGIN " deg of +/-90 " \
    "deg: ZYX Euler angles are singular there (T(Theta) has 1/cos(theta)); the model cannot " \
    "continue"

int model_setup(Instance *inst)
{
    ModelState st;
    CtrlInputs in;
    CtResult r;
    const double *v = inst->v;
    int six, set;

    memset(&st, 0, sizeof st);
    /* the order of ComputedTorqueController.make_controller: the common options first */
    if (ctrl_config_setup(inst, &st.cfg, 1)) return MODEL_ERROR;
    six = st.cfg.mode == CTRL_AUV_6DOF;
    if (ctrl_per_dof(inst, &st.cfg, &v[VR_Kp_1], "Kp", six ? AUV_KP : PAPER_KP, -1.0, st.Kp) ||
        ctrl_per_dof(inst, &st.cfg, &v[VR_Kd_1], "Kd", six ? AUV_KD : PAPER_KD, -1.0, st.Kd) ||
        ctrl_e_max(inst, &st.cfg, &v[VR_e_max_1], six ? AUV_E_MAX : NULL, st.e_max,
                   &st.has_e_max))
        return MODEL_ERROR;
    set = (int)v[VR_parameter_set] - 1;
    st.set = set < 0 ? 0 : (set >= CT_N_SETS ? CT_N_SETS - 1 : set);

    /* the initial outputs: the law at the inputs set so far, the state left untouched */
    ctrl_read_inputs(inst, &in);
    if (ct_law(&st, &in, 0.0, &r)) {
        fmu_log_error(inst, "initialization failed: " SINGULAR_TEXT,
                      CT_RAD_TO_DEG * in.eta[4]);
        return MODEL_ERROR;
    }
    inst->s = st;
    ctrl_write_outputs(inst, &r.out);
    return MODEL_OK;
}

int model_step(Instance *inst, double t, double h)
{
    CtrlInputs in;
    CtResult r;
    ModelState *st = &inst->s;
    char bt[32];

    ctrl_read_inputs(inst, &in);
    if (ct_law(st, &in, h, &r)) {
        /* as the python kind: logged as an error, the step refused (fmi2Discard), and the
         * instance can go on once the pitch is back from the singularity */
        fmu_log_error(inst, "step at t = %s failed: EulerSingularityError('" SINGULAR_TEXT "')",
                      fmt_real(bt, t), CT_RAD_TO_DEG * in.eta[4]);
        return MODEL_DISCARD;
    }
    if (!(ctrl_all_finite(r.out.tau, 6) && ctrl_all_finite(r.out.s, 6) &&
          ctrl_all_finite(r.out.f_hat, 6) && isfinite(r.z_depth))) {
        char b[6][32];
        int k;
        fmt_real(bt, t);
        for (k = 0; k < 6; k++) fmt_real(b[k], r.out.tau[k]);
        fmu_log_discard(inst, "step at t = %s discarded: controller output or state became "
                        "non-finite at t = %s: tau = [%s, %s, %s, %s, %s, %s]", bt, bt, b[0],
                        b[1], b[2], b[3], b[4], b[5]);
        return MODEL_DISCARD;
    }
    st->z_depth = r.z_depth;
    ctrl_write_outputs(inst, &r.out);
    return MODEL_OK;
}
