/* RbfSmcController, native kind: the model's whole internal state (see rbf_smc_controller.c).
 * Python specification: fmus/models/rbf_smc.py over controller/rbf_smc.py. */
#ifndef REMUS_RBF_SMC_CONTROLLER_H
#define REMUS_RBF_SMC_CONTROLLER_H

/* Channels per mode: paper_steering 2, paper_diving 2, auv_6dof 3. */
#define RBF_MAX_CHANNELS 3
/* Hidden nodes per channel network: the largest n_nodes the port table admits (max 1000). */
#define RBF_MAX_NODES 1000
/* Network inputs per channel: rbf_input "e_de" 2, "full" 5. */
#define RBF_MAX_INPUTS 5

typedef struct {
    /* configuration, built by model_setup from the parameters */
    int mode;                          /* ITEM_mode_* */
    int n_ch;                          /* channels of the mode */
    int ch[RBF_MAX_CHANNELS];          /* their eta indices (0-based) */
    int n_nodes;                       /* m, nodes per channel network */
    int full_input;                    /* rbf_input "full": 5 inputs divided by scale */
    double scale[RBF_MAX_INPUTS];      /* divisors of the "full" inputs */
    double centre[RBF_MAX_NODES];      /* every row of the centre matrix is this row */
    double den;                        /* 2 b^2 (one width b for every node) */
    double Lambda[RBF_MAX_CHANNELS];
    double Kv[RBF_MAX_CHANNELS];
    double robust_gain[RBF_MAX_CHANNELS]; /* eps_N + b_d */
    double Gamma[RBF_MAX_CHANNELS];
    double e_lo[RBF_MAX_CHANNELS];     /* clip of e inside s: -e_max (-inf: none) */
    double e_hi[RBF_MAX_CHANNELS];     /* +e_max (+inf: none) */
    int has_tau_max;                   /* some tau_max given (the others: the largest double) */
    double tau_max[RBF_MAX_CHANNELS];
    int robust;                        /* ROBUST_* of the .c file */
    double phi;
    int leakage;                       /* LEAKAGE_* of the .c file */
    double sigma;
    double W_max;                      /* projection bound; 0: none */
    int freeze;                        /* freeze_when_saturated */
    int surge_water;                   /* auv_6dof: surge speed from u_water, not nu[1] */
    double depth_lookahead, depth_theta_max, depth_ki;
    double alloc_Y_uudr, alloc_N_uudr, alloc_Z_uuds, alloc_M_uuds, alloc_X_prop_nominal,
        alloc_rpm_nominal, alloc_fin_limit, alloc_rpm_min, alloc_rpm_max, alloc_u_min;
    /* state: the weights, row k (channel k) at W[k * n_nodes], rows contiguous as the
     * Python's (n_ch, m) array, and the depth loop's integral of z_d - z (auv_6dof) */
    double W[RBF_MAX_CHANNELS * RBF_MAX_NODES];
    double z_int;
} ModelState;

#endif
