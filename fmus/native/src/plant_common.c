/* The plant FMUs' shared slave (fmus/models/plant_base.py, PlantSlave): see plant_common.h. */
#include "plant_common.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

void plant_read_inputs(const Instance *inst, PlantInputs *in) {
    const double *v = inst->v;
    int i;
    in->rudder = v[VR_rudder];
    in->stern_plane = v[VR_stern_plane];
    in->propeller_rpm = v[VR_propeller_rpm];
    for (i = 0; i < 6; i++) in->tau_ext[i] = v[VR_tau_ext_1 + i];
    for (i = 0; i < 3; i++) in->current_ned[i] = v[VR_current_ned_1 + i];
}

void plant_write_outputs(Instance *inst, const PlantOutputs *y) {
    double *v = inst->v;
    int i;
    for (i = 0; i < 6; i++) {
        v[VR_eta_1 + i] = y->eta[i];
        v[VR_nu_1 + i] = y->nu[i];
        v[VR_eta_dot_1 + i] = y->eta_dot[i];
    }
    v[VR_depth] = y->depth;
    v[VR_speed] = y->speed;
    v[VR_u_water] = y->u_water;
    v[VR_rudder_actual] = y->rudder_actual;
    v[VR_stern_plane_actual] = y->stern_plane_actual;
    v[VR_propeller_rpm_actual] = y->propeller_rpm_actual;
}

void plant_rotation(double phi, double theta, double psi, double R[3][3]) {
    double cf = cos(phi), sf = sin(phi);
    double ct = cos(theta), st = sin(theta);
    double cp = cos(psi), sp = sin(psi);
    R[0][0] = cp * ct;
    R[0][1] = -sp * cf + cp * st * sf;
    R[0][2] = sp * sf + cp * cf * st;
    R[1][0] = sp * ct;
    R[1][1] = cp * cf + sf * st * sp;
    R[1][2] = -cp * sf + st * sp * cf;
    R[2][0] = -st;
    R[2][1] = ct * sf;
    R[2][2] = ct * cf;
}

void plant_current_body(const double eta[6], const double current_ned[3], double nu_c[6]) {
    double R[3][3];
    int i;
    plant_rotation(eta[3], eta[4], eta[5], R);
    for (i = 0; i < 3; i++) {
        nu_c[i] = 0.0 + R[0][i] * current_ned[0] + R[1][i] * current_ned[1]
                  + R[2][i] * current_ned[2];
        nu_c[3 + i] = 0.0;
    }
}

void plant_initial_eta_nu(const Instance *inst, double eta0[6], double nu0[6]) {
    const double *v = inst->v;
    int i;
    for (i = 0; i < 6; i++) {
        eta0[i] = v[VR_eta0_1 + i];
        nu0[i] = v[VR_nu0_1 + i];
    }
    if (v[VR_nu0_through_water] != 0.0) {
        double cur[3], nu_c[6];
        for (i = 0; i < 3; i++) cur[i] = v[VR_current_ned_1 + i];
        plant_current_body(eta0, cur, nu_c);
        for (i = 0; i < 6; i++) nu0[i] += nu_c[i];
    }
}

const char *plant_fmt_list(char *buf, size_t size, const double *x, size_t n) {
    /* keeps 5 bytes free for "...]" and the terminator, so a cut list still closes */
    size_t used = 0, k;
    if (size < 6) {
        if (size > 0) buf[0] = '\0';
        return buf;
    }
    buf[used++] = '[';
    for (k = 0; k < n; k++) {
        char num[32];
        size_t len;
        fmt_real(num, x[k]);
        len = strlen(num);
        if (used + len + 2 + 5 > size) {
            memcpy(buf + used, "...]", 5);
            return buf;
        }
        if (k > 0) {
            buf[used++] = ',';
            buf[used++] = ' ';
        }
        memcpy(buf + used, num, len);
        used += len;
    }
    memcpy(buf + used, "]", 2);
    return buf;
}

int plant_step_failed(Instance *inst, double t, double h, const char *why) {
    char a[32], b[32];
    fmu_log_discard(inst, "step at t = %s discarded: plant step over [%s, %s] failed: %s",
                    fmt_real(a, t), a, fmt_real(b, t + h), why);
    return MODEL_DISCARD;
}

int plant_sum_finite(const double *x, size_t n) {
    double s = 0.0;
    size_t k;
    for (k = 0; k < n; k++) s += x[k];
    return isfinite(s) ? 1 : 0;
}

int plant_check_state(Instance *inst, const double *x, size_t n, double t, double h) {
    char a[32], b[32], c[32], d[32];
    double limit = inst->v[VR_divergence_limit], biggest = -1.0;
    size_t k, worst = 0;
    for (k = 0; k < n; k++) {
        if (!isfinite(x[k])) {
            fmu_log_discard(inst, "step at t = %s discarded: plant state entry %u became %s "
                            "over [%s, %s]", fmt_real(a, t), (unsigned)k, fmt_real(b, x[k]),
                            a, fmt_real(c, t + h));
            return MODEL_DISCARD;
        }
    }
    if (n < 12) return MODEL_OK;
    for (k = 0; k < 6; k++) {
        if (fabs(x[6 + k]) > biggest) {
            biggest = fabs(x[6 + k]);
            worst = k;
        }
    }
    if (biggest > limit) {
        fmu_log_discard(inst, "step at t = %s discarded: nu[%u] = %s exceeds divergence_limit "
                        "= %s at t = %s", fmt_real(a, t), (unsigned)(worst + 1),
                        fmt_real(b, x[6 + worst]), fmt_real(c, limit), fmt_real(d, t + h));
        return MODEL_DISCARD;
    }
    return MODEL_OK;
}
