/* OceanCurrent's internal state (fmus/models/ocean_current.py over plant/current.py). */
#ifndef REMUS_OCEAN_CURRENT_H
#define REMUS_OCEAN_CURRENT_H

#include "rng.h"

typedef struct {
    double t;         /* the time the state is at (on the nanosecond grid) */
    double speed;     /* V, m/s */
    double direction; /* beta, rad, toward, clockwise from north */
    RngPcg64 rng;       /* gauss_markov's generator, numpy's PCG64 seeded by `seed` */
} ModelState;

#endif
