/* What the controller FMUs share (PidController, ComputedTorqueController, RbfSmcController):
 * the twin of the mode front end of controller/api.py (channels, errors, surge speed ground or
 * water, the depth outer loop, saturation, the outputs), controller/allocation.py,
 * controller/guidance.py (DepthToPitch, wrap_angle) and the per-DOF parameter and preset
 * handling of fmus/models/controller_base.py.
 *
 * Every function mirrors the floating-point operations of its Python counterpart in the same
 * order, so the native kind's numbers equal the python kind's bit for bit where libm agrees.
 *
 * The three controllers have the same input and output ports (CONTROLLER_IO), so
 * ctrl_read_inputs and ctrl_write_outputs use the VR_ names of model_config.h directly; the
 * parameters differ between the controllers and are read by each model file. */
#ifndef REMUS_CONTROLLER_COMMON_H
#define REMUS_CONTROLLER_COMMON_H

#include "controller_types.h"
#include "model.h"

/* ---- numpy / Python scalar semantics ---------------------------------------------------- */
/* np.clip(x, lo, hi) for lo <= hi (NaN propagates, a tie keeps x). */
double ctrl_clip(double x, double lo, double hi);
/* np.maximum / np.minimum of two float64 (NaN propagates). */
double ctrl_maximum(double a, double b);
double ctrl_minimum(double a, double b);
/* np.sign (0 for +/-0, NaN for NaN). */
double ctrl_sign(double x);
/* Python's max(a, b) of two floats: a unless b > a. */
double ctrl_pymax(double a, double b);
/* Python's / numpy's float a % b (the sign of b). */
double ctrl_pymod(double a, double b);
/* controller.guidance.wrap_angle: (a + pi) % (2 pi) - pi, in [-pi, pi). */
double ctrl_wrap_angle(double a);
/* 1 if every x[0..n-1] is finite. */
int ctrl_all_finite(const double *x, int n);

/* ---- parameters (fmus/models/controller_base.py) ---------------------------------------- */
/* CtrlMode of the value of the mode parameter (ITEM_mode_<name> of model_config.h; the
 * framework has checked it is an item). */
CtrlMode ctrl_mode_of_item(int item);
/* Fill cfg->mode, n_ch, ch from the mode. */
void ctrl_channels(CtrlConfig *cfg, CtrlMode mode);
/* per_dof: the per-channel values of a per-DOF parameter vector v6 (= &inst->v[VR_<name>_1]);
 * an entry equal to sentinel takes preset[k] (the channel's preset), any other negative entry
 * is refused: "parameter <name>[i] = x is negative (use -1.0 for the mode preset)". Only the
 * mode's channels are read. Returns MODEL_OK or MODEL_ERROR (logged). */
int ctrl_per_dof(Instance *inst, const CtrlConfig *cfg, const double *v6, const char *name,
                 const double *preset, double sentinel, double out[CTRL_MAX_CH]);
/* ControllerSlave.e_max: per channel from e_max[1..6] (v6): -1 the preset (preset NULL: no
 * clip), 0 no clip (INFINITY), other negatives refused. *has = 0 when no channel clips and
 * there is no preset (the Python's e_max None: no clip at all). */
int ctrl_e_max(Instance *inst, const CtrlConfig *cfg, const double *v6, const double *preset,
               double out[CTRL_MAX_CH], int *has);
/* The checks of AllocationParams.__post_init__ and DepthToPitch.__post_init__, with their
 * messages (run in every mode: the Python kind builds both in every mode). */
int ctrl_check_alloc(Instance *inst, const CtrlAlloc *a);
int ctrl_check_depth(Instance *inst, const CtrlDepthLoop *d);
/* tau_max of the mode's channels from tau_max[1..6] (v6): has_tau_max and the DBL_MAX stand-in. */
void ctrl_tau_max(CtrlConfig *cfg, const double *v6);

/* The parameters every controller has, from inst->v: the channels of the mode parameter, tau_max,
 * alloc_*, depth_* (checked, in that order: AllocationParams, then DepthToPitch, as
 * ControllerSlave.common_options builds them), surge_speed; freeze is the value of
 * freeze_when_saturated (1 for a controller without the port). Returns MODEL_OK or
 * MODEL_ERROR (logged). */
int ctrl_config_setup(Instance *inst, CtrlConfig *cfg, int freeze);

/* ---- allocation (controller/allocation.py) ---------------------------------------------- */
double ctrl_thrust(const CtrlAlloc *a, double rpm);
/* AllocationParams.limits(u): (X, M, N) reachable at surge speed u. */
void ctrl_alloc_limits(const CtrlAlloc *a, double u, double lo[3], double hi[3]);
/* allocate(a, X, M, N, u): rudder, stern plane, propeller rpm (clipped). */
void ctrl_allocate(const CtrlAlloc *a, double X, double M, double N, double u, double *rudder,
                   double *stern_plane, double *rpm);

/* ---- depth outer loop (DepthToPitch.pitch_command) -------------------------------------- */
void ctrl_pitch_command(const CtrlDepthLoop *d, double z_d, double z_d_dot, double z,
                        double z_dot, double z_int, double *theta_d, double *theta_d_dot,
                        int *clipped);

/* ---- the front end (controller/api.py) -------------------------------------------------- */
void ctrl_read_inputs(const Instance *inst, CtrlInputs *in);
/* channel_signals(mode, channels, meas, ref, depth_loop, filt, surge_speed); z_int = filt[1]
 * (the depth integral, auv_6dof). */
void ctrl_signals(const CtrlConfig *cfg, const CtrlInputs *in, double z_int, CtrlSignals *sig);
/* The output limits per channel: -tau_max / tau_max and, in auv_6dof, np.maximum/np.minimum
 * with what the actuators reach at sig->u. Returns 0 when there is no limit at all (paper
 * modes without tau_max: saturate leaves tau alone). */
int ctrl_limits(const CtrlConfig *cfg, double u, double lo[CTRL_MAX_CH], double hi[CTRL_MAX_CH]);
/* saturate: tau_ch clipped in place to [lo, hi] (np.minimum(np.maximum(x, lo), hi));
 * clipped[k] = (new != old). With has_limits 0 nothing changes and clipped is all 0. */
void ctrl_saturate(int n_ch, double tau_ch[CTRL_MAX_CH], int has_limits,
                   const double lo[CTRL_MAX_CH], const double hi[CTRL_MAX_CH],
                   int clipped[CTRL_MAX_CH]);
/* advance_filters: the depth integral after the step (auv_6dof and not clipped: + h e_z). */
double ctrl_advance_depth_integral(const CtrlConfig *cfg, double z_int, const CtrlSignals *sig,
                                   double h);
/* assemble_outputs: scatter the channels into the 6-slots and, in auv_6dof, allocate tau[0],
 * tau[4], tau[5] at sig->u. */
void ctrl_assemble(const CtrlConfig *cfg, const double tau_ch[CTRL_MAX_CH],
                   const double s_ch[CTRL_MAX_CH], const double f_ch[CTRL_MAX_CH], double W_norm,
                   const CtrlSignals *sig, CtrlOutputs *out);
void ctrl_write_outputs(Instance *inst, const CtrlOutputs *out);

#endif
