/* What the FMI front ends (fmi2_functions.c, fmi3_functions.c) share: the variable table the build
 * generates (model_vars.c), the instance life cycle, the checks and the logging. Models do not
 * include this; they see model.h only. */
#ifndef REMUS_FRAMEWORK_H
#define REMUS_FRAMEWORK_H

#include <stdarg.h>

#include "model.h"

enum { VT_REAL = 'R', VT_INTEGER = 'I', VT_BOOLEAN = 'B' };
enum { VC_PARAMETER = 'p', VC_INPUT = 'i', VC_OUTPUT = 'o' };

/* One row of the port table (fmus/ports.py), generated. The texts are the Python kind's, so
 * messages read the same in both kinds. */
typedef struct {
    const char *name;
    char type;       /* VT_* */
    char causality;  /* VC_* */
    double start;    /* the value before initialisation (outputs: 0) */
    int has_min, has_max;
    double min, max;
    const char *min_text, *max_text; /* Python repr of min and max */
    int n_items;                     /* a choice: its items are 1..n_items */
    const char *items_text;          /* 1 = "6dof", 2 = "paper_diving" */
} VarInfo;

extern const VarInfo MODEL_VARS[N_VARS];
extern const char MODEL_GUID_TEXT[];
extern const char MODEL_NAME_TEXT[];

/* Log severities, mapped by each FMI version's front end to its own status and category. */
typedef enum { LOG_INFO, LOG_WARNING, LOG_DISCARD, LOG_ERROR } LogLevel;

/* Set by the front end: how a message reaches the host. */
typedef void (*LogSink)(const Instance *inst, LogLevel level, const char *message);

struct HostCallbacks {
    LogSink sink;
    const void *fmi_callbacks; /* the front end's own callback record */
    int quiet;                 /* > 0: messages are dropped (outputs refreshed on demand) */
    int percent_is_format;     /* FMI 2.0: the host's logger reads the message as a format */
};

#define INSTANCE_MAGIC 0x52454d55u /* "REMU": a live instance */

void fmu_vlog(Instance *inst, LogLevel level, const char *fmt, va_list ap);
void fmu_log(Instance *inst, LogLevel level, const char *fmt, ...)
#if defined(__GNUC__) || defined(__clang__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Every variable to its start value, the phase to instantiated. */
void instance_reset(Instance *inst);

/* The generic parameter checks (finite, min/max, choice items): 0 if all hold, else the number
 * of problems, all written to buf ("; "-joined, truncated to size). */
int check_parameters(const Instance *inst, char *buf, size_t size);

/* Value text for messages: repr of a Real, the integer of an Integer, True/False. */
const char *fmt_value(char *buf, char type, double x);

/* Initialization Mode: recompute the outputs from what was set, silently (fmus.base does the
 * same: exitInitializationMode reports any problem once). */
void refresh_initial_outputs(Instance *inst);

/* fmi2ExitInitializationMode's work: check, set up; on failure the phase becomes PHASE_FAILED,
 * the Real outputs NaN, and the reason is logged. Returns MODEL_OK or MODEL_ERROR. */
int exit_initialization(Instance *inst);

/* doStep's work after the front end checked the phase: time and input checks, model_step.
 * Returns MODEL_OK, MODEL_DISCARD or MODEL_ERROR (logged). */
int do_step(Instance *inst, double t, double h);

/* The saved FMU state: everything but the host's callbacks, name and logging switch. */
typedef struct {
    unsigned int magic;
    Phase phase;
    int outputs_stale;
    double start_time, last_time;
    double v[N_VARS];
    ModelState s;
} SavedState;

#define STATE_MAGIC 0x53534d52u /* a SavedState of this build */

void save_state(const Instance *inst, SavedState *out);
void restore_state(Instance *inst, const SavedState *in);

/* Serialised form: a fixed header naming the model and the GUID, then the SavedState bytes. */
size_t serialized_size(void);
void serialize_state(const SavedState *st, unsigned char *out);
/* 0 on success; else a message in why (what is wrong with the bytes). */
int deserialize_state(const unsigned char *in, size_t size, SavedState *st, char *why,
                      size_t why_size);

#endif
