/* RbfSmcController, native kind: the model's whole internal state (see rbf_smc_controller.c).
 * Python specification: fmus/models/rbf_smc.py over controller/rbf_smc.py. */
#ifndef REMUS_RBF_SMC_CONTROLLER_H
#define REMUS_RBF_SMC_CONTROLLER_H

#include "controller_types.h"

/* Channels per mode: paper_steering 2, paper_diving 2, auv_6dof 3. */
#define RBF_MAX_CHANNELS CTRL_MAX_CH
/* Hidden nodes per channel network: the largest n_nodes the port table admits (max 1000). */
#define RBF_MAX_NODES 1000
/* Network inputs per channel: rbf_input "e_de" 2, "full" 5. */
#define RBF_MAX_INPUTS 5

typedef struct {
    /* configuration, built by model_setup from the parameters */
    CtrlConfig cfg;                    /* mode, channels, tau_max, allocation, depth loop */
    int n_nodes;                       /* m, nodes per channel network */
    int full_input;                    /* rbf_input "full": 5 inputs divided by scale */
    double scale[RBF_MAX_INPUTS];      /* divisors of the "full" inputs */
    double centre[RBF_MAX_NODES];      /* every row of the centre matrix is this row */
    double den;                        /* 2 b^2 (one width b for every node) */
    double Lambda[RBF_MAX_CHANNELS];
    double Kv[RBF_MAX_CHANNELS];
    double robust_gain[RBF_MAX_CHANNELS]; /* eps_N + b_d */
    double Gamma[RBF_MAX_CHANNELS];
    int has_e_max;                     /* e is clipped inside s (the Python's e_max not None) */
    double e_max[RBF_MAX_CHANNELS];    /* INFINITY: no clip on that channel */
    int robust;                        /* ROBUST_* of the .c file */
    double phi;
    int leakage;                       /* LEAKAGE_* of the .c file */
    double sigma;
    double W_max;                      /* projection bound; 0: none */
    /* state: the weights, row k (channel k) at W[k * n_nodes], rows contiguous as the
     * Python's (n_ch, m) array, and the depth loop's integral of z_d - z (auv_6dof,
     * ControllerState.filt[1]) */
    double W[RBF_MAX_CHANNELS * RBF_MAX_NODES];
    double z_depth;
} ModelState;

#endif
