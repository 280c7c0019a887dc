/* PidController (fmus/models/pid.py over controller.baselines.Pid): the internal state. */
#ifndef REMUS_PID_CONTROLLER_H
#define REMUS_PID_CONTROLLER_H

#include "controller_types.h"

typedef struct {
    CtrlConfig cfg;
    double Kp[CTRL_MAX_CH], Ki[CTRL_MAX_CH], Kd[CTRL_MAX_CH]; /* per channel, presets resolved */
    double e_max[CTRL_MAX_CH];  /* clip of e in the P and I terms; INFINITY: none */
    int has_e_max;
    double z[CTRL_MAX_CH];      /* the integrators of e (ControllerState.z) */
    double z_depth;             /* auv_6dof: the depth loop's integral (ControllerState.filt[1]) */
} ModelState;

#endif
