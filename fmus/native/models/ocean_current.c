/* OceanCurrent: constant, seeded Gauss-Markov or scheduled current in NED, the C twin of
 * plant/current.py (ConstantCurrent, GaussMarkovCurrent, ScheduledCurrent) behind
 * fmus/models/ocean_current.py. The outputs after doStep(t, h) are the current at t + h. */
#include <math.h>

#include "model.h"

#define N_ROWS 8 /* the schedule rows offered as parameters (fmus/models/ocean_current.py) */

static int model_kind(const Instance *inst) { return (int)inst->v[VR_current_model]; }

static void write_outputs(Instance *inst, double speed, double direction, double vertical) {
    inst->v[VR_current_ned_1] = speed * cos(direction);
    inst->v[VR_current_ned_2] = speed * sin(direction);
    inst->v[VR_current_ned_3] = vertical;
    inst->v[VR_current_speed] = inst->s.speed;
    inst->v[VR_current_direction] = inst->s.direction;
}

/* The schedule's (speed, direction, vertical) at t, as ScheduledCurrent._values. */
static void schedule_values(const Instance *inst, double t, double out[3]) {
    const double *v = inst->v;
    int n = (int)v[VR_schedule_count];
    int linear = (int)v[VR_interpolation] == ITEM_interpolation_linear;
    int row = n - 1, next = -1;
    if (t <= v[VR_schedule_t_1]) {
        row = 0;
    } else {
        for (int i = 0; i + 1 < n; ++i) {
            if (t < v[VR_schedule_t_1 + i + 1]) {
                row = i;
                next = i + 1;
                break;
            }
        }
    }
    double r0[3] = {v[VR_schedule_speed_1 + row], v[VR_schedule_direction_1 + row],
                    v[VR_schedule_vertical_1 + row]};
    if (next < 0 || !linear) {
        out[0] = r0[0], out[1] = r0[1], out[2] = r0[2];
        return;
    }
    double t0 = v[VR_schedule_t_1 + row], t1 = v[VR_schedule_t_1 + next];
    double r1[3] = {v[VR_schedule_speed_1 + next], v[VR_schedule_direction_1 + next],
                    v[VR_schedule_vertical_1 + next]};
    double a = (t - t0) / (t1 - t0);
    for (int j = 0; j < 3; ++j) out[j] = r0[j] + a * (r1[j] - r0[j]);
}

static int check_model(Instance *inst) {
    const double *v = inst->v;
    char a[32], b[32];
    if (model_kind(inst) == ITEM_current_model_gauss_markov) {
        static const int tc[2] = {VR_speed_time_constant, VR_direction_time_constant};
        static const char *const names[2] = {"speed_time_constant", "direction_time_constant"};
        for (int i = 0; i < 2; ++i)
            if (v[tc[i]] <= 0.0) {
                fmu_log_error(inst, "initialization failed: GaussMarkovCurrent: %s must be > 0, "
                              "got %s", names[i], fmt_real(a, v[tc[i]]));
                return MODEL_ERROR;
            }
        if (v[VR_max_speed] < v[VR_speed]) {
            fmu_log_error(inst, "initialization failed: GaussMarkovCurrent: max_speed (%s) must "
                          "be >= mean_speed (%s)", fmt_real(a, v[VR_max_speed]),
                          fmt_real(b, v[VR_speed]));
            return MODEL_ERROR;
        }
    } else if (model_kind(inst) == ITEM_current_model_schedule) {
        int n = (int)v[VR_schedule_count];
        for (int i = 1; i < n && i < N_ROWS; ++i)
            if (v[VR_schedule_t_1 + i] <= v[VR_schedule_t_1 + i - 1]) {
                fmu_log_error(inst, "initialization failed: ScheduledCurrent: rows[%d] t_start %s "
                              "must be after rows[%d] t_start %s", i,
                              fmt_real(a, v[VR_schedule_t_1 + i]), i - 1,
                              fmt_real(b, v[VR_schedule_t_1 + i - 1]));
                return MODEL_ERROR;
            }
    }
    return MODEL_OK;
}

int model_setup(Instance *inst) {
    if (check_model(inst) != MODEL_OK) return MODEL_ERROR;
    const double *v = inst->v;
    ModelState *s = &inst->s;
    double vertical = v[VR_vertical];
    s->t = inst->start_time;
    if (model_kind(inst) == ITEM_current_model_schedule) {
        double x[3];
        schedule_values(inst, inst->start_time, x);
        s->speed = x[0], s->direction = x[1];
        vertical = x[2];
    } else {
        s->speed = v[VR_speed];
        s->direction = v[VR_direction];
        if (model_kind(inst) == ITEM_current_model_gauss_markov)
        {
            const uint64_t seed = (uint64_t)v[VR_seed]; /* np.random.PCG64(seed) */
            rng_pcg64_seed(&s->rng, &seed, 1);
        }
    }
    write_outputs(inst, s->speed, s->direction, vertical);
    return MODEL_OK;
}

int model_step(Instance *inst, double t, double h) {
    const double *v = inst->v;
    ModelState *s = &inst->s;
    double t_new = grid_time(t + h);
    double vertical = v[VR_vertical];
    if (model_kind(inst) == ITEM_current_model_gauss_markov) {
        double n_speed = rng_standard_normal(&s->rng);
        double n_dir = rng_standard_normal(&s->rng);
        double a_s = exp(-h / v[VR_speed_time_constant]);
        double a_d = exp(-h / v[VR_direction_time_constant]);
        double mean = v[VR_speed], mean_dir = v[VR_direction];
        double speed = mean + a_s * (s->speed - mean) +
                       v[VR_speed_sigma] * sqrt(1.0 - a_s * a_s) * n_speed;
        /* Python's min(max(speed, 0.0), max_speed), argument order and all */
        if (0.0 > speed) speed = 0.0;
        if (v[VR_max_speed] < speed) speed = v[VR_max_speed];
        s->direction = mean_dir + a_d * (s->direction - mean_dir) +
                       v[VR_direction_sigma] * sqrt(1.0 - a_d * a_d) * n_dir;
        s->speed = speed;
    } else if (model_kind(inst) == ITEM_current_model_schedule) {
        double x[3];
        schedule_values(inst, t_new, x);
        s->speed = x[0], s->direction = x[1];
        vertical = x[2];
    }
    s->t = t_new;
    write_outputs(inst, s->speed, s->direction, vertical);
    return MODEL_OK;
}
