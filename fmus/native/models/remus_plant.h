/* RemusPlant's internal state (fmus/models/remus_plant.py over plant/remus6dof.py and
 * plant/paper_models.py). remus_params.h and remus6dof_rhs.h are generated at build time
 * (fmus/native/registry.py). */
#ifndef REMUS_REMUS_PLANT_H
#define REMUS_REMUS_PLANT_H

#include "remus6dof_rhs.h"
#include "remus_params.h"

typedef struct {
    int dynamics;     /* ITEM_dynamics_* */
    long substeps;    /* RK4 substeps per communication step */
    RemusParams p;    /* the coefficients: parameter_set with the overriding parameters */
    Remus6dofCoef c6; /* 6dof: the folded constants of the fast right-hand side */
    /* paper_diving: M^-1 (a..), C at u_nominal (c..), the restoring terms */
    double a11, a12, a21, a22, c11, c12, c21, c22, BW, gs, gc;
    /* paper_steering: 1 / M */
    double m1, m2;
    double x[15]; /* 6dof: eta, nu, rudder, stern_plane, rpm; paper: eta, nu (12) */
} ModelState;

#endif
