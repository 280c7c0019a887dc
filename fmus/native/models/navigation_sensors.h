/* NavigationSensors' internal state (fmus/models/navigation_sensors.py over plant/sensors.py):
 * per channel its bias, held measurement, sample schedule, samples in flight (a ring buffer)
 * and random generator; the dead-reckoned position. */
#ifndef REMUS_NAVIGATION_SENSORS_H
#define REMUS_NAVIGATION_SENSORS_H

#include <stdint.h>

#include "rng.h"

#define SENS_N_CHANNELS 7  /* depth, attitude, heading, gyro, dvl, fix, water_speed */
#define SENS_MAX_AXES 3    /* the widest channel (gyro, dvl) */
#define SENS_MAX_PENDING 512 /* samples in flight per channel (latency / sample interval) */

typedef struct {
    double bias[SENS_MAX_AXES];
    double held[SENS_MAX_AXES]; /* the published measurement */
    double next_due;            /* s, time of the next sample */
    double last_sample;         /* s, time of the last sample (bias walk increments) */
    /* samples in flight, oldest first from `head`: delivery time and values */
    double pending_t[SENS_MAX_PENDING];
    double pending_v[SENS_MAX_PENDING][SENS_MAX_AXES];
    int head, count;
    uint64_t n_samples, n_dropped, n_delivered;
    RngPcg64 rng; /* PCG64 from SeedSequence([seed, channel index]) */
} SensChannel;

typedef struct {
    double t, t0;        /* s, the time the state is at; the start time */
    uint64_t k;          /* steps taken */
    int started;         /* the first step aligned every channel with the true state */
    double position[2];  /* x, y estimate (m) */
    SensChannel ch[SENS_N_CHANNELS];
} ModelState;

#endif
