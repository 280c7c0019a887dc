/* RemusPlant: Prestero's 6-DOF REMUS (the generated fast RK4 of plant/remus6dof.py) or the
 * paper's reduced diving and steering models (plant/paper_models.py), behind the shared plant
 * slave (plant_common, fmus/models/plant_base.py). Every number is computed with the Python
 * kind's operations in its order; the comments name the Python each part mirrors. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"
#include "plant_common.h"
#include "small_inverse.h"

/* the coefficient parameters are one block of value references in RemusParams' order */
typedef char coefficient_block_check[VR_thrust_limit - VR_m == REMUS_N_COEFFICIENTS - 1 ? 1 : -1];

#define N6 15    /* 6dof states */
#define NPAPER 12 /* paper model states */

/* math.degrees' factor */
#define RAD_TO_DEG (180.0 / 3.141592653589793)

static int n_states(const Instance *inst) {
    return inst->s.dynamics == ITEM_dynamics_6dof ? N6 : NPAPER;
}

/* EulerSingularityError's text (plant.remus6dof._check_theta). */
static void theta_message(char *buf, size_t size, double theta) {
    snprintf(buf, size, "pitch theta = %.3f deg is within 1.0 deg of +/-90 deg: ZYX Euler "
             "angles are singular there (T(Theta) has 1/cos(theta)); the model cannot continue",
             theta * RAD_TO_DEG);
}

static int theta_ok(double theta) { return fabs(cos(theta)) > REMUS6DOF_COS_LIMIT; }

/* RemusPlant.params: the chosen set, each coefficient parameter left at its start value (the
 * default set's) taking the set's value; then RemusParams' checks. */
static int resolve_params(Instance *inst) {
    const int set = (int)inst->v[VR_parameter_set] - 1;
    double values[REMUS_N_COEFFICIENTS];
    char problems[2048];
    int k, overridden = 0;
    for (k = 0; k < REMUS_N_COEFFICIENTS; k++) {
        const double v = inst->v[VR_m + k];
        if (v != REMUS_SET_VALUES[REMUS_DEFAULT_SET][k]) {
            values[k] = v;
            overridden = 1;
        } else {
            values[k] = REMUS_SET_VALUES[set][k];
        }
    }
    remus_params_from_values(values, &inst->s.p);
    if (overridden && remus_params_check(&inst->s.p, problems, sizeof problems) > 0) {
        fmu_log_error(inst, "initialization failed: parameter set '%s': %s",
                      REMUS_SET_NAMES[set], problems);
        return MODEL_ERROR;
    }
    return MODEL_OK;
}

/* M = M_RB + M_A (plant.remus6dof.M), element for element as numpy adds them. */
static void mass_matrix(const RemusParams *p, double M[6][6]) {
    double rb[6][6], a[6][6];
    const double S[3][3] = {{0.0, -p->z_g, p->y_g}, {p->z_g, 0.0, -p->x_g},
                            {-p->y_g, p->x_g, 0.0}};
    const double nm = -p->m;
    int i, j;
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) rb[i][j] = a[i][j] = 0.0;
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            rb[i][j] = p->m * (i == j ? 1.0 : 0.0);
            rb[i][3 + j] = nm * S[i][j];
            rb[3 + i][j] = p->m * S[i][j];
        }
    }
    rb[3][3] = p->I_xx;
    rb[4][4] = p->I_yy;
    rb[5][5] = p->I_zz;
    a[0][0] = -p->X_udot;
    a[1][1] = -p->Y_vdot, a[1][5] = -p->Y_rdot;
    a[2][2] = -p->Z_wdot, a[2][4] = -p->Z_qdot;
    a[3][3] = -p->K_pdot;
    a[4][2] = -p->M_wdot, a[4][4] = -p->M_qdot;
    a[5][1] = -p->N_vdot, a[5][5] = -p->N_rdot;
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) M[i][j] = rb[i][j] + a[i][j];
}

/* DivingModel.make_fast_rhs's constants. */
static int diving_constants(Instance *inst) {
    ModelState *s = &inst->s;
    const RemusParams *p = &s->p;
    const double u = inst->v[VR_u_nominal];
    double M[SMALL_INVERSE_MAX][SMALL_INVERSE_MAX], Mi[SMALL_INVERSE_MAX][SMALL_INVERSE_MAX];
    M[0][0] = p->m - p->Z_wdot;
    M[0][1] = -(p->m * p->x_g + p->Z_qdot);
    M[1][0] = -(p->m * p->x_g + p->M_wdot);
    M[1][1] = p->I_yy - p->M_qdot;
    if (small_inverse(2, (const double(*)[SMALL_INVERSE_MAX])M, Mi) != 0) {
        fmu_log_error(inst, "initialization failed: Singular matrix");
        return MODEL_ERROR;
    }
    s->a11 = Mi[0][0], s->a12 = Mi[0][1], s->a21 = Mi[1][0], s->a22 = Mi[1][1];
    s->c11 = -p->Z_uw * u, s->c12 = -(p->m + p->Z_uq) * u;
    s->c21 = -p->M_uw * u, s->c22 = -p->M_uq * u;
    s->BW = p->B - p->W;
    s->gs = p->B * p->z_b - p->W * p->z_g, s->gc = p->B * p->x_b - p->W * p->x_g;
    return MODEL_OK;
}

/* SteeringModel.make_fast_rhs's constants (a zero mass divides by zero in Python). */
static int steering_constants(Instance *inst) {
    ModelState *s = &inst->s;
    const double d1 = s->p.m - s->p.X_udot, d2 = s->p.m - s->p.Y_vdot;
    if (d1 == 0.0 || d2 == 0.0) {
        fmu_log_error(inst, "initialization failed: unexpected ZeroDivisionError('float "
                      "division by zero')");
        return MODEL_ERROR;
    }
    s->m1 = 1.0 / d1, s->m2 = 1.0 / d2;
    return MODEL_OK;
}

/* The actuator positions acting now (plant.remus6dof.actuator_positions). */
static double saturate(double d, double lim) {
    double lo = -lim > d ? -lim : d; /* Python's max(d, -lim) */
    return lim < lo ? lim : lo;      /* min(., lim) */
}

/* Remus6DOFPlant.outputs: J(eta) nu as numpy's 6 x 6 matrix-vector product sums it (the
 * BLAS kernel: lanes 0..3 pairwise, then columns 4 and 5 fused), speed and u_water through
 * the water. The caller has checked theta. */
static void outputs_6dof(const Instance *inst, const double *x, const PlantInputs *in,
                         PlantOutputs *y) {
    const RemusParams *p = &inst->s.p;
    const double phi = x[3], theta = x[4];
    const double cf = cos(phi), sf = sin(phi), ct = cos(theta), tt = tan(theta);
    double Jm[6][6], R[3][3], vr[3];
    int i, j;
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) Jm[i][j] = 0.0;
    plant_rotation(phi, theta, x[5], R);
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) Jm[i][j] = R[i][j];
    Jm[3][3] = 1.0, Jm[3][4] = sf * tt, Jm[3][5] = cf * tt;
    Jm[4][3] = 0.0, Jm[4][4] = cf, Jm[4][5] = -sf;
    Jm[5][3] = 0.0, Jm[5][4] = sf / ct, Jm[5][5] = cf / ct;
    for (i = 0; i < 6; i++) {
        const double *r = Jm[i], *nu = x + 6;
        y->eta[i] = x[i];
        y->nu[i] = x[6 + i];
        y->eta_dot[i] = ((r[0] * nu[0] + r[2] * nu[2]) + (r[1] * nu[1] + r[3] * nu[3]))
                        + fma(r[4], nu[4], r[5] * nu[5]);
    }
    for (i = 0; i < 3; i++)
        vr[i] = x[6 + i] - (0.0 + R[0][i] * in->current_ned[0] + R[1][i] * in->current_ned[1]
                            + R[2][i] * in->current_ned[2]);
    y->depth = x[2];
    y->speed = sqrt(vr[0] * vr[0] + vr[1] * vr[1] + vr[2] * vr[2]);
    y->u_water = vr[0];
    y->rudder_actual = p->fin_time_constant > 0.0 ? x[12] : saturate(in->rudder, p->fin_limit);
    y->stern_plane_actual =
        p->fin_time_constant > 0.0 ? x[13] : saturate(in->stern_plane, p->fin_limit);
    y->propeller_rpm_actual = p->prop_time_constant > 0.0 ? x[14] : in->propeller_rpm;
}

/* _PaperPlant.outputs with the models' scalar kinematics. */
static void outputs_paper(const Instance *inst, const double *x, const PlantInputs *in,
                          PlantOutputs *y) {
    const int diving = inst->s.dynamics == ITEM_dynamics_paper_diving;
    const int i = diving ? 2 : 0, j = diving ? 4 : 1;
    const double n1 = x[6 + i], n2 = x[6 + j];
    const double *cur = in->current_ned;
    double ed_i, ed_j, nr_i, nr_j, nr[3];
    int k;
    if (diving) {
        const double ct = cos(x[j]);
        ed_i = 0.0 + ct * n1 + 0.0 * n2, ed_j = 0.0 + 0.0 * n1 + 1.0 * n2;
        nr_i = n1 - cur[2] * ct, nr_j = n2 - 0.0;
    } else {
        ed_i = 0.0 + 1.0 * n1 + 0.0 * n2, ed_j = 0.0 + 0.0 * n1 + 1.0 * n2;
        nr_i = n1 - cur[0], nr_j = n2 - cur[1];
    }
    for (k = 0; k < 6; k++) {
        y->eta[k] = x[k];
        y->nu[k] = x[6 + k];
        y->eta_dot[k] = 0.0;
    }
    y->eta_dot[i] = ed_i, y->eta_dot[j] = ed_j;
    for (k = 0; k < 3; k++) nr[k] = x[6 + k];
    if (i < 3) nr[i] = nr_i;
    if (j < 3) nr[j] = nr_j;
    y->depth = x[2];
    y->speed = sqrt(nr[0] * nr[0] + nr[1] * nr[1] + nr[2] * nr[2]);
    y->u_water = nr[0];
    y->rudder_actual = y->stern_plane_actual = y->propeller_rpm_actual = 0.0;
}

static void write_outputs(Instance *inst, const double *x, const PlantInputs *in) {
    PlantOutputs y;
    if (inst->s.dynamics == ITEM_dynamics_6dof)
        outputs_6dof(inst, x, in, &y);
    else
        outputs_paper(inst, x, in, &y);
    plant_write_outputs(inst, &y);
}

int model_setup(Instance *inst) {
    ModelState *s = &inst->s;
    PlantInputs in;
    double eta0[6], nu0[6];
    int k;
    s->dynamics = (int)inst->v[VR_dynamics];
    s->substeps = (long)inst->v[VR_substeps];
    if (resolve_params(inst) != MODEL_OK) return MODEL_ERROR;
    if (s->dynamics == ITEM_dynamics_6dof) {
        double M[6][6];
        mass_matrix(&s->p, M);
        if (block_inverse6((const double(*)[6])M, s->c6.mi) != 0) {
            fmu_log_error(inst, "initialization failed: Singular matrix");
            return MODEL_ERROR;
        }
        remus6dof_coef(&s->p, &s->c6);
    } else if (s->dynamics == ITEM_dynamics_paper_diving) {
        if (diving_constants(inst) != MODEL_OK) return MODEL_ERROR;
    } else if (steering_constants(inst) != MODEL_OK) {
        return MODEL_ERROR;
    }
    plant_read_inputs(inst, &in);
    plant_initial_eta_nu(inst, eta0, nu0);
    if (s->dynamics == ITEM_dynamics_6dof && !theta_ok(eta0[4])) {
        char why[256];
        theta_message(why, sizeof why, eta0[4]);
        fmu_log_error(inst, "initialization failed: %s", why);
        return MODEL_ERROR;
    }
    for (k = 0; k < 6; k++) {
        s->x[k] = eta0[k];
        s->x[6 + k] = nu0[k];
    }
    s->x[12] = s->x[13] = s->x[14] = 0.0; /* the actuators at rest (saturate(0) = 0) */
    write_outputs(inst, s->x, &in);
    return MODEL_OK;
}

/* DivingModel / SteeringModel .make_fast_rhs's f(x, tau, cur). */
static void paper_rhs(const ModelState *s, const double x[4], const double tau[2],
                      const double cur[3], double out[4]) {
    if (s->dynamics == ITEM_dynamics_paper_diving) {
        const RemusParams *p = &s->p;
        const double ct = cos(x[1]), st = sin(x[1]);
        const double w = x[2], q = x[3];
        const double wr = w - cur[2] * ct;
        const double aw = fabs(wr), aq = fabs(q);
        const double F1 = tau[0] - s->c11 * wr - s->c12 * q + p->Z_wabsw * aw * wr
                          + p->Z_qabsq * aq * q - ct * s->BW;
        const double F2 = tau[1] - s->c21 * wr - s->c22 * q + p->M_wabsw * aw * wr
                          + p->M_qabsq * aq * q + st * s->gs + ct * s->gc;
        out[0] = ct * w, out[1] = q;
        out[2] = s->a11 * F1 + s->a12 * F2, out[3] = s->a21 * F1 + s->a22 * F2;
    } else {
        const RemusParams *p = &s->p;
        const double u = x[2], v = x[3];
        const double ur = u - cur[0], vr = v - cur[1];
        const double F1 = tau[0] + p->X_uabsu * fabs(ur) * ur;
        const double F2 = tau[1] + p->Y_uv * ur * vr + p->Y_vabsv * fabs(vr) * vr;
        out[0] = u, out[1] = v, out[2] = s->m1 * F1, out[3] = s->m2 * F2;
    }
}

/* _PaperPlant.step: RK4 on the reduced states, unrolled as the Python writes it. Returns 0, or
 * 1 with the reduced state non-finite. */
static int paper_step(const ModelState *s, const PlantInputs *in, double h, double x[15],
                      double xr[4]) {
    const int diving = s->dynamics == ITEM_dynamics_paper_diving;
    const int i = diving ? 2 : 0, j = diving ? 4 : 1;
    const double tau2[2] = {in->tau_ext[i], in->tau_ext[j]};
    const double dt = h / (double)s->substeps, hdt = 0.5 * dt, sixth = dt / 6.0;
    long it;
    int k;
    xr[0] = x[i], xr[1] = x[j], xr[2] = x[6 + i], xr[3] = x[6 + j];
    for (it = 0; it < s->substeps; it++) {
        double a[4], b[4], c[4], d[4], t[4];
        paper_rhs(s, xr, tau2, in->current_ned, a);
        for (k = 0; k < 4; k++) t[k] = xr[k] + hdt * a[k];
        paper_rhs(s, t, tau2, in->current_ned, b);
        for (k = 0; k < 4; k++) t[k] = xr[k] + hdt * b[k];
        paper_rhs(s, t, tau2, in->current_ned, c);
        for (k = 0; k < 4; k++) t[k] = xr[k] + dt * c[k];
        paper_rhs(s, t, tau2, in->current_ned, d);
        for (k = 0; k < 4; k++) xr[k] = xr[k] + sixth * (a[k] + d[k] + 2.0 * (b[k] + c[k]));
    }
    if (!plant_sum_finite(xr, 4)) return 1;
    x[i] = xr[0], x[j] = xr[1], x[6 + i] = xr[2], x[6 + j] = xr[3];
    return 0;
}

int model_step(Instance *inst, double t, double h) {
    ModelState *s = &inst->s;
    PlantInputs in;
    double x[15];
    char why[1024], list[700];
    int k, status;
    plant_read_inputs(inst, &in);
    memcpy(x, s->x, sizeof x);
    if (s->dynamics == ITEM_dynamics_6dof) {
        const RemusParams *p = &s->p;
        double u[12], theta = 0.0;
        u[0] = in.rudder, u[1] = in.stern_plane, u[2] = in.propeller_rpm;
        for (k = 0; k < 6; k++) u[3 + k] = in.tau_ext[k];
        for (k = 0; k < 3; k++) u[9 + k] = in.current_ned[k];
        /* Remus6DOFPlant._sync_lagless: with no lag the actuator state is the command */
        if (p->fin_time_constant == 0.0) {
            x[12] = saturate(u[0], p->fin_limit);
            x[13] = saturate(u[1], p->fin_limit);
        }
        if (p->prop_time_constant == 0.0) x[14] = u[2];
        if (remus6dof_rk4(&s->c6, x, u, h, s->substeps, &theta) != 0) {
            theta_message(why, sizeof why, theta);
            return plant_step_failed(inst, t, h, why);
        }
        if (!plant_sum_finite(x, N6)) {
            snprintf(why, sizeof why, "Remus6DOFPlant.step: state became non-finite: %s",
                     plant_fmt_list(list, sizeof list, x, N6));
            return plant_step_failed(inst, t, h, why);
        }
    } else {
        double xr[4];
        if (paper_step(s, &in, h, x, xr) != 0) {
            snprintf(why, sizeof why, "%s.step: state became non-finite: %s",
                     s->dynamics == ITEM_dynamics_paper_diving ? "PaperDivingPlant"
                                                                : "PaperSteeringPlant",
                     plant_fmt_list(list, sizeof list, xr, 4));
            return plant_step_failed(inst, t, h, why);
        }
    }
    status = plant_check_state(inst, x, (size_t)n_states(inst), t, h);
    if (status != MODEL_OK) return status;
    if (s->dynamics == ITEM_dynamics_6dof && !theta_ok(x[4])) {
        /* the Python kind commits the step, then fails writing the outputs (J(eta) raises);
         * here the step is refused before anything changes */
        theta_message(why, sizeof why, x[4]);
        return plant_step_failed(inst, t, h, why);
    }
    memcpy(s->x, x, sizeof x);
    write_outputs(inst, s->x, &in);
    return MODEL_OK;
}
