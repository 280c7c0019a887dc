/* RemusFossenPlant's internal state (fmus/models/fossen_plant.py over plant/fossen.py): the
 * derived constants of build_model (they depend only on the parameters, but a state copy must
 * carry everything a step reads) and the 15 plant states. */
#ifndef REMUS_FOSSEN_PLANT_H
#define REMUS_FOSSEN_PLANT_H

#define FOSSEN_N_STATES 15 /* eta (6), nu (6), rudder, stern_plane, propeller_rpm */
/* Fossen's cross-flow station sums read prefix sums over the n + 1 stations (n + 2 entries);
 * up to this many strips they are tabulated at setup, above it summed when needed. */
#define FOSSEN_CF_TABLE_STRIPS 128

typedef struct {
    /* rigid body: m, r_g, I_o about the CO (row major) */
    double m, xg, yg, zg, I[9];
    double A[6];            /* added mass diagonal */
    double D[6], fade;      /* linear damping diagonal and its fade exp(-fade U_r) */
    double WmB, gx, gy, gz; /* restoring: W - B, W r_g - B r_b */
    double qS, CL_a, CD_0, ind_k; /* lifting body: 1/2 rho S, CL_alpha, CD_0, 1/(pi e AR) */
    double cf_k, half_L;    /* cross-flow: -1/2 rho D Cd_2D, L/2 */
    int cf_n;               /* strips n (0: the exact integral) */
    int cf_tabulated;       /* 1: cf_Q holds the prefix sums */
    double cf_dx, cf_inv_dx, cf_x0; /* L/n, 1/dx, first station -L/2 */
    double cf_T[4];         /* totals Tk = Qk[n + 1] */
    double cf_Q[4][FOSSEN_CF_TABLE_STRIPS + 2];
    /* propeller: (1-t) rho Dp^4, scale rho Dp^5, KT_0, KT slope, KQ_0, KQ slope, 0.944/Dp */
    double thrust_k, torque_k, KT_0, KT_J, KQ_0, KQ_J, ja_k;
    double k_rud, k_stern, x_fin; /* fins: 1/2 rho A CL, x_fin */
    double inv_Tf, inv_Tn;  /* actuator lags */
    double Minv[36];        /* inverse mass matrix, row major */
    int sparse;             /* M^-1 has the z-offset-only pattern */
    double fin_limit, rpm_min, rpm_max; /* command limits (rad, rpm) */
    double max_substep;     /* s: 2.5 times the fastest actuator lag */
} FossenModel;

typedef struct {
    FossenModel c;
    double x[FOSSEN_N_STATES];
} ModelState;

#endif
