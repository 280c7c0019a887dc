/* The controllers' shared front end: the twin of controller/api.py, allocation.py, the depth
 * loop and wrap_angle of guidance.py, and the parameter handling of controller_base.py.
 * controller_common.h says what each function mirrors. */
#include "controller_common.h"

#include <float.h>
#include <math.h>

static const double CTRL_PI = 3.141592653589793; /* math.pi */

/* the Python kind's prefix of a parameter problem found at fmi2ExitInitializationMode */
#define INIT_FAILED "initialization failed: "

/* ---- numpy / Python scalar semantics ---------------------------------------------------- */

double ctrl_clip(double x, double lo, double hi)
{
    /* np.clip = minimum(maximum(x, lo), hi), NaN propagating */
    double y = (x >= lo || x != x) ? x : lo;
    return (y <= hi || y != y) ? y : hi;
}

double ctrl_maximum(double a, double b)
{
    if (a != a) return a;
    if (b != b) return b;
    return a >= b ? a : b;
}

double ctrl_minimum(double a, double b)
{
    if (a != a) return a;
    if (b != b) return b;
    return a <= b ? a : b;
}

double ctrl_sign(double x)
{
    if (x > 0.0) return 1.0;
    if (x < 0.0) return -1.0;
    return x == 0.0 ? 0.0 : x;
}

double ctrl_pymax(double a, double b)
{
    return b > a ? b : a;
}

double ctrl_pymod(double a, double b)
{
    /* CPython float_rem / numpy npy_divmod: fmod, then the sign of the divisor */
    double mod = fmod(a, b);
    if (mod != 0.0) {
        if ((b < 0.0) != (mod < 0.0)) mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

double ctrl_wrap_angle(double a)
{
    return ctrl_pymod(a + CTRL_PI, 2.0 * CTRL_PI) - CTRL_PI;
}

int ctrl_all_finite(const double *x, int n)
{
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* ---- parameters ------------------------------------------------------------------------- */

CtrlMode ctrl_mode_of_item(int item)
{
    /* the item numbers of the model's mode choice (model_config.h) */
    if (item == ITEM_mode_paper_diving) return CTRL_PAPER_DIVING;
    if (item == ITEM_mode_auv_6dof) return CTRL_AUV_6DOF;
    return CTRL_PAPER_STEERING;
}

void ctrl_channels(CtrlConfig *cfg, CtrlMode mode)
{
    cfg->mode = (int)mode;
    if (mode == CTRL_AUV_6DOF) {
        cfg->n_ch = 3;
        cfg->ch[0] = 0;
        cfg->ch[1] = 4;
        cfg->ch[2] = 5;
    } else if (mode == CTRL_PAPER_DIVING) {
        cfg->n_ch = 2;
        cfg->ch[0] = 2;
        cfg->ch[1] = 4;
        cfg->ch[2] = 0;
    } else {
        cfg->n_ch = 2;
        cfg->ch[0] = 0;
        cfg->ch[1] = 1;
        cfg->ch[2] = 0;
    }
}

int ctrl_per_dof(Instance *inst, const CtrlConfig *cfg, const double *v6, const char *name,
                 const double *preset, double sentinel, double out[CTRL_MAX_CH])
{
    int k;
    char b1[32], b2[32];
    for (k = 0; k < cfg->n_ch && k < CTRL_MAX_CH; k++) {
        int i = cfg->ch[k];
        double x = v6[i];
        if (x == sentinel) {
            out[k] = preset[k];
        } else if (x < 0.0) {
            fmu_log_error(inst, INIT_FAILED "parameter %s[%d] = %s is negative (use %s for the "
                          "mode preset)", name, i + 1, fmt_real(b1, x), fmt_real(b2, sentinel));
            return MODEL_ERROR;
        } else {
            out[k] = x;
        }
    }
    return MODEL_OK;
}

int ctrl_e_max(Instance *inst, const CtrlConfig *cfg, const double *v6, const double *preset,
               double out[CTRL_MAX_CH], int *has)
{
    int k, any = 0;
    char b1[32];
    for (k = 0; k < cfg->n_ch && k < CTRL_MAX_CH; k++) {
        int i = cfg->ch[k];
        double x = v6[i];
        if (x == -1.0) {
            out[k] = preset == NULL ? INFINITY : preset[k];
        } else if (x == 0.0) {
            out[k] = INFINITY;
        } else if (x < 0.0) {
            fmu_log_error(inst, INIT_FAILED "parameter e_max[%d] = %s is negative "
                          "(-1: preset, 0: no clip)", i + 1, fmt_real(b1, x));
            return MODEL_ERROR;
        } else {
            out[k] = x;
        }
        if (!isinf(out[k])) any = 1;
    }
    *has = preset != NULL || any;
    return MODEL_OK;
}

int ctrl_check_alloc(Instance *inst, const CtrlAlloc *a)
{
    char b1[32], b2[32];
    if (!(a->N_uudr < 0.0 && a->M_uuds < 0.0)) {
        fmu_log_error(inst, INIT_FAILED "AllocationParams: the project convention needs "
                      "N_uudr < 0 and M_uuds < 0 (got N_uudr=%s, M_uuds=%s)",
                      fmt_real(b1, a->N_uudr), fmt_real(b2, a->M_uuds));
        return MODEL_ERROR;
    }
    {
        const char *names[4] = {"X_prop_nominal", "rpm_nominal", "fin_limit", "u_min"};
        const double vals[4] = {a->X_prop_nominal, a->rpm_nominal, a->fin_limit, a->u_min};
        int k;
        for (k = 0; k < 4; k++) {
            if (!(vals[k] > 0.0)) {
                fmu_log_error(inst, INIT_FAILED "AllocationParams.%s must be positive, got %s",
                              names[k], fmt_real(b1, vals[k]));
                return MODEL_ERROR;
            }
        }
    }
    if (!(a->rpm_min < a->rpm_max)) {
        fmu_log_error(inst, INIT_FAILED "AllocationParams: rpm_min (%s) must be below "
                      "rpm_max (%s)", fmt_real(b1, a->rpm_min), fmt_real(b2, a->rpm_max));
        return MODEL_ERROR;
    }
    return MODEL_OK;
}

int ctrl_check_depth(Instance *inst, const CtrlDepthLoop *d)
{
    char b1[32];
    if (!(isfinite(d->lookahead) && d->lookahead > 0.0)) {
        fmu_log_error(inst, INIT_FAILED "DepthToPitch.lookahead must be a positive number, "
                      "got %s", fmt_real(b1, d->lookahead));
        return MODEL_ERROR;
    }
    if (!(isfinite(d->theta_max) && d->theta_max > 0.0)) {
        fmu_log_error(inst, INIT_FAILED "DepthToPitch.theta_max must be a positive number, "
                      "got %s", fmt_real(b1, d->theta_max));
        return MODEL_ERROR;
    }
    if (!(isfinite(d->ki) && d->ki >= 0.0)) {
        fmu_log_error(inst, INIT_FAILED "DepthToPitch.ki must be >= 0, got %s",
                      fmt_real(b1, d->ki));
        return MODEL_ERROR;
    }
    return MODEL_OK;
}

void ctrl_tau_max(CtrlConfig *cfg, const double *v6)
{
    int k;
    cfg->has_tau_max = 0;
    for (k = 0; k < CTRL_MAX_CH; k++) cfg->tau_max[k] = DBL_MAX;
    for (k = 0; k < cfg->n_ch && k < CTRL_MAX_CH; k++) {
        double x = v6[cfg->ch[k]];
        if (x != 0.0) {
            cfg->has_tau_max = 1;
            cfg->tau_max[k] = x;
        }
    }
}

int ctrl_config_setup(Instance *inst, CtrlConfig *cfg, int freeze)
{
    const double *v = inst->v;
    ctrl_channels(cfg, ctrl_mode_of_item((int)v[VR_mode]));
    ctrl_tau_max(cfg, &v[VR_tau_max_1]);
    cfg->alloc.Y_uudr = v[VR_alloc_Y_uudr];
    cfg->alloc.N_uudr = v[VR_alloc_N_uudr];
    cfg->alloc.Z_uuds = v[VR_alloc_Z_uuds];
    cfg->alloc.M_uuds = v[VR_alloc_M_uuds];
    cfg->alloc.X_prop_nominal = v[VR_alloc_X_prop_nominal];
    cfg->alloc.rpm_nominal = v[VR_alloc_rpm_nominal];
    cfg->alloc.fin_limit = v[VR_alloc_fin_limit];
    cfg->alloc.rpm_min = v[VR_alloc_rpm_min];
    cfg->alloc.rpm_max = v[VR_alloc_rpm_max];
    cfg->alloc.u_min = v[VR_alloc_u_min];
    cfg->depth.lookahead = v[VR_depth_lookahead];
    cfg->depth.theta_max = v[VR_depth_theta_max];
    cfg->depth.ki = v[VR_depth_ki];
    if (ctrl_check_alloc(inst, &cfg->alloc) || ctrl_check_depth(inst, &cfg->depth))
        return MODEL_ERROR;
    cfg->water = (int)v[VR_surge_speed] == ITEM_surge_speed_water;
    cfg->freeze = freeze != 0;
    return MODEL_OK;
}

/* ---- allocation ------------------------------------------------------------------------- */

double ctrl_thrust(const CtrlAlloc *a, double rpm)
{
    double r = rpm / a->rpm_nominal;
    return a->X_prop_nominal * r * fabs(r);
}

static double speed_squared(const CtrlAlloc *a, double u)
{
    /* max(u * u, self.u_min ** 2): Python's max, ** is pow */
    return ctrl_pymax(u * u, pow(a->u_min, 2.0));
}

void ctrl_alloc_limits(const CtrlAlloc *a, double u, double lo[3], double hi[3])
{
    double u2 = speed_squared(a, u);
    double m = fabs(a->M_uuds) * u2 * a->fin_limit;
    double n = fabs(a->N_uudr) * u2 * a->fin_limit;
    lo[0] = ctrl_thrust(a, a->rpm_min);
    lo[1] = -m;
    lo[2] = -n;
    hi[0] = ctrl_thrust(a, a->rpm_max);
    hi[1] = m;
    hi[2] = n;
}

void ctrl_allocate(const CtrlAlloc *a, double X, double M, double N, double u, double *rudder,
                   double *stern_plane, double *rpm)
{
    double u2 = speed_squared(a, u);
    double dr = N / (a->N_uudr * u2);
    double ds = M / (a->M_uuds * u2);
    double n = a->rpm_nominal * ctrl_sign(X) * sqrt(fabs(X) / a->X_prop_nominal);
    *rudder = ctrl_clip(dr, -a->fin_limit, a->fin_limit);
    *stern_plane = ctrl_clip(ds, -a->fin_limit, a->fin_limit);
    *rpm = ctrl_clip(n, a->rpm_min, a->rpm_max);
}

/* ---- depth outer loop ------------------------------------------------------------------- */

void ctrl_pitch_command(const CtrlDepthLoop *d, double z_d, double z_d_dot, double z,
                        double z_dot, double z_int, double *theta_d, double *theta_d_dot,
                        int *clipped)
{
    double e = z_d - z;
    double r = e / d->lookahead;
    double theta = -atan(r) - d->ki * z_int;
    if (fabs(theta) >= d->theta_max) {
        *theta_d = ctrl_sign(theta) * d->theta_max;
        *theta_d_dot = 0.0;
        *clipped = 1;
        return;
    }
    *theta_d = theta;
    *theta_d_dot = -(z_d_dot - z_dot) / (d->lookahead * (1.0 + r * r)) - d->ki * e;
    *clipped = 0;
}

/* ---- the front end ---------------------------------------------------------------------- */

void ctrl_read_inputs(const Instance *inst, CtrlInputs *in)
{
    in->eta = &inst->v[VR_eta_1];
    in->eta_dot = &inst->v[VR_eta_dot_1];
    in->nu = &inst->v[VR_nu_1];
    in->eta_d = &inst->v[VR_eta_d_1];
    in->eta_d_dot = &inst->v[VR_eta_d_dot_1];
    in->eta_d_ddot = &inst->v[VR_eta_d_ddot_1];
    in->u_d = inst->v[VR_u_d];
    in->u_water = inst->v[VR_u_water];
}

void ctrl_signals(const CtrlConfig *cfg, const CtrlInputs *in, double z_int, CtrlSignals *sig)
{
    int k;
    for (k = 0; k < CTRL_MAX_CH; k++) {
        sig->e[k] = sig->de[k] = sig->x_d[k] = sig->x_d_dot[k] = sig->x_d_ddot[k] = 0.0;
        sig->first_order[k] = 0;
    }
    sig->theta_d = sig->theta_d_dot = sig->e_z = sig->u = 0.0;
    sig->theta_clipped = 0;
    if (cfg->mode != CTRL_AUV_6DOF) {
        for (k = 0; k < cfg->n_ch && k < CTRL_MAX_CH; k++) {
            int i = cfg->ch[k];
            sig->e[k] = in->eta_d[i] - in->eta[i];
            sig->de[k] = in->eta_d_dot[i] - in->eta_dot[i];
            sig->x_d[k] = in->eta_d[i];
            sig->x_d_dot[k] = in->eta_d_dot[i];
            sig->x_d_ddot[k] = in->eta_d_ddot[i];
        }
        return;
    }
    ctrl_pitch_command(&cfg->depth, in->eta_d[2], in->eta_d_dot[2], in->eta[2], in->eta_dot[2],
                       z_int, &sig->theta_d, &sig->theta_d_dot, &sig->theta_clipped);
    sig->u = cfg->water ? in->u_water : in->nu[0];
    sig->e[0] = in->u_d - sig->u;
    sig->e[1] = sig->theta_d - in->eta[4];
    sig->e[2] = ctrl_wrap_angle(in->eta_d[5] - in->eta[5]);
    sig->de[0] = 0.0;
    sig->de[1] = sig->theta_d_dot - in->eta_dot[4];
    sig->de[2] = in->eta_d_dot[5] - in->eta_dot[5];
    sig->x_d[0] = in->u_d;
    sig->x_d[1] = sig->theta_d;
    sig->x_d[2] = in->eta_d[5];
    sig->x_d_dot[1] = sig->theta_d_dot;
    sig->x_d_dot[2] = in->eta_d_dot[5];
    sig->x_d_ddot[2] = in->eta_d_ddot[5];
    sig->first_order[0] = 1;
    sig->e_z = in->eta_d[2] - in->eta[2];
}

int ctrl_limits(const CtrlConfig *cfg, double u, double lo[CTRL_MAX_CH], double hi[CTRL_MAX_CH])
{
    int k, has = 0;
    for (k = 0; k < CTRL_MAX_CH; k++) {
        lo[k] = -INFINITY;
        hi[k] = INFINITY;
    }
    if (cfg->has_tau_max) {
        for (k = 0; k < cfg->n_ch && k < CTRL_MAX_CH; k++) {
            lo[k] = -cfg->tau_max[k];
            hi[k] = cfg->tau_max[k];
        }
        has = 1;
    }
    if (cfg->mode == CTRL_AUV_6DOF) {
        double alo[3], ahi[3];
        ctrl_alloc_limits(&cfg->alloc, u, alo, ahi);
        for (k = 0; k < 3; k++) {
            lo[k] = has ? ctrl_maximum(lo[k], alo[k]) : alo[k];
            hi[k] = has ? ctrl_minimum(hi[k], ahi[k]) : ahi[k];
        }
        has = 1;
    }
    return has;
}

void ctrl_saturate(int n_ch, double tau_ch[CTRL_MAX_CH], int has_limits,
                   const double lo[CTRL_MAX_CH], const double hi[CTRL_MAX_CH],
                   int clipped[CTRL_MAX_CH])
{
    int k;
    for (k = 0; k < CTRL_MAX_CH; k++) clipped[k] = 0;
    if (!has_limits) return;
    for (k = 0; k < n_ch && k < CTRL_MAX_CH; k++) {
        double y = ctrl_minimum(ctrl_maximum(tau_ch[k], lo[k]), hi[k]);
        clipped[k] = y != tau_ch[k];
        tau_ch[k] = y;
    }
}

double ctrl_advance_depth_integral(const CtrlConfig *cfg, double z_int, const CtrlSignals *sig,
                                   double h)
{
    if (cfg->mode == CTRL_AUV_6DOF && !sig->theta_clipped) return z_int + h * sig->e_z;
    return z_int;
}

void ctrl_assemble(const CtrlConfig *cfg, const double tau_ch[CTRL_MAX_CH],
                   const double s_ch[CTRL_MAX_CH], const double f_ch[CTRL_MAX_CH], double W_norm,
                   const CtrlSignals *sig, CtrlOutputs *out)
{
    int k;
    for (k = 0; k < 6; k++) out->tau[k] = out->s[k] = out->f_hat[k] = 0.0;
    for (k = 0; k < cfg->n_ch && k < CTRL_MAX_CH; k++) {
        int i = cfg->ch[k];
        if (i < 0 || i > 5) continue;
        out->tau[i] = tau_ch[k];
        out->s[i] = s_ch[k];
        out->f_hat[i] = f_ch[k];
    }
    out->rudder = out->stern_plane = out->propeller_rpm = 0.0;
    if (cfg->mode == CTRL_AUV_6DOF)
        ctrl_allocate(&cfg->alloc, out->tau[0], out->tau[4], out->tau[5], sig->u, &out->rudder,
                      &out->stern_plane, &out->propeller_rpm);
    out->W_norm = W_norm;
    out->theta_d = sig->theta_d;
}

void ctrl_write_outputs(Instance *inst, const CtrlOutputs *out)
{
    int k;
    for (k = 0; k < 6; k++) {
        inst->v[VR_tau_1 + k] = out->tau[k];
        inst->v[VR_s_1 + k] = out->s[k];
        inst->v[VR_f_hat_1 + k] = out->f_hat[k];
    }
    inst->v[VR_rudder] = out->rudder;
    inst->v[VR_stern_plane] = out->stern_plane;
    inst->v[VR_propeller_rpm] = out->propeller_rpm;
    inst->v[VR_W_norm] = out->W_norm;
    inst->v[VR_theta_d] = out->theta_d;
}
