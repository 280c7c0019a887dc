/* FMI 2.0 co-simulation front end: every fmi2 function checks its instance, state and
 * arguments, logs what is wrong at fmi2Error with the call, variable and value, and has no
 * effect then. The model's work is in model_setup / model_step (model.h). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "framework.h"

typedef struct {
    Instance inst; /* first: an fmi2Component is the Instance pointer */
    HostCallbacks host;
    fmi2CallbackFunctions callbacks;
} Fmi2Instance;

static void fmi2_sink(const Instance *inst, LogLevel level, const char *message) {
    const Fmi2Instance *fi = (const Fmi2Instance *)inst;
    if (fi->callbacks.logger == NULL) return;
    fmi2Status status = level == LOG_ERROR     ? fmi2Error
                        : level == LOG_DISCARD ? fmi2Discard
                        : level == LOG_WARNING ? fmi2Warning
                                               : fmi2OK;
    const char *category = level == LOG_ERROR     ? "logStatusError"
                           : level == LOG_DISCARD ? "logStatusDiscard"
                           : level == LOG_WARNING ? "logStatusWarning"
                                                  : "logAll";
    fi->callbacks.logger(fi->callbacks.componentEnvironment, inst->instance_name, status,
                         category, message);
}

static const char *phase_name(Phase p) {
    switch (p) {
    case PHASE_INSTANTIATED: return "instantiated";
    case PHASE_INITIALIZATION: return "initialization mode";
    case PHASE_STEP: return "step mode";
    case PHASE_FAILED: return "failed initialization";
    case PHASE_TERMINATED: return "terminated";
    }
    return "unknown";
}

/* The instance behind c, or NULL (a NULL or foreign pointer: nothing to log through). */
static Instance *live(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL || inst->magic != INSTANCE_MAGIC) return NULL;
    return inst;
}

static int wrong_phase(Instance *inst, const char *call, unsigned allowed) {
    if (allowed & (1u << inst->phase)) return 0;
    fmu_log_error(inst, "%s: not allowed in state %s; the call had no effect", call,
                  phase_name(inst->phase));
    return 1;
}
#define IN(p) (1u << (p))

/* ------------------------------------------------------------------ inquiry, life cycle */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (nCategories > 0 && categories == NULL) {
        fmu_log_error(inst, "fmi2SetDebugLogging: %lu categories but no array; the call had "
                      "no effect", (unsigned long)nCategories);
        return fmi2Error;
    }
    static const char *const known[] = {"logStatusWarning", "logStatusDiscard", "logStatusError",
                                        "logStatusFatal", "logAll"};
    for (size_t i = 0; i < nCategories; ++i) {
        int ok = 0;
        for (size_t k = 0; k < sizeof known / sizeof known[0]; ++k)
            if (categories[i] != NULL && strcmp(categories[i], known[k]) == 0) ok = 1;
        if (!ok) {
            fmu_log_error(inst, "fmi2SetDebugLogging: unknown log category %s%s%s; the call had "
                          "no effect", categories[i] ? "\"" : "",
                          categories[i] ? categories[i] : "NULL", categories[i] ? "\"" : "");
            return fmi2Error;
        }
    }
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)visible;
    (void)fmuResourceLocation; /* this FMU reads nothing from its resources */
    const char *name = instanceName != NULL && instanceName[0] != '\0' ? instanceName : NULL;
    /* without a logger there is no one to tell: refuse the obviously unusable calls */
    fmi2CallbackLogger logger = functions != NULL ? functions->logger : NULL;
    void *env = functions != NULL ? functions->componentEnvironment : NULL;
    const char *why = NULL;
    char buf[512];
    if (name == NULL) why = "instanceName is empty or NULL";
    else if (fmuType != fmi2CoSimulation)
        why = "fmuType is not fmi2CoSimulation: this FMU is for co-simulation only";
    else if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID_TEXT) != 0) {
        snprintf(buf, sizeof buf, "fmuGUID %s does not match this FMU's %s (%s): the "
                 "modelDescription.xml and the binary are of different FMUs or builds",
                 fmuGUID ? fmuGUID : "NULL", MODEL_GUID_TEXT, MODEL_NAME_TEXT);
        why = buf;
    }
    if (why != NULL) {
        if (logger != NULL)
            logger(env, name ? name : "?", fmi2Error, "logStatusError", "fmi2Instantiate: %s",
                   why);
        return NULL;
    }
    Fmi2Instance *fi = (Fmi2Instance *)calloc(1, sizeof(Fmi2Instance));
    if (fi == NULL) {
        if (logger != NULL)
            logger(env, name, fmi2Error, "logStatusError", "fmi2Instantiate: out of memory");
        return NULL;
    }
    if (functions != NULL) fi->callbacks = *functions;
    fi->host.sink = fmi2_sink;
    fi->host.fmi_callbacks = &fi->callbacks;
    fi->host.percent_is_format = 1;
    Instance *inst = &fi->inst;
    inst->magic = INSTANCE_MAGIC;
    inst->host = &fi->host;
    snprintf(inst->instance_name, sizeof inst->instance_name, "%s", name);
    inst->logging_on = loggingOn ? 1 : 0;
    instance_reset(inst);
    return (fmi2Component)inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = live(c);
    if (inst == NULL) return;
    inst->magic = 0;
    free((Fmi2Instance *)inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (wrong_phase(inst, "fmi2SetupExperiment", IN(PHASE_INSTANTIATED))) return fmi2Error;
    if (!isfinite(startTime)) {
        char a[32];
        fmu_log_error(inst, "fmi2SetupExperiment: startTime = %s is not finite; the start time "
                      "stays 0", fmt_real(a, startTime));
        return fmi2Error;
    }
    inst->start_time = grid_time(startTime);
    inst->last_time = inst->start_time;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (wrong_phase(inst, "fmi2EnterInitializationMode", IN(PHASE_INSTANTIATED)))
        return fmi2Error;
    inst->phase = PHASE_INITIALIZATION;
    inst->outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (wrong_phase(inst, "fmi2ExitInitializationMode", IN(PHASE_INITIALIZATION)))
        return fmi2Error;
    return exit_initialization(inst) == MODEL_OK ? fmi2OK : fmi2Error;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (wrong_phase(inst, "fmi2Terminate",
                    IN(PHASE_INITIALIZATION) | IN(PHASE_STEP) | IN(PHASE_FAILED)))
        return fmi2Error;
    inst->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    instance_reset(inst);
    return fmi2OK;
}

/* ------------------------------------------------------------------ get / set */
static const char *type_name(char t) {
    return t == VT_REAL ? "Real" : t == VT_INTEGER ? "Integer" : "Boolean";
}

/* Checks a get or set request: 0 if every value reference is a variable of type ftype (and,
 * setting, one that may be set now); else logs why and returns 1. */
static int check_request(Instance *inst, const char *call, const fmi2ValueReference vr[],
                         size_t nvr, const void *values, char ftype, int setting) {
    if (nvr == 0) return 0;
    if (vr == NULL || values == NULL) {
        fmu_log_error(inst, "%s: %lu value references but %s is NULL; the call had no effect",
                      call, (unsigned long)nvr, vr == NULL ? "the vr array" : "the value array");
        return 1;
    }
    for (size_t k = 0; k < nvr; ++k) {
        if (vr[k] >= (fmi2ValueReference)N_VARS) {
            fmu_log_error(inst, "%s: unknown value reference %u (%s has 0..%d); the call had "
                          "no effect", call, (unsigned)vr[k], MODEL_NAME_TEXT, N_VARS - 1);
            return 1;
        }
        const VarInfo *p = &MODEL_VARS[vr[k]];
        if (ftype == 'S' || p->type != ftype) {
            fmu_log_error(inst, "%s: %s (value reference %u) is of type %s, not %s; the call had "
                          "no effect", call, p->name, (unsigned)vr[k], type_name(p->type),
                          ftype == 'S' ? "String" : type_name(ftype));
            return 1;
        }
        if (!setting) continue;
        if (p->causality == VC_OUTPUT) {
            fmu_log_error(inst, "%s: %s (value reference %u) is an output; only parameters and "
                          "inputs can be set; the call had no effect", call, p->name,
                          (unsigned)vr[k]);
            return 1;
        }
        if (p->causality == VC_PARAMETER &&
            (inst->phase == PHASE_STEP || inst->phase == PHASE_FAILED)) {
            fmu_log_error(inst, "%s: %s (value reference %u) is a fixed parameter: it can be set "
                          "only before fmi2ExitInitializationMode; the call had no effect", call,
                          p->name, (unsigned)vr[k]);
            return 1;
        }
    }
    return 0;
}

static fmi2Status get_values(fmi2Component c, const char *call, const fmi2ValueReference vr[],
                             size_t nvr, void *values, char ftype) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (check_request(inst, call, vr, nvr, values, ftype, 0)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (inst->phase == PHASE_INITIALIZATION && inst->outputs_stale)
        refresh_initial_outputs(inst);
    for (size_t k = 0; k < nvr; ++k) {
        double x = inst->v[vr[k]];
        if (ftype == VT_REAL) ((fmi2Real *)values)[k] = x;
        else if (ftype == VT_INTEGER) ((fmi2Integer *)values)[k] = (fmi2Integer)x;
        else ((fmi2Boolean *)values)[k] = x != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

static fmi2Status set_values(fmi2Component c, const char *call, const fmi2ValueReference vr[],
                             size_t nvr, const void *values, char ftype) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (wrong_phase(inst, call,
                    IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALIZATION) | IN(PHASE_STEP) |
                        IN(PHASE_FAILED)))
        return fmi2Error;
    if (check_request(inst, call, vr, nvr, values, ftype, 1)) return fmi2Error;
    for (size_t k = 0; k < nvr; ++k) {
        double x;
        if (ftype == VT_REAL) x = ((const fmi2Real *)values)[k];
        else if (ftype == VT_INTEGER) x = (double)((const fmi2Integer *)values)[k];
        else x = ((const fmi2Boolean *)values)[k] ? 1.0 : 0.0;
        inst->v[vr[k]] = x;
    }
    if (nvr > 0) inst->outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    return get_values(c, "fmi2GetReal", vr, nvr, value, VT_REAL);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    return get_values(c, "fmi2GetInteger", vr, nvr, value, VT_INTEGER);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    return get_values(c, "fmi2GetBoolean", vr, nvr, value, VT_BOOLEAN);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    return get_values(c, "fmi2GetString", vr, nvr, (void *)value, 'S');
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    return set_values(c, "fmi2SetReal", vr, nvr, value, VT_REAL);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return set_values(c, "fmi2SetInteger", vr, nvr, value, VT_INTEGER);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    return set_values(c, "fmi2SetBoolean", vr, nvr, value, VT_BOOLEAN);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    return set_values(c, "fmi2SetString", vr, nvr, (const void *)value, 'S');
}

/* ------------------------------------------------------------------ FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (FMUstate == NULL) {
        fmu_log_error(inst, "fmi2GetFMUstate: FMUstate is NULL; the call had no effect");
        return fmi2Error;
    }
    SavedState *st = (SavedState *)(*FMUstate != NULL ? *FMUstate : malloc(sizeof(SavedState)));
    if (st == NULL) {
        fmu_log_error(inst, "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    if (*FMUstate != NULL && st->magic != STATE_MAGIC) {
        fmu_log_error(inst, "fmi2GetFMUstate: *FMUstate is not a state of this FMU (pass NULL "
                      "for a new one); the call had no effect");
        return fmi2Error;
    }
    save_state(inst, st);
    *FMUstate = (fmi2FMUstate)st;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    const SavedState *st = (const SavedState *)FMUstate;
    if (st == NULL || st->magic != STATE_MAGIC) {
        fmu_log_error(inst, "fmi2SetFMUstate: %s; the state is unchanged",
                      st == NULL ? "FMUstate is NULL" : "not an FMU state of this FMU");
        return fmi2Error;
    }
    restore_state(inst, st);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (FMUstate == NULL) {
        fmu_log_error(inst, "fmi2FreeFMUstate: FMUstate is NULL; the call had no effect");
        return fmi2Error;
    }
    SavedState *st = (SavedState *)*FMUstate;
    if (st != NULL) {
        if (st->magic != STATE_MAGIC) {
            fmu_log_error(inst, "fmi2FreeFMUstate: not an FMU state of this FMU; nothing freed");
            return fmi2Error;
        }
        st->magic = 0;
        free(st);
    }
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    const SavedState *st = (const SavedState *)FMUstate;
    if (st == NULL || st->magic != STATE_MAGIC || size == NULL) {
        fmu_log_error(inst, "fmi2SerializedFMUstateSize: %s; the call had no effect",
                      size == NULL ? "size is NULL" : "not an FMU state of this FMU");
        return fmi2Error;
    }
    *size = serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    const SavedState *st = (const SavedState *)FMUstate;
    if (st == NULL || st->magic != STATE_MAGIC || serializedState == NULL) {
        fmu_log_error(inst, "fmi2SerializeFMUstate: %s; the call had no effect",
                      serializedState == NULL ? "the byte array is NULL"
                                              : "not an FMU state of this FMU");
        return fmi2Error;
    }
    if (size < serialized_size()) {
        fmu_log_error(inst, "fmi2SerializeFMUstate: size %lu is below the state's %lu bytes; "
                      "the call had no effect", (unsigned long)size,
                      (unsigned long)serialized_size());
        return fmi2Error;
    }
    serialize_state(st, (unsigned char *)serializedState);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (FMUstate == NULL) {
        fmu_log_error(inst, "fmi2DeSerializeFMUstate: FMUstate is NULL; the call had no effect");
        return fmi2Error;
    }
    SavedState *st = (SavedState *)malloc(sizeof(SavedState));
    if (st == NULL) {
        fmu_log_error(inst, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    char why[512];
    if (deserialize_state((const unsigned char *)serializedState, size, st, why, sizeof why)) {
        free(st);
        fmu_log_error(inst, "fmi2DeSerializeFMUstate: %s; the call had no effect", why);
        return fmi2Error;
    }
    if (*FMUstate != NULL && ((SavedState *)*FMUstate)->magic == STATE_MAGIC) {
        memcpy(*FMUstate, st, sizeof *st);
        free(st);
    } else {
        *FMUstate = (fmi2FMUstate)st;
    }
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown;
    (void)dvUnknown;
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    fmu_log_error(inst, "fmi2GetDirectionalDerivative: not provided by this FMU "
                  "(providesDirectionalDerivative = false)");
    return fmi2Error;
}

/* ------------------------------------------------------------------ co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    fmu_log_error(inst, "fmi2SetRealInputDerivatives: this FMU does not interpolate inputs "
                  "(canInterpolateInputs = false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    fmu_log_error(inst, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder "
                  "= 0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (inst->phase != PHASE_STEP) {
        char a[32];
        const char *why = inst->phase == PHASE_TERMINATED ? "the instance is terminated"
                          : inst->phase == PHASE_FAILED
                              ? (inst->failed[0] ? inst->failed : "initialization failed")
                              : "fmi2ExitInitializationMode was not called";
        fmu_log_discard(inst, "step at t = %s refused: %s",
                        fmt_real(a, currentCommunicationPoint), why);
        return fmi2Discard;
    }
    int status = do_step(inst, currentCommunicationPoint, communicationStepSize);
    return status == MODEL_OK ? fmi2OK : status == MODEL_DISCARD ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    fmu_log_error(inst, "fmi2CancelStep: steps are never asynchronous here; nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    fmu_log_error(inst, "fmi2GetStatus: steps are never asynchronous here (no pending status)");
    return fmi2Error;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || value == NULL) {
        fmu_log_error(inst, "fmi2GetRealStatus: only fmi2LastSuccessfulTime with a value "
                      "pointer is provided");
        return fmi2Error;
    }
    *value = inst->last_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    fmu_log_error(inst, "fmi2GetIntegerStatus: no Integer status is defined by FMI 2.0");
    return fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    if (s != fmi2Terminated || value == NULL) {
        fmu_log_error(inst, "fmi2GetBooleanStatus: only fmi2Terminated with a value pointer is "
                      "provided");
        return fmi2Error;
    }
    *value = fmi2False; /* the FMU never ends a simulation by itself */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    Instance *inst = live(c);
    if (inst == NULL) return fmi2Error;
    fmu_log_error(inst, "fmi2GetStringStatus: no String status is provided (no pending step)");
    return fmi2Error;
}
