/* ComputedTorqueController (fmus/models/computed_torque.py over
 * controller.baselines.ComputedTorque): the internal state. */
#ifndef REMUS_COMPUTED_TORQUE_CONTROLLER_H
#define REMUS_COMPUTED_TORQUE_CONTROLLER_H

#include "controller_types.h"

typedef struct {
    CtrlConfig cfg;
    int set;                   /* 0-based shipped parameter set of the nominal model */
    double Kp[CTRL_MAX_CH], Kd[CTRL_MAX_CH]; /* per channel, presets resolved */
    double e_max[CTRL_MAX_CH]; /* clip of e in the Kp term; INFINITY: none */
    int has_e_max;
    double z_depth;            /* auv_6dof: the depth loop's integral (ControllerState.filt[1]) */
} ModelState;

#endif
