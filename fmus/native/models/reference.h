/* Reference: the internal state of the native Reference FMU (models/reference.c).
 * Plain data: the framework copies it with memcpy for the FMU state. */
#ifndef REMUS_REFERENCE_H
#define REMUS_REFERENCE_H

#define REF_N_STEPS 4      /* step set-points offered as parameters (fmus.models.reference) */
#define REF_N_WAYPOINTS 16 /* waypoints offered as parameters */

typedef struct {
    int trajectory; /* ITEM_trajectory_<shape> */
    /* waypoints: the length of each leg, its duration (length / wp_speed) and its end
     * time, as the Python Waypoints computes them once at construction */
    int n_points;
    double leg_length[REF_N_WAYPOINTS - 1];
    double leg_T[REF_N_WAYPOINTS - 1];
    double leg_end[REF_N_WAYPOINTS - 1];
    /* the line-of-sight shapes: the active leg (los_waypoints), the integral of integral
     * LOS and the time of its last update (has_t_prev 0: no update yet, Python's None) */
    int leg;
    double y_int;
    double t_prev;
    int has_t_prev;
} ModelState;

#endif
