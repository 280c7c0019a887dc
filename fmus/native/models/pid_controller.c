/* PidController: the twin of fmus/models/pid.py and controller.baselines.Pid.
 *
 * Per channel: e = clip(eta_d - eta, +/-e_max) (auv_6dof: the front end's surge, pitch and
 * heading errors), tau = Kp e + Ki z + Kd de, clipped to tau_max and (auv_6dof) the actuators'
 * reach; z_{k+1} = z_k + h e_k, held while tau is clipped if freeze_when_saturated. f_hat
 * carries the integral term Ki z, s = de + (Kp / Kd) e (s = e for the first-order surge). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "controller_common.h"
#include "model.h"

/* controller.baselines.PID_PRESETS, per channel of each mode */
static const double PAPER_KP[2] = {200.0, 200.0};
static const double PAPER_KI[2] = {100.0, 100.0};
static const double PAPER_KD[2] = {100.0, 100.0};
static const double AUV_KP[3] = {20.0, 30.0, 30.0};
static const double AUV_KI[3] = {5.0, 1.0, 1.0};
static const double AUV_KD[3] = {0.0, 30.0, 30.0};
static const double AUV_E_MAX[3] = {INFINITY, 0.2, 0.2};

typedef struct {
    double z[CTRL_MAX_CH];
    double z_depth;
    CtrlOutputs out;
} PidResult;

/* Pid.step: the outputs at t from the state and the inputs, and the state after h. */
static void pid_law(const ModelState *st, const CtrlInputs *in, double h, PidResult *r)
{
    const CtrlConfig *cfg = &st->cfg;
    CtrlSignals sig;
    double e[CTRL_MAX_CH], integral[CTRL_MAX_CH], tau[CTRL_MAX_CH], s[CTRL_MAX_CH];
    double lo[CTRL_MAX_CH], hi[CTRL_MAX_CH];
    int sat[CTRL_MAX_CH], has, k;
    const int n = cfg->n_ch < CTRL_MAX_CH ? cfg->n_ch : CTRL_MAX_CH;

    ctrl_signals(cfg, in, st->z_depth, &sig);
    for (k = 0; k < CTRL_MAX_CH; k++) e[k] = integral[k] = tau[k] = s[k] = 0.0;
    for (k = 0; k < n; k++) {
        integral[k] = st->Ki[k] * st->z[k];
        e[k] = st->has_e_max ? ctrl_clip(sig.e[k], -st->e_max[k], st->e_max[k]) : sig.e[k];
        tau[k] = st->Kp[k] * e[k] + integral[k] + st->Kd[k] * sig.de[k];
    }
    has = ctrl_limits(cfg, sig.u, lo, hi);
    ctrl_saturate(n, tau, has, lo, hi, sat);
    for (k = 0; k < CTRL_MAX_CH; k++) r->z[k] = st->z[k];
    for (k = 0; k < n; k++) {
        int active = cfg->freeze ? !sat[k] : 1;
        /* s reported with Lambda = Kp / Kd so the figures compare with the SMC laws */
        double lam = st->Kd[k] > 0.0 ? st->Kp[k] / st->Kd[k] : 0.0;
        if (active) r->z[k] = st->z[k] + h * e[k];
        s[k] = sig.first_order[k] ? e[k] : sig.de[k] + lam * e[k];
    }
    r->z_depth = ctrl_advance_depth_integral(cfg, st->z_depth, &sig, h);
    ctrl_assemble(cfg, tau, s, integral, 0.0, &sig, &r->out);
}

int model_setup(Instance *inst)
{
    ModelState st;
    CtrlInputs in;
    PidResult r;
    const double *v = inst->v;
    CtrlMode mode = ctrl_mode_of_item((int)v[VR_mode]);
    const int six = mode == CTRL_AUV_6DOF;

    memset(&st, 0, sizeof st);
    ctrl_channels(&st.cfg, mode);
    if (ctrl_per_dof(inst, &st.cfg, &v[VR_Kp_1], "Kp", six ? AUV_KP : PAPER_KP, -1.0, st.Kp) ||
        ctrl_per_dof(inst, &st.cfg, &v[VR_Ki_1], "Ki", six ? AUV_KI : PAPER_KI, -1.0, st.Ki) ||
        ctrl_per_dof(inst, &st.cfg, &v[VR_Kd_1], "Kd", six ? AUV_KD : PAPER_KD, -1.0, st.Kd) ||
        ctrl_e_max(inst, &st.cfg, &v[VR_e_max_1], six ? AUV_E_MAX : NULL, st.e_max,
                   &st.has_e_max))
        return MODEL_ERROR;
    if (ctrl_config_setup(inst, &st.cfg, v[VR_freeze_when_saturated] != 0.0))
        return MODEL_ERROR;

    /* the initial outputs: the law at the inputs set so far, the state left untouched */
    ctrl_read_inputs(inst, &in);
    pid_law(&st, &in, 0.0, &r);
    inst->s = st;
    ctrl_write_outputs(inst, &r.out);
    return MODEL_OK;
}

int model_step(Instance *inst, double t, double h)
{
    CtrlInputs in;
    PidResult r;
    ModelState *st = &inst->s;

    ctrl_read_inputs(inst, &in);
    pid_law(st, &in, h, &r);
    if (!(ctrl_all_finite(r.out.tau, 6) && ctrl_all_finite(r.out.s, 6) &&
          ctrl_all_finite(r.out.f_hat, 6) && ctrl_all_finite(r.z, CTRL_MAX_CH) &&
          isfinite(r.z_depth))) {
        char bt[32], b[6][32];
        int k;
        fmt_real(bt, t);
        for (k = 0; k < 6; k++) fmt_real(b[k], r.out.tau[k]);
        fmu_log_discard(inst, "step at t = %s discarded: controller output or state became "
                        "non-finite at t = %s: tau = [%s, %s, %s, %s, %s, %s]", bt, bt, b[0],
                        b[1], b[2], b[3], b[4], b[5]);
        return MODEL_DISCARD;
    }
    memcpy(st->z, r.z, sizeof st->z);
    st->z_depth = r.z_depth;
    ctrl_write_outputs(inst, &r.out);
    return MODEL_OK;
}
