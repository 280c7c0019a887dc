/* The contract between the FMI framework (fmi2_functions.c, fmi3_functions.c) and one model
 * file (models/<name>.c). A model file implements model_setup and model_step over an Instance;
 * the framework does everything else: the FMI state machine, argument and state checks,
 * the generic parameter checks (finite, min/max, choice items), the finite-input check before
 * every step, logging, FMU state copy and serialisation.
 *
 * The variable table is generated from the port tables of fmus/ports.py into model_config.h:
 *   N_VARS                   number of variables (value references 0 .. N_VARS-1)
 *   VR_<name>                value reference of each port; a vector port name[i] becomes
 *                            VR_name_i (1-based i). Vector elements are consecutive, so
 *                            &inst->v[VR_eta_1] is a double[6].
 *   MODEL_IDENTIFIER, MODEL_GUID, MODEL_STATE_HEADER (the model's own header, which defines
 *   the struct ModelState: the model's whole internal state, plain data, no pointers).
 *
 * Every value is held as a double in inst->v, whatever its FMI type: Integer values are whole
 * numbers (exact in a double), Boolean values 0 or 1. A model reads choice parameters as the
 * 1-based item number, (int)inst->v[VR_mode].
 *
 * Rules for model files: C99 and libm only; no allocation, no global or static mutable data;
 * everything a step needs lives in inst->s (ModelState) or inst->v. */
#ifndef REMUS_MODEL_H
#define REMUS_MODEL_H

#include <stddef.h>

#include "model_config.h"

#define MODEL_OK 0      /* the call succeeded */
#define MODEL_DISCARD 1 /* the step is refused (diverged, non-finite state): nothing changed */
#define MODEL_ERROR 2   /* a parameter problem (setup) or a bug: logged, nothing changed */

typedef enum {
    PHASE_INSTANTIATED,   /* after fmi2Instantiate / fmi2Reset */
    PHASE_INITIALIZATION, /* between fmi2EnterInitializationMode and fmi2ExitInitializationMode */
    PHASE_STEP,           /* after a successful fmi2ExitInitializationMode */
    PHASE_FAILED,         /* fmi2ExitInitializationMode found a problem: steps are refused */
    PHASE_TERMINATED      /* after fmi2Terminate */
} Phase;

/* What the framework keeps of the host (opaque to models). */
typedef struct HostCallbacks HostCallbacks;

typedef struct Instance {
    /* framework-owned */
    unsigned int magic;  /* INSTANCE_MAGIC while the instance lives */
    const HostCallbacks *host;
    char instance_name[128];
    int logging_on;
    Phase phase;
    int outputs_stale;   /* Initialization Mode: a value was set since the outputs were computed */
    double start_time;   /* fmi2SetupExperiment's startTime, on the nanosecond grid */
    double last_time;    /* the end of the last accepted step (a step may not start before it) */
    int capturing;       /* fmi2ExitInitializationMode: keep the first error message */
    char failed[512];    /* why initialisation failed (steps refused after it say so) */
    /* shared with the model */
    double v[N_VARS];    /* every variable's value, indexed by value reference */
    ModelState s;        /* the model's internal state */
} Instance;

/* Build the internal state inst->s from the parameters and inputs in inst->v, and write the
 * initial outputs into inst->v. Called at fmi2ExitInitializationMode and, in Initialization
 * Mode, whenever an output is read after a value was set: it must rebuild everything it needs
 * and write nothing but inst->s and the outputs. The framework has already checked every
 * parameter against its table entry (finite, min/max, choice items); model_setup checks the
 * rest and returns MODEL_ERROR after fmu_log_error naming the parameter and its value. */
int model_setup(Instance *inst);

/* One communication step from t (already on the nanosecond grid, grid_time) to t + h, h > 0.
 * The inputs in inst->v are finite (checked by the framework). On MODEL_DISCARD (diverged)
 * nothing in inst->s or inst->v may have changed: compute into locals, commit at the end. */
int model_step(Instance *inst, double t, double h);

/* Logging for models: printf-style; the message is prefixed with the instance name. */
void fmu_log_error(Instance *inst, const char *fmt, ...)
#if defined(__GNUC__) || defined(__clang__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
void fmu_log_discard(Instance *inst, const char *fmt, ...)
#if defined(__GNUC__) || defined(__clang__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* t rounded to whole nanoseconds (round half to even, as Python's round in fmus.base.grid_time),
 * so every importer's way of forming communication times lands on the same grid point. */
double grid_time(double t);

/* The Python kind's repr of a float, for messages: the shortest text that reads back exactly,
 * with ".0" on whole numbers. buf must hold 32 chars. */
const char *fmt_real(char *buf, double x);

#endif
