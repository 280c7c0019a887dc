/* What the plant FMUs (RemusPlant, RemusFossenPlant) share: the slave of
 * fmus/models/plant_base.py (PlantSlave). Both plants have the same ports (PLANT_IO and
 * PLANT_COMMON_PARAMETERS), so these functions read and write inst->v by their VR_ names.
 *
 * A plant's model_setup: plant_read_inputs, plant_initial_eta_nu (nu0_through_water),
 * build its state, plant_write_outputs. Its model_step: integrate into locals, then
 * plant_step_failed (a plant-specific failure, e.g. the Euler singularity, "plant step over
 * [t, t + h] failed: ..."), plant_check_state (non-finite state, divergence_limit), commit,
 * plant_write_outputs. Every message is the Python kind's, value for value. */
#ifndef REMUS_PLANT_COMMON_H
#define REMUS_PLANT_COMMON_H

#include <stddef.h>

#include "model.h"

/* The inputs of one communication step (PlantInputs of plant/interface.py). */
typedef struct {
    double rudder;          /* rad */
    double stern_plane;     /* rad */
    double propeller_rpm;   /* rpm */
    double tau_ext[6];      /* N, N m, body frame */
    double current_ned[3];  /* m/s, NED */
} PlantInputs;

/* What a plant reports (PlantOutputs of plant/interface.py). */
typedef struct {
    double eta[6];
    double nu[6];
    double eta_dot[6];
    double depth;
    double speed;
    double u_water;
    double rudder_actual;
    double stern_plane_actual;
    double propeller_rpm_actual;
} PlantOutputs;

/* The input ports rudder, stern_plane, propeller_rpm, tau_ext[1..6], current_ned[1..3]. */
void plant_read_inputs(const Instance *inst, PlantInputs *in);

/* Writes the output ports eta, nu, eta_dot, depth, speed, u_water and the actuators. */
void plant_write_outputs(Instance *inst, const PlantOutputs *y);

/* R(Theta), body -> NED, ZYX (plant.remus6dof.rotation, the same products in the same
 * order). R[i][j] is row i. */
void plant_rotation(double phi, double theta, double psi, double R[3][3]);

/* nu_c = [R(Theta)^T v_c; 0] (plant.remus6dof.current_body): numpy's R.T @ v_c, summed
 * 0 + R[0][i] v_c[0] + R[1][i] v_c[1] + R[2][i] v_c[2]. */
void plant_current_body(const double eta[6], const double current_ned[3], double nu_c[6]);

/* The initial pose and velocity from the parameters eta0, nu0 (PlantSlave.setup): with
 * nu0_through_water, nu0 + current_body(eta0, current_ned) (the input as set now). */
void plant_initial_eta_nu(const Instance *inst, double eta0[6], double nu0[6]);

/* Python list repr of x[0..n-1], "[1.0, -2.5e-07, nan]", into buf (size bytes; cut short with
 * "..." if it does not fit). Returns buf. */
const char *plant_fmt_list(char *buf, size_t size, const double *x, size_t n);

/* Logs the discard "step at t = <t> discarded: plant step over [<t>, <t + h>] failed: <why>"
 * (the Python kind's wording for an exception of the plant's step) and returns
 * MODEL_DISCARD. */
int plant_step_failed(Instance *inst, double t, double h, const char *why);

/* The checks PlantSlave.step makes on a step's result x (n >= 12 entries, nu in x[6..11]):
 * a non-finite entry ("plant state entry k became nan over [t, t + h]"), then a velocity
 * entry with |nu[i]| > divergence_limit ("nu[i] = ... exceeds divergence_limit = ... at
 * t = t + h", the first largest). Returns MODEL_OK, or MODEL_DISCARD after logging. */
int plant_check_state(Instance *inst, const double *x, size_t n, double t, double h);

/* The state of a plant's step as the Python kind's Remus6DOFPlant/_PaperPlant .step checks it
 * (math.isfinite(sum(x))): nonzero when the left-to-right sum of x[0..n-1] is finite. */
int plant_sum_finite(const double *x, size_t n);

#endif
