/* NavigationSensors: depth sensor, AHRS, heading, rate gyros, DVL, fixes, water speed and dead
 * reckoning, the C twin of plant/sensors.py (NavigationSensors) behind
 * fmus/models/navigation_sensors.py. Every channel: noise, bias random walk, sample and hold
 * on its own sample grid, latency, dropout; one numpy PCG64 stream per channel from
 * SeedSequence([seed, channel]) (rng.c), drawn as the Python draws: per sample 2n standard
 * normals (the walk, then the noise) and one uniform (the dropout), whatever the parameters.
 * The outputs after doStep(t, h) are the measurement published at t + h from the inputs
 * given at t. Operation order follows the Python expression by expression. */
#include <math.h>
#include <string.h>

#include "model.h"

#define HOUR 3600.0 /* s, the reference time of bias_walk */
#define EPS 1e-9    /* s, grid tolerance (times are snapped to whole nanoseconds) */

enum { CH_DEPTH, CH_ATTITUDE, CH_HEADING, CH_GYRO, CH_DVL, CH_FIX, CH_WATER_SPEED };

static const char *const CHANNEL_NAME[SENS_N_CHANNELS] = {
    "depth", "attitude", "heading", "gyro", "dvl", "fix", "water_speed"};

/* CHANNEL_TRUTH: indices into the truth [eta, nu, u_water] (13 entries) */
static const int N_AXES[SENS_N_CHANNELS] = {1, 2, 1, 3, 3, 2, 1};
static const int TRUTH_INDEX[SENS_N_CHANNELS][SENS_MAX_AXES] = {
    {2, 0, 0}, {3, 4, 0}, {5, 0, 0}, {9, 10, 11}, {6, 7, 8}, {0, 1, 0}, {12, 0, 0}};

/* each channel's parameters */
typedef struct {
    int enabled;
    double noise, bias, bias_walk, period, latency, dropout;
} ChannelParams;

static const int VR_PARAMS[SENS_N_CHANNELS][7] = {
#define ROW(c)                                                                                \
    {VR_##c##_enabled, VR_##c##_noise, VR_##c##_bias, VR_##c##_bias_walk, VR_##c##_period,  \
     VR_##c##_latency, VR_##c##_dropout}
    ROW(depth), ROW(attitude), ROW(heading), ROW(gyro), ROW(dvl), ROW(fix), ROW(water_speed)
#undef ROW
};

static ChannelParams channel_params(const Instance *inst, int c) {
    const int *vr = VR_PARAMS[c];
    ChannelParams p;
    p.enabled = inst->v[vr[0]] != 0.0;
    p.noise = inst->v[vr[1]];
    p.bias = inst->v[vr[2]];
    p.bias_walk = inst->v[vr[3]];
    p.period = inst->v[vr[4]];
    p.latency = inst->v[vr[5]];
    p.dropout = inst->v[vr[6]];
    return p;
}

/* measured_eta_dot: J(eta) nu (Fossen 2011 eq. 2.40, ZYX Euler angles) */
static void eta_dot(const double eta[6], const double nu[6], double out[6]) {
    const double phi = eta[3], theta = eta[4], psi = eta[5];
    const double u = nu[0], v = nu[1], w = nu[2], p = nu[3], q = nu[4], r = nu[5];
    const double cf = cos(phi), sf = sin(phi);
    const double ct = cos(theta), st = sin(theta);
    const double cp = cos(psi), sp = sin(psi);
    out[0] = cp * ct * u + (cp * st * sf - sp * cf) * v + (sp * sf + cp * cf * st) * w;
    out[1] = sp * ct * u + (cf * cp + sf * st * sp) * v + (sp * st * cf - cp * sf) * w;
    out[2] = -st * u + ct * sf * v + ct * cf * w;
    out[3] = p + (q * sf + r * cf) * st / ct;
    out[4] = q * cf - r * sf;
    out[5] = (q * sf + r * cf) / ct;
}

/* _horizontal_velocity: the first two rows of R(phi, theta, psi) v */
static void horizontal_velocity(const double att[2], double psi, const double v[3],
                                double out[2]) {
    const double phi = att[0], theta = att[1];
    const double cf = cos(phi), sf = sin(phi);
    const double ct = cos(theta), st = sin(theta);
    const double cp = cos(psi), sp = sin(psi);
    const double u = v[0], vv = v[1], w = v[2];
    out[0] = cp * ct * u + (cp * st * sf - sp * cf) * vv + (sp * sf + cp * cf * st) * w;
    out[1] = sp * ct * u + (cf * cp + sf * st * sp) * vv + (sp * st * cf - cp * sf) * w;
}

/* NavigationSensors.outputs: eta, nu, eta_dot and u_water of the state */
static void write_outputs(Instance *inst) {
    const ModelState *s = &inst->s;
    double eta[6], nu[6], ed[6];
    int i;
    eta[0] = s->position[0];
    eta[1] = s->position[1];
    eta[2] = s->ch[CH_DEPTH].held[0];
    eta[3] = s->ch[CH_ATTITUDE].held[0];
    eta[4] = s->ch[CH_ATTITUDE].held[1];
    eta[5] = s->ch[CH_HEADING].held[0];
    for (i = 0; i < 3; ++i) {
        nu[i] = s->ch[CH_DVL].held[i];
        nu[3 + i] = s->ch[CH_GYRO].held[i];
    }
    eta_dot(eta, nu, ed);
    for (i = 0; i < 6; ++i) {
        inst->v[VR_eta_1 + i] = eta[i];
        inst->v[VR_nu_1 + i] = nu[i];
        inst->v[VR_eta_dot_1 + i] = ed[i];
    }
    inst->v[VR_u_water] = s->ch[CH_WATER_SPEED].held[0];
}

int model_setup(Instance *inst) {
    ModelState *s = &inst->s;
    const double *v = inst->v;
    double eta[6], nu[6], ed[6];
    char a[32], b[32];
    int c, i;
    /* more samples in flight than the ring holds: one per sample interval of the latency,
     * plus the one being taken and one the sample grid's phase can add */
    for (c = 0; c < SENS_N_CHANNELS; ++c) {
        const ChannelParams p = channel_params(inst, c);
        if (p.enabled && p.period > 0.0 && floor(p.latency / p.period) + 2.0 > SENS_MAX_PENDING) {
            fmu_log_error(inst, "initialization failed: parameter %s_latency = %s is too long "
                          "for %s_period = %s: more than %d samples in flight (the native "
                          "NavigationSensors holds at most %d per channel)",
                          CHANNEL_NAME[c], fmt_real(a, p.latency), CHANNEL_NAME[c],
                          fmt_real(b, p.period), SENS_MAX_PENDING, SENS_MAX_PENDING);
            return MODEL_ERROR;
        }
    }
    /* initial_state(t0): not started; the first step aligns every channel */
    memset(s, 0, sizeof *s);
    s->t = inst->start_time;
    s->t0 = inst->start_time;
    s->k = 0;
    s->started = 0;
    for (c = 0; c < SENS_N_CHANNELS; ++c) {
        SensChannel *ch = &s->ch[c];
        const uint64_t entropy[2] = {(uint64_t)v[VR_seed], (uint64_t)c};
        rng_pcg64_seed(&ch->rng, entropy, 2);
        for (i = 0; i < N_AXES[c]; ++i) ch->bias[i] = v[VR_PARAMS[c][2]];
        ch->next_due = s->t0;
        ch->last_sample = s->t0;
    }
    /* aligned at the start: the inputs as given in Initialization Mode */
    for (i = 0; i < 6; ++i) {
        eta[i] = v[VR_eta_true_1 + i];
        nu[i] = v[VR_nu_true_1 + i];
    }
    eta_dot(eta, nu, ed);
    for (i = 0; i < 6; ++i) {
        inst->v[VR_eta_1 + i] = eta[i];
        inst->v[VR_nu_1 + i] = nu[i];
        inst->v[VR_eta_dot_1 + i] = ed[i];
    }
    inst->v[VR_u_water] = v[VR_u_water_true];
    return MODEL_OK;
}

/* One channel's step (_advance): sample at t if due, then deliver what has arrived by t_end.
 * Returns -1 if a kept sample finds the ring full (model_step checks that first). */
static int advance(const ChannelParams *p, int n, const double truth[SENS_MAX_AXES], double t,
                   double t_end, double t0, SensChannel *ch) {
    int i;
    if (!p->enabled) {
        for (i = 0; i < n; ++i) ch->held[i] = truth[i];
        ch->next_due = t;
        ch->last_sample = t;
        return 0;
    }
    /* deliver first what was in flight: the times are in sampling order, so this is the
     * Python's append-then-deliver */
    while (ch->count > 0 && ch->pending_t[ch->head] <= t_end + EPS) {
        for (i = 0; i < n; ++i) ch->held[i] = ch->pending_v[ch->head][i];
        ch->head = (ch->head + 1) % SENS_MAX_PENDING;
        ch->count--;
        ch->n_delivered++;
    }
    if (t >= ch->next_due - EPS) {
        double draws[2 * SENS_MAX_AXES], d, scale;
        int lost;
        for (i = 0; i < 2 * n; ++i) draws[i] = rng_standard_normal(&ch->rng);
        lost = rng_random(&ch->rng) < p->dropout;
        d = t - ch->last_sample;
        /* Python's max(d, 0.0): d unless 0.0 > d */
        scale = p->bias_walk * sqrt((0.0 > d ? 0.0 : d) / HOUR);
        for (i = 0; i < n; ++i) ch->bias[i] = ch->bias[i] + scale * draws[i];
        ch->n_samples++;
        if (lost) {
            ch->n_dropped++;
        } else {
            const double due = t + p->latency;
            double value[SENS_MAX_AXES] = {0.0, 0.0, 0.0};
            for (i = 0; i < n; ++i) value[i] = truth[i] + ch->bias[i] + p->noise * draws[n + i];
            if (ch->count == 0 && due <= t_end + EPS) {
                /* delivered within this step */
                for (i = 0; i < n; ++i) ch->held[i] = value[i];
                ch->n_delivered++;
            } else {
                int slot;
                if (ch->count >= SENS_MAX_PENDING) return -1;
                slot = (ch->head + ch->count) % SENS_MAX_PENDING;
                ch->pending_t[slot] = due;
                for (i = 0; i < SENS_MAX_AXES; ++i) ch->pending_v[slot][i] = value[i];
                ch->count++;
            }
        }
        ch->last_sample = t;
        if (p->period > 0.0)
            ch->next_due = t0 + (floor((t - t0) / p->period + EPS) + 1.0) * p->period;
        else
            ch->next_due = t;
    }
    return 0;
}

int model_step(Instance *inst, double t, double h) {
    ModelState *s = &inst->s;
    const double *v = inst->v;
    const double t_end = grid_time(t + h);
    double truth[13], x, y;
    uint64_t fix_delivered;
    int c, i;
    char a[32], b[32], e[32];
    for (i = 0; i < 6; ++i) {
        truth[i] = v[VR_eta_true_1 + i];
        truth[6 + i] = v[VR_nu_true_1 + i];
    }
    truth[12] = v[VR_u_water_true];
    /* a new sample that finds its channel's ring full refuses the step before anything
     * changes (the dropout draw decides whether it is kept: drawn on a copy) */
    for (c = 0; c < SENS_N_CHANNELS; ++c) {
        const ChannelParams p = channel_params(inst, c);
        const SensChannel *ch = &s->ch[c];
        int arrived = 0;
        if (!p.enabled || !(t >= ch->next_due - EPS)) continue;
        while (arrived < ch->count &&
               ch->pending_t[(ch->head + arrived) % SENS_MAX_PENDING] <= t_end + EPS)
            arrived++;
        if (ch->count - arrived >= SENS_MAX_PENDING) {
            RngPcg64 peek = ch->rng;
            for (i = 0; i < 2 * N_AXES[c]; ++i) (void)rng_standard_normal(&peek);
            if (!(rng_random(&peek) < p.dropout)) {
                fmu_log_error(inst, "step at t = %s failed: NavigationSensors.%s has %d "
                              "samples in flight (%s_latency = %s with steps of %s s), the "
                              "most the native kind holds", fmt_real(a, t), CHANNEL_NAME[c],
                              SENS_MAX_PENDING, CHANNEL_NAME[c], fmt_real(b, p.latency),
                              fmt_real(e, h));
                return MODEL_ERROR;
            }
        }
    }
    if (!s->started) { /* _start: every channel and the position at the true state */
        for (c = 0; c < SENS_N_CHANNELS; ++c)
            for (i = 0; i < N_AXES[c]; ++i) s->ch[c].held[i] = truth[TRUTH_INDEX[c][i]];
        s->position[0] = truth[0];
        s->position[1] = truth[1];
        s->started = 1;
    }
    x = s->position[0];
    y = s->position[1];
    if (v[VR_dead_reckoning] != 0.0) { /* forward Euler with the values published at t */
        double vne[2];
        horizontal_velocity(s->ch[CH_ATTITUDE].held, s->ch[CH_HEADING].held[0],
                            s->ch[CH_DVL].held, vne);
        x = x + (t_end - t) * vne[0];
        y = y + (t_end - t) * vne[1];
    }
    fix_delivered = s->ch[CH_FIX].n_delivered;
    for (c = 0; c < SENS_N_CHANNELS; ++c) {
        const ChannelParams p = channel_params(inst, c);
        double tr[SENS_MAX_AXES] = {0.0, 0.0, 0.0};
        for (i = 0; i < N_AXES[c]; ++i) tr[i] = truth[TRUTH_INDEX[c][i]];
        if (advance(&p, N_AXES[c], tr, t, t_end, s->t0, &s->ch[c]) != 0) return MODEL_ERROR;
    }
    if (v[VR_dead_reckoning] == 0.0) {
        x = s->ch[CH_FIX].held[0];
        y = s->ch[CH_FIX].held[1];
    } else if (v[VR_fix_enabled] != 0.0 && s->ch[CH_FIX].n_delivered > fix_delivered) {
        x = s->ch[CH_FIX].held[0]; /* a new fix */
        y = s->ch[CH_FIX].held[1];
    }
    s->position[0] = x;
    s->position[1] = y;
    s->t = t_end;
    s->k++;
    write_outputs(inst);
    return MODEL_OK;
}
