/* The plain-data types of the controllers' shared front end (controller_common.h), apart
 * so a model header can put them in its ModelState: model.h includes the model header
 * through model_config.h, so the model header cannot include model.h itself. */
#ifndef REMUS_CONTROLLER_TYPES_H
#define REMUS_CONTROLLER_TYPES_H

#define CTRL_MAX_CH 3

/* The controller modes (ctrl_mode_of_item maps the mode parameter's items to these). */
typedef enum { CTRL_PAPER_STEERING = 0, CTRL_PAPER_DIVING = 1, CTRL_AUV_6DOF = 2 } CtrlMode;

/* controller.guidance.DepthToPitch (ports depth_lookahead, depth_theta_max, depth_ki). */
typedef struct {
    double lookahead, theta_max, ki;
} CtrlDepthLoop;

/* controller.allocation.AllocationParams (ports alloc_<name>, same order). */
typedef struct {
    double Y_uudr, N_uudr, Z_uuds, M_uuds, X_prop_nominal, rpm_nominal, fin_limit, rpm_min,
        rpm_max, u_min;
} CtrlAlloc;

/* The configuration shared by the controllers, built by ctrl_config_setup and kept in the
 * model's ModelState (plain data). Channel arrays are indexed 0 .. n_ch-1 in channel order
 * (MODE_CHANNELS: steering (x, y) = (0, 1), diving (z, theta) = (2, 4), auv_6dof (surge,
 * pitch, heading) = (0, 4, 5)). */
typedef struct {
    int mode;                  /* CtrlMode */
    int n_ch;                  /* 2 or 3 */
    int ch[CTRL_MAX_CH];       /* 0-based eta / tau slot of each channel */
    int water;                 /* surge_speed = water (auv_6dof): u = the input u_water */
    int freeze;                /* freeze_when_saturated (1 for controllers without the port) */
    int has_tau_max;           /* some tau_max entry of a channel is nonzero */
    double tau_max[CTRL_MAX_CH]; /* per channel; DBL_MAX where the port is 0 */
    CtrlDepthLoop depth;
    CtrlAlloc alloc;
} CtrlConfig;

/* The input ports, as pointers into inst->v (6 doubles each) and the two scalars. */
typedef struct {
    const double *eta, *eta_dot, *nu, *eta_d, *eta_d_dot, *eta_d_ddot;
    double u_d, u_water;
} CtrlInputs;

/* controller.api.ChannelSignals: the per-channel errors of the mode front end. */
typedef struct {
    double e[CTRL_MAX_CH];   /* eta_d - eta (auv_6dof: u_d - u, theta_d - theta, wrap) */
    double de[CTRL_MAX_CH];  /* its derivative (surge: 0) */
    double x_d[CTRL_MAX_CH], x_d_dot[CTRL_MAX_CH], x_d_ddot[CTRL_MAX_CH];
    int first_order[CTRL_MAX_CH]; /* auv_6dof surge: s = e */
    double theta_d, theta_d_dot; /* depth outer loop (auv_6dof, else 0) */
    double e_z;              /* z_d - z (auv_6dof) */
    int theta_clipped;       /* theta_d at +/-theta_max: the depth integral is held */
    double u;                /* surge speed of the surge error and the allocation (auv_6dof) */
} CtrlSignals;

/* controller.api.ControllerOutputs: the output ports. */
typedef struct {
    double tau[6], s[6], f_hat[6];
    double rudder, stern_plane, propeller_rpm, W_norm, theta_d;
} CtrlOutputs;

#endif
