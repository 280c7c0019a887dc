/* Reference: the paper's set-points and trajectories, and line-of-sight guidance.
 *
 * The native twin of fmus/models/reference.py over controller/reference.py and
 * controller/guidance.py (the specification; read them for the why of each shape). Every
 * expression below keeps the Python's floating-point operation order, so both kinds give
 * the same floats:
 * - numpy's scalar sin, cos, arctan, arctan2 and hypot are libm's (glibc on Linux; found
 *   bit for bit on x86-64 with AVX2, where numpy has no float64 SIMD loops for them);
 * - Python's x ** y is libm's pow, which is not always x * x for y = 2 (glibc's pow
 *   rounds about 1 square in 1000 the other way), so py_pow keeps the compiler from
 *   folding it;
 * - np.linalg.norm of 3 entries (a vector or the rows of a 3-column array) is
 *   sqrt((x0 x0 + x1 x1) + x2 x2);
 * - Python's float % and numpy's are fmod with the sign of the divisor (py_mod);
 * - no a * b + c may be contracted into a fused multiply-add. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(_MSC_VER)
#pragma fp_contract(off)
#endif

#define PI 3.141592653589793 /* math.pi, np.pi */
#define AUTO (-1.0)          /* u_d_set: the shape's default speed */
#define LOS_U_D 1.5          /* the line-of-sight shapes' default speed */

typedef struct {
    double p[6], v[6], a[6], u;
} Ref;

/* Why an evaluation failed: logged by the caller, at fmi2Error in model_setup (the Python
 * kind's "initialization failed: ...") and at fmi2Discard in model_step (its "step ...
 * failed: ..."). */
typedef struct {
    char text[400];
} Problem;

static int fail(Problem *pb, const char *fmt, ...)
#if defined(__GNUC__) || defined(__clang__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static int fail(Problem *pb, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(pb->text, sizeof pb->text, fmt, ap);
    va_end(ap);
    return 1;
}

/* value references of the interleaved step parameters (step_time[k], step<k>_eta_d) */
static const int STEP_TIME_VR[REF_N_STEPS] = {VR_step_time_1, VR_step_time_2, VR_step_time_3,
                                              VR_step_time_4};
static const int STEP_ETA_VR[REF_N_STEPS] = {VR_step1_eta_d_1, VR_step2_eta_d_1,
                                             VR_step3_eta_d_1, VR_step4_eta_d_1};

/* Python's x ** y on floats: libm's pow (the exponent read from a volatile so no compiler
 * replaces pow(x, 2.0) by x * x). */
static double py_pow(double x, double y)
{
    volatile double e = y;
    return pow(x, e);
}

/* Python's (and numpy's) a % b for floats: the remainder with the sign of b. */
static double py_mod(double a, double b)
{
    double mod = fmod(a, b);
    if (mod != 0.0) {
        if ((b < 0.0) != (mod < 0.0)) {
            mod += b;
        }
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

/* guidance.wrap_angle: to [-pi, pi). */
static double wrap_angle(double a)
{
    return py_mod(a + PI, 2.0 * PI) - PI;
}

/* reference._quintic: 10 s^3 - 15 s^4 + 6 s^5 on [0, 1] and its first two derivatives. */
static void quintic(double sig, double *q, double *dq, double *ddq)
{
    if (0.0 > sig) { /* max(sig, 0.0), min(.., 1.0): the first argument kept on ties, NaN */
        sig = 0.0;
    }
    if (1.0 < sig) {
        sig = 1.0;
    }
    *q = py_pow(sig, 3.0) * (10.0 - 15.0 * sig + 6.0 * py_pow(sig, 2.0));
    *dq = 30.0 * py_pow(sig, 2.0) * py_pow(1.0 - sig, 2.0);
    *ddq = 60.0 * sig * (1.0 - sig) * (1.0 - 2.0 * sig);
}

/* np.linalg.norm of 3 entries */
static double norm3(double x0, double x1, double x2)
{
    return sqrt(x0 * x0 + x1 * x1 + x2 * x2);
}

static int item(const Instance *inst, int vr)
{
    return (int)inst->v[vr];
}

/* u_d_set: 1 and *u if given, 0 for AUTO (Python's None) */
static int speed_given(const Instance *inst, double *u)
{
    *u = inst->v[VR_u_d_set];
    return inst->v[VR_u_d_set] != AUTO;
}

/* ------------------------------------------------------------------ circle, helix */
static void circle(const Instance *inst, double t, Ref *r)
{
    const double *v = inst->v;
    const int helix = inst->s.trajectory == ITEM_trajectory_helix;
    const double R = v[VR_radius], w = v[VR_omega];
    const double climb = helix ? v[VR_climb_rate] : 0.0;
    const double a = w * t + v[VR_phase];
    const double c = cos(a), s = sin(a);
    double psi = 0.0, u;
    if (w != 0) {
        const double sgn = w > 0 ? 1.0 : -1.0;
        psi = wrap_angle(a + sgn * PI / 2);
    }
    r->p[0] = v[VR_centre_1] + R * c;
    r->p[1] = v[VR_centre_2] + R * s;
    r->p[2] = v[VR_z_d] + climb * t;
    r->p[5] = psi;
    r->v[0] = -R * w * s;
    r->v[1] = R * w * c;
    r->v[2] = climb;
    r->v[5] = w;
    r->a[0] = -R * w * w * c;
    r->a[1] = -R * w * w * s;
    r->u = speed_given(inst, &u) ? u : fabs(R * w);
}

/* u or 0.0 (constant, step): Python's `u or 0.0` (None and -0.0 give 0.0) */
static double speed_or_zero(const Instance *inst)
{
    double u;
    return (speed_given(inst, &u) && u != 0.0) ? u : 0.0;
}

/* ------------------------------------------------------------------ constant, step */
static void constant(const Instance *inst, Ref *r)
{
    int i;
    for (i = 0; i < 6; i++) {
        r->p[i] = inst->v[VR_const_eta_d_1 + i];
    }
    r->u = speed_or_zero(inst);
}

static void step_shape(const Instance *inst, double t, Ref *r)
{
    const double *v = inst->v;
    const int n = item(inst, VR_step_count); /* 1..REF_N_STEPS, checked at setup */
    const double rise = v[VR_rise_time];
    int i, k;
    for (i = 0; i < 6; i++) {
        r->p[i] = v[STEP_ETA_VR[0] + i];
    }
    for (k = 1; k < n && k < REF_N_STEPS; k++) {
        const double *prev = &v[STEP_ETA_VR[k - 1]], *cur = &v[STEP_ETA_VR[k]];
        if (rise == 0) {
            if (t >= v[STEP_TIME_VR[k]]) {
                for (i = 0; i < 6; i++) {
                    r->p[i] = r->p[i] + (cur[i] - prev[i]);
                }
            }
        } else {
            double q, dq, ddq;
            quintic((t - v[STEP_TIME_VR[k]]) / rise, &q, &dq, &ddq);
            for (i = 0; i < 6; i++) {
                const double jump = cur[i] - prev[i];
                r->p[i] += jump * q;
                r->v[i] += jump * dq / rise;
                r->a[i] += jump * ddq / py_pow(rise, 2.0);
            }
        }
    }
    r->u = speed_or_zero(inst);
}

/* ------------------------------------------------------------------ waypoints */
static double wp(const Instance *inst, int axis, int k)
{
    static const int BASE[3] = {VR_wp_x_1, VR_wp_y_1, VR_wp_z_1};
    return inst->v[BASE[axis] + k];
}

static void waypoints(const Instance *inst, double t, Ref *r)
{
    const ModelState *s = &inst->s;
    const int legs = s->n_points - 1;
    int k = 0, i;
    double u;
    while (k < legs && s->leg_end[k] <= t) { /* np.searchsorted(ends, t, side="right") */
        k++;
    }
    if (k >= legs) {
        for (i = 0; i < 3; i++) {
            r->p[i] = wp(inst, i, s->n_points - 1);
        }
        r->u = 0.0;
    } else {
        const double T = s->leg_T[k];
        const double start = s->leg_end[k] - T;
        double q, dq, ddq, d[3];
        quintic((t - start) / T, &q, &dq, &ddq);
        for (i = 0; i < 3; i++) {
            d[i] = wp(inst, i, k + 1) - wp(inst, i, k);
            r->p[i] = wp(inst, i, k) + d[i] * q;
            r->v[i] = d[i] * dq / T;
            r->a[i] = d[i] * ddq / py_pow(T, 2.0);
        }
        if (hypot(d[0], d[1]) > 0) {
            r->p[5] = atan2(d[1], d[0]);
        }
        r->u = norm3(r->v[0], r->v[1], r->v[2]);
    }
    if (speed_given(inst, &u)) {
        r->u = u;
    }
}

/* ------------------------------------------------------------------ line of sight */
typedef struct {
    int k;
    double y_int, t_prev;
    int has_t_prev;
} LosState;

/* guidance.ilos_integrate: explicit Euler of y_int from t_prev to t; 1 (a problem) if
 * the time went back */
static int ilos_integrate(const Instance *inst, const char *who, const LosState *st, double t,
                          double y_e, double *y_int, Problem *pb)
{
    const double L = inst->v[VR_lookahead], sigma = inst->v[VR_los_integral_gain];
    const double zone = inst->v[VR_los_integral_zone];
    double dt, w;
    *y_int = st->y_int;
    if (sigma == 0 || !st->has_t_prev) {
        return 0;
    }
    dt = t - st->t_prev;
    if (!(dt >= 0)) {
        char b1[32], b2[32];
        return fail(pb, "%s: time went back from t_prev = %s to t = %s", who,
                    fmt_real(b1, st->t_prev), fmt_real(b2, t));
    }
    if (zone > 0 && fabs(y_e) > zone) {
        return 0;
    }
    w = y_e + sigma * st->y_int;
    *y_int = st->y_int + dt * L * y_e / (L * L + w * w);
    return 0;
}

/* guidance.ilos_heading (sigma = 0: los_heading, the same operations as plain LOS) */
static double ilos_heading(const Instance *inst, double alpha, double y_e, double y_int)
{
    const double L = inst->v[VR_lookahead], sigma = inst->v[VR_los_integral_gain];
    if (sigma == 0) {
        return wrap_angle(alpha - atan(y_e / L));
    }
    return wrap_angle(alpha - atan((y_e + sigma * y_int) / L));
}

/* CircleLos.step */
static int circle_los(const Instance *inst, LosState *st, double t, double x, double y,
                      double *psi, Problem *pb)
{
    const double *v = inst->v;
    const double cx = v[VR_centre_1], cy = v[VR_centre_2];
    const double dir = (double)item(inst, VR_direction);
    const double phi = atan2(y - cy, x - cx);
    const double rho = hypot(x - cx, y - cy);
    const double alpha = phi + dir * PI / 2;
    const double y_e = dir * (v[VR_radius] - rho);
    double y_int;
    if (ilos_integrate(inst, "CircleLos", st, t, y_e, &y_int, pb)) {
        return 1;
    }
    st->y_int = y_int;
    st->t_prev = t;
    st->has_t_prev = 1;
    *psi = ilos_heading(inst, alpha, y_e, y_int);
    return 0;
}

typedef struct {
    double x0, y0, x1, y1;
} Line;

/* LineLos construction: 1 (a problem) if p0 and p1 coincide (the lookahead, gain and
 * zone were checked at setup) */
static int line_check(const Line *ln, Problem *pb)
{
    if (hypot(ln->x1 - ln->x0, ln->y1 - ln->y0) == 0) {
        char b1[32], b2[32];
        return fail(pb, "LineLos: p0 and p1 coincide ((%s, %s))", fmt_real(b1, ln->x0),
                    fmt_real(b2, ln->y0));
    }
    return 0;
}

/* LineLos.errors: alpha_p, along-track, cross-track */
static void line_errors(const Line *ln, double x, double y, double *a, double *along,
                        double *y_e)
{
    const double dx = x - ln->x0, dy = y - ln->y0;
    *a = atan2(ln->y1 - ln->y0, ln->x1 - ln->x0);
    *along = dx * cos(*a) + dy * sin(*a);
    *y_e = -dx * sin(*a) + dy * cos(*a);
}

/* LineLos.step */
static int line_los(const Instance *inst, const Line *ln, LosState *st, double t, double x,
                    double y, double *psi, Problem *pb)
{
    double a, along, y_e, y_int;
    line_errors(ln, x, y, &a, &along, &y_e);
    if (ilos_integrate(inst, "LineLos", st, t, y_e, &y_int, pb)) {
        return 1;
    }
    st->y_int = y_int;
    st->t_prev = t;
    st->has_t_prev = 1;
    *psi = ilos_heading(inst, a, y_e, y_int);
    return 0;
}

static Line leg_line(const Instance *inst, int k)
{
    Line ln;
    ln.x0 = wp(inst, 0, k);
    ln.y0 = wp(inst, 1, k);
    ln.x1 = wp(inst, 0, k + 1);
    ln.y1 = wp(inst, 1, k + 1);
    return ln;
}

/* WaypointLos.step: advance the leg if due (within accept_radius of its end or past it),
 * then LOS on the active leg; its integral restarts at 0 on a switch. */
static int waypoint_los(const Instance *inst, LosState *st, double t, double x, double y,
                        double *psi, Problem *pb)
{
    const int n = inst->s.n_points;
    const double accept = inst->v[VR_accept_radius];
    int k = st->k;
    Line ln;
    while (k < n - 2 && k >= 0) {
        double a, along, y_e, length;
        ln = leg_line(inst, k);
        if (line_check(&ln, pb)) {
            return 1;
        }
        line_errors(&ln, x, y, &a, &along, &y_e);
        length = hypot(ln.x1 - ln.x0, ln.y1 - ln.y0);
        if (hypot(x - ln.x1, y - ln.y1) < accept || along > length) {
            k++;
        } else {
            break;
        }
    }
    if (k < 0 || k > n - 2) { /* not reachable: the leg index lives in 0 .. n - 2 */
        return fail(pb, "los_waypoints: leg %d outside 0..%d", k, n - 2);
    }
    ln = leg_line(inst, k);
    if (line_check(&ln, pb)) {
        return 1;
    }
    if (k != st->k) {
        double a, along, y_e;
        line_errors(&ln, x, y, &a, &along, &y_e);
        st->k = k;
        st->y_int = 0.0;
        st->t_prev = t;
        st->has_t_prev = 1;
        *psi = ilos_heading(inst, a, y_e, 0.0);
        return 0;
    }
    return line_los(inst, &ln, st, t, x, y, psi, pb);
}

/* DepthProfile.evaluate (los_helix) */
static void depth_profile(const Instance *inst, double t, double *z, double *zd, double *zdd)
{
    const double *v = inst->v;
    const double z0 = v[VR_z_d], dz = v[VR_z_end] - v[VR_z_d];
    const double T = 1.875 * fabs(v[VR_z_end] - z0) / v[VR_climb_rate];
    double q, dq, ddq;
    if (T == 0) {
        *z = z0;
        *zd = 0.0;
        *zdd = 0.0;
        return;
    }
    quintic((t - v[VR_descent_start]) / T, &q, &dq, &ddq);
    *z = z0 + dz * q;
    *zd = dz * dq / T;
    *zdd = dz * ddq / (T * T);
}

/* The line-of-sight shapes: psi_d from guidance on the measured eta (held over the step) */
static int los_shape(const Instance *inst, LosState *st, double t, Ref *r, Problem *pb)
{
    const double *v = inst->v;
    const int shape = inst->s.trajectory;
    const double x = v[VR_eta_1], y = v[VR_eta_2];
    double psi, u;
    int rc;
    if (shape == ITEM_trajectory_los_line) {
        const Line ln = leg_line(inst, 0);
        rc = line_los(inst, &ln, st, t, x, y, &psi, pb);
    } else if (shape == ITEM_trajectory_los_waypoints) {
        rc = waypoint_los(inst, st, t, x, y, &psi, pb);
    } else {
        rc = circle_los(inst, st, t, x, y, &psi, pb);
    }
    if (rc) {
        return rc;
    }
    r->u = speed_given(inst, &u) ? u : LOS_U_D;
    r->p[2] = v[VR_z_d];
    r->p[5] = psi;
    if (shape == ITEM_trajectory_los_circle || shape == ITEM_trajectory_los_helix) {
        r->v[5] = (double)item(inst, VR_direction) * r->u / v[VR_radius];
    }
    if (shape == ITEM_trajectory_los_helix) {
        depth_profile(inst, t, &r->p[2], &r->v[2], &r->a[2]);
    }
    return 0;
}

/* ------------------------------------------------------------------ evaluation */
static int is_los(int shape)
{
    return shape == ITEM_trajectory_los_circle || shape == ITEM_trajectory_los_line
        || shape == ITEM_trajectory_los_waypoints || shape == ITEM_trajectory_los_helix;
}

/* 1 (after writing why into *pb) if one of the 6 entries of x is not finite: the check of
 * controller.api.Reference */
static int finite6(const double *x, const char *name, Problem *pb)
{
    char b[6][32];
    int i;
    for (i = 0; i < 6; i++) {
        if (!isfinite(x[i])) {
            for (i = 0; i < 6; i++) {
                fmt_real(b[i], x[i]);
            }
            return fail(pb, "Reference.%s has a non-finite entry: [%s, %s, %s, %s, %s, %s]",
                        name, b[0], b[1], b[2], b[3], b[4], b[5]);
        }
    }
    return 0;
}

/* The reference at t (the Python Reference.write): into *r and *st (the new state);
 * 1 (after writing why into *pb) if it cannot be evaluated or is not finite. */
static int evaluate(const Instance *inst, double t, LosState *st, Ref *r, Problem *pb)
{
    const int shape = inst->s.trajectory;
    char b[32];
    memset(r, 0, sizeof *r);
    if (shape == ITEM_trajectory_circle || shape == ITEM_trajectory_helix) {
        circle(inst, t, r);
    } else if (shape == ITEM_trajectory_constant) {
        constant(inst, r);
    } else if (shape == ITEM_trajectory_step) {
        step_shape(inst, t, r);
    } else if (shape == ITEM_trajectory_waypoints) {
        waypoints(inst, t, r);
    } else if (is_los(shape)) {
        if (los_shape(inst, st, t, r, pb)) {
            return 1;
        }
    } else {
        return fail(pb, "parameter trajectory = %d is not supported by this FMU version",
                    shape);
    }
    if (finite6(r->p, "eta_d", pb) || finite6(r->v, "eta_d_dot", pb)
        || finite6(r->a, "eta_d_ddot", pb)) {
        return 1;
    }
    if (!isfinite(r->u)) {
        return fail(pb, "reference became non-finite at t = %s", fmt_real(b, t));
    }
    return 0;
}

static void write_outputs(Instance *inst, const Ref *r)
{
    int i;
    for (i = 0; i < 6; i++) {
        inst->v[VR_eta_d_1 + i] = r->p[i];
        inst->v[VR_eta_d_dot_1 + i] = r->v[i];
        inst->v[VR_eta_d_ddot_1 + i] = r->a[i];
    }
    inst->v[VR_u_d] = r->u;
}

static LosState los_state(const ModelState *s)
{
    LosState st;
    st.k = s->leg;
    st.y_int = s->y_int;
    st.t_prev = s->t_prev;
    st.has_t_prev = s->has_t_prev;
    return st;
}

static void commit(ModelState *s, const LosState *st)
{
    s->leg = st->k;
    s->y_int = st->y_int;
    s->t_prev = st->t_prev;
    s->has_t_prev = st->has_t_prev;
}

/* ------------------------------------------------------------------ parameter checks */
static int positive(Instance *inst, const char *name, double x)
{
    char b[32];
    if (x > 0) {
        return 1;
    }
    fmu_log_error(inst, "%s must be a positive number, got %s", name, fmt_real(b, x));
    return 0;
}

/* what the Python trajectory constructors refuse (Reference.make_trajectory's order) */
static int check_shape(Instance *inst)
{
    const double *v = inst->v;
    const int shape = inst->s.trajectory;
    char b[32];
    double u;
    if (speed_given(inst, &u) && u < 0) {
        fmu_log_error(inst, "parameter u_d_set = %s is negative", fmt_real(b, u));
        return 0;
    }
    if (shape == ITEM_trajectory_circle || shape == ITEM_trajectory_helix) {
        if (!(v[VR_radius] > 0)) {
            fmu_log_error(inst, "Circle.radius must be positive, got %s",
                          fmt_real(b, v[VR_radius]));
            return 0;
        }
    } else if (shape == ITEM_trajectory_step) {
        const int n = item(inst, VR_step_count);
        int k, ok = 1;
        for (k = 1; k < n && k < REF_N_STEPS; k++) {
            if (v[STEP_TIME_VR[k]] <= v[STEP_TIME_VR[k - 1]]) {
                ok = 0;
            }
        }
        if (!ok) {
            char text[REF_N_STEPS * 34 + 4];
            size_t len = 0;
            text[0] = '\0';
            for (k = 0; k < n && k < REF_N_STEPS; k++) {
                int m = snprintf(text + len, sizeof text - len, "%s%s", k ? ", " : "(",
                                 fmt_real(b, v[STEP_TIME_VR[k]]));
                if (m < 0 || (size_t)m >= sizeof text - len) {
                    break;
                }
                len += (size_t)m;
            }
            fmu_log_error(inst, "Step.times must increase, got %s)", text);
            return 0;
        }
    } else if (shape == ITEM_trajectory_waypoints) {
        int k;
        if (!(v[VR_wp_speed] > 0)) {
            fmu_log_error(inst, "Waypoints.speed must be positive, got %s",
                          fmt_real(b, v[VR_wp_speed]));
            return 0;
        }
        for (k = 0; k + 1 < inst->s.n_points && k < REF_N_WAYPOINTS - 1; k++) {
            if (inst->s.leg_length[k] == 0) {
                fmu_log_error(inst, "Waypoints: two consecutive points coincide; give "
                                    "durations");
                return 0;
            }
        }
    } else if (shape == ITEM_trajectory_los_circle || shape == ITEM_trajectory_los_helix) {
        const int dir = item(inst, VR_direction);
        if (!positive(inst, "CircleLos.radius", v[VR_radius])
            || !positive(inst, "CircleLos.lookahead", v[VR_lookahead])) {
            return 0;
        }
        if (dir != 1 && dir != -1) {
            fmu_log_error(inst, "CircleLos.direction must be +1 or -1, got %d", dir);
            return 0;
        }
        if (shape == ITEM_trajectory_los_helix && !(v[VR_climb_rate] > 0)) {
            fmu_log_error(inst, "parameter climb_rate = %s must be positive for trajectory "
                                "'los_helix' (the peak depth rate, up or down)",
                          fmt_real(b, v[VR_climb_rate]));
            return 0;
        }
    } else if (shape == ITEM_trajectory_los_line) {
        const Line ln = leg_line(inst, 0);
        Problem pb;
        if (!positive(inst, "LineLos.lookahead", v[VR_lookahead])) {
            return 0;
        }
        if (line_check(&ln, &pb)) {
            fmu_log_error(inst, "%s", pb.text);
            return 0;
        }
    } else if (shape == ITEM_trajectory_los_waypoints) {
        if (!positive(inst, "WaypointLos.lookahead", v[VR_lookahead])
            || !positive(inst, "WaypointLos.accept_radius", v[VR_accept_radius])) {
            return 0;
        }
    }
    return 1;
}

/* ------------------------------------------------------------------ the model */
int model_setup(Instance *inst)
{
    ModelState *s = &inst->s;
    LosState st;
    Ref r;
    Problem pb;
    int k;
    memset(s, 0, sizeof *s);
    s->trajectory = item(inst, VR_trajectory);
    s->n_points = item(inst, VR_wp_count); /* 2..REF_N_WAYPOINTS (the port's min and max) */
    if (s->n_points < 2 || s->n_points > REF_N_WAYPOINTS) {
        fmu_log_error(inst, "parameter wp_count = %d is outside 2..%d", s->n_points,
                      REF_N_WAYPOINTS);
        return MODEL_ERROR;
    }
    if (s->trajectory == ITEM_trajectory_waypoints) {
        /* Waypoints: T = |P[k+1] - P[k]| / speed, ends = t0 + cumsum(T) */
        double sum = 0.0;
        for (k = 0; k + 1 < s->n_points; k++) {
            const double L = norm3(wp(inst, 0, k + 1) - wp(inst, 0, k),
                                   wp(inst, 1, k + 1) - wp(inst, 1, k),
                                   wp(inst, 2, k + 1) - wp(inst, 2, k));
            s->leg_length[k] = L;
            s->leg_T[k] = L / inst->v[VR_wp_speed];
            sum = k ? sum + s->leg_T[k] : s->leg_T[k];
            s->leg_end[k] = inst->start_time + sum;
        }
    }
    if (!check_shape(inst)) {
        return MODEL_ERROR;
    }
    st = los_state(s);
    if (evaluate(inst, inst->start_time, &st, &r, &pb)) {
        fmu_log_error(inst, "%s", pb.text);
        return MODEL_ERROR;
    }
    commit(s, &st);
    write_outputs(inst, &r);
    return MODEL_OK;
}

int model_step(Instance *inst, double t, double h)
{
    const double t1 = grid_time(t + h);
    LosState st = los_state(&inst->s);
    Ref r;
    Problem pb;
    if (evaluate(inst, t1, &st, &r, &pb)) {
        fmu_log_discard(inst, "%s", pb.text);
        return MODEL_DISCARD;
    }
    commit(&inst->s, &st);
    write_outputs(inst, &r);
    return MODEL_OK;
}
