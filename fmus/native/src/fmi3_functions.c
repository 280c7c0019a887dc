/* FMI 3.0 co-simulation front end over the same framework and model files as fmi2_functions.c:
 * every fmi3 function checks its instance, state and arguments, logs what is wrong at
 * fmi3Error with the call, variable and value, and has no effect then.
 *
 * States: Instantiated, Initialization Mode, Step Mode, Terminated (hasEventMode = false: the
 * importer must pass eventModeUsed = false; the FMU never returns early). Variables are the
 * FMI 2.0 scalars under their FMI 3.0 types: Real -> Float64, Integer -> Int32, Boolean ->
 * Boolean (a C bool). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* the standard header declares two callbacks with () parameter lists */
#if defined(__GNUC__) || defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wstrict-prototypes"
#endif
#include "fmi3Functions.h"
#if defined(__GNUC__) || defined(__clang__)
#pragma GCC diagnostic pop
#endif
#include "framework.h"

typedef struct {
    Instance inst; /* first: an fmi3Instance is the Instance pointer */
    HostCallbacks host;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log_message;
} Fmi3Instance;

static void fmi3_sink(const Instance *inst, LogLevel level, const char *message) {
    const Fmi3Instance *fi = (const Fmi3Instance *)inst;
    if (fi->log_message == NULL) return;
    fmi3Status status = level == LOG_ERROR     ? fmi3Error
                        : level == LOG_DISCARD ? fmi3Discard
                        : level == LOG_WARNING ? fmi3Warning
                                               : fmi3OK;
    const char *category = level == LOG_ERROR     ? "logStatusError"
                           : level == LOG_DISCARD ? "logStatusDiscard"
                           : level == LOG_WARNING ? "logStatusWarning"
                                                  : "logAll";
    fi->log_message(fi->env, status, category, message);
}

static const char *phase_name(Phase p) {
    switch (p) {
    case PHASE_INSTANTIATED: return "Instantiated";
    case PHASE_INITIALIZATION: return "Initialization Mode";
    case PHASE_STEP: return "Step Mode";
    case PHASE_FAILED: return "failed initialization";
    case PHASE_TERMINATED: return "Terminated";
    }
    return "unknown";
}

/* The instance behind c, or NULL (a NULL or foreign pointer: nothing to log through). */
static Instance *live(fmi3Instance c) {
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
#define ANY_PHASE                                                                              \
    (IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALIZATION) | IN(PHASE_STEP) | IN(PHASE_FAILED) |   \
     IN(PHASE_TERMINATED))

/* A call this FMU does not provide (a capability flag in the modelDescription says so). */
static fmi3Status not_provided(fmi3Instance c, const char *call, const char *why) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    fmu_log_error(inst, "%s: not provided by this FMU (%s); the call had no effect", call, why);
    return fmi3Error;
}

/* ------------------------------------------------------------------ inquiry, life cycle */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    if (nCategories > 0 && categories == NULL) {
        fmu_log_error(inst, "fmi3SetDebugLogging: %lu categories but no array; the call had "
                      "no effect", (unsigned long)nCategories);
        return fmi3Error;
    }
    static const char *const known[] = {"logStatusWarning", "logStatusDiscard", "logStatusError",
                                        "logStatusFatal", "logAll"};
    for (size_t i = 0; i < nCategories; ++i) {
        int ok = 0;
        for (size_t k = 0; k < sizeof known / sizeof known[0]; ++k)
            if (categories[i] != NULL && strcmp(categories[i], known[k]) == 0) ok = 1;
        if (!ok) {
            fmu_log_error(inst, "fmi3SetDebugLogging: unknown log category %s%s%s; the call had "
                          "no effect", categories[i] ? "\"" : "",
                          categories[i] ? categories[i] : "NULL", categories[i] ? "\"" : "");
            return fmi3Error;
        }
    }
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

static void refuse(fmi3LogMessageCallback log, fmi3InstanceEnvironment env, const char *call,
                   const char *name, const char *why) {
    if (log == NULL) return;
    char msg[1024];
    snprintf(msg, sizeof msg, "%s: %s: %s", name ? name : "?", call, why);
    log(env, fmi3Error, "logStatusError", msg);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    refuse(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange", instanceName,
           "this FMU is for co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    refuse(logMessage, instanceEnvironment, "fmi3InstantiateScheduledExecution", instanceName,
           "this FMU is for co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)visible;
    (void)resourcePath; /* this FMU reads nothing from its resources */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;  /* providesIntermediateUpdate = false: never called */
    (void)earlyReturnAllowed;  /* canReturnEarlyAfterIntermediateUpdate = false: never early */
    const char *name = instanceName != NULL && instanceName[0] != '\0' ? instanceName : NULL;
    const char *why = NULL;
    char buf[512];
    if (name == NULL) why = "instanceName is empty or NULL";
    else if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_GUID_TEXT) != 0) {
        snprintf(buf, sizeof buf, "instantiationToken %s does not match this FMU's %s (%s): the "
                 "modelDescription.xml and the binary are of different FMUs or builds",
                 instantiationToken ? instantiationToken : "NULL", MODEL_GUID_TEXT,
                 MODEL_NAME_TEXT);
        why = buf;
    } else if (eventModeUsed)
        why = "eventModeUsed is true, but this FMU has no Event Mode (hasEventMode = false)";
    else if (nRequiredIntermediateVariables > 0)
        why = "requiredIntermediateVariables given, but this FMU provides no intermediate "
              "update (providesIntermediateUpdate = false)";
    if (why != NULL) {
        refuse(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation", name, why);
        return NULL;
    }
    Fmi3Instance *fi = (Fmi3Instance *)calloc(1, sizeof(Fmi3Instance));
    if (fi == NULL) {
        refuse(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation", name,
               "out of memory");
        return NULL;
    }
    fi->env = instanceEnvironment;
    fi->log_message = logMessage;
    fi->host.sink = fmi3_sink;
    fi->host.fmi_callbacks = NULL;
    fi->host.percent_is_format = 0; /* FMI 3.0 messages are plain text */
    Instance *inst = &fi->inst;
    inst->magic = INSTANCE_MAGIC;
    inst->host = &fi->host;
    snprintf(inst->instance_name, sizeof inst->instance_name, "%s", name);
    inst->logging_on = loggingOn ? 1 : 0;
    instance_reset(inst);
    return (fmi3Instance)inst;
}

void fmi3FreeInstance(fmi3Instance c) {
    Instance *inst = live(c);
    if (inst == NULL) return;
    inst->magic = 0;
    free((Fmi3Instance *)inst);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    if (wrong_phase(inst, "fmi3EnterInitializationMode", IN(PHASE_INSTANTIATED)))
        return fmi3Error;
    if (!isfinite(startTime)) {
        char a[32];
        fmu_log_error(inst, "fmi3EnterInitializationMode: startTime = %s is not finite; the "
                      "call had no effect", fmt_real(a, startTime));
        return fmi3Error;
    }
    inst->start_time = grid_time(startTime);
    inst->last_time = inst->start_time;
    inst->phase = PHASE_INITIALIZATION;
    inst->outputs_stale = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    if (wrong_phase(inst, "fmi3ExitInitializationMode", IN(PHASE_INITIALIZATION)))
        return fmi3Error;
    return exit_initialization(inst) == MODEL_OK ? fmi3OK : fmi3Error;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    return not_provided(c, "fmi3EnterEventMode", "hasEventMode = false");
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    if (wrong_phase(inst, "fmi3Terminate",
                    IN(PHASE_INITIALIZATION) | IN(PHASE_STEP) | IN(PHASE_FAILED)))
        return fmi3Error;
    inst->phase = PHASE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    instance_reset(inst);
    return fmi3OK;
}

/* ------------------------------------------------------------------ get / set */
static const char *type_name(char t) {
    return t == VT_REAL ? "Float64" : t == VT_INTEGER ? "Int32" : "Boolean";
}

/* Checks a get or set request: 0 if every value reference is a variable of type ftype (and,
 * setting, one that may be set now); else logs why and returns 1. ftype is a VT_* or, for the
 * FMI 3.0 types no variable here has, the type's name. */
static int check_request(Instance *inst, const char *call, const fmi3ValueReference vr[],
                         size_t nvr, const void *values, size_t nValues, char ftype,
                         const char *ftype_name, int setting) {
    if (nvr == 0) return 0;
    if (vr == NULL || values == NULL) {
        fmu_log_error(inst, "%s: %lu value references but %s is NULL; the call had no effect",
                      call, (unsigned long)nvr, vr == NULL ? "the vr array" : "the value array");
        return 1;
    }
    for (size_t k = 0; k < nvr; ++k) {
        if (vr[k] >= (fmi3ValueReference)N_VARS) {
            fmu_log_error(inst, "%s: unknown value reference %u (%s has 0..%d); the call had "
                          "no effect", call, (unsigned)vr[k], MODEL_NAME_TEXT, N_VARS - 1);
            return 1;
        }
        const VarInfo *p = &MODEL_VARS[vr[k]];
        if (ftype == 0 || p->type != ftype) {
            fmu_log_error(inst, "%s: %s (value reference %u) is of type %s, not %s; the call had "
                          "no effect", call, p->name, (unsigned)vr[k], type_name(p->type),
                          ftype_name);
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
                          "only before fmi3ExitInitializationMode; the call had no effect", call,
                          p->name, (unsigned)vr[k]);
            return 1;
        }
    }
    if (nValues != nvr) { /* every variable is a scalar: one value each */
        fmu_log_error(inst, "%s: nValues = %lu, but the %lu value references are scalars and "
                      "take %lu values; the call had no effect", call, (unsigned long)nValues,
                      (unsigned long)nvr, (unsigned long)nvr);
        return 1;
    }
    return 0;
}

static fmi3Status get_values(fmi3Instance c, const char *call, const fmi3ValueReference vr[],
                             size_t nvr, void *values, size_t nValues, char ftype,
                             const char *ftype_name) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    if (check_request(inst, call, vr, nvr, values, nValues, ftype, ftype_name, 0))
        return fmi3Error;
    if (nvr == 0) return fmi3OK;
    if (inst->phase == PHASE_INITIALIZATION && inst->outputs_stale)
        refresh_initial_outputs(inst);
    for (size_t k = 0; k < nvr; ++k) {
        double x = inst->v[vr[k]];
        if (ftype == VT_REAL) ((fmi3Float64 *)values)[k] = x;
        else if (ftype == VT_INTEGER) ((fmi3Int32 *)values)[k] = (fmi3Int32)x;
        else ((fmi3Boolean *)values)[k] = x != 0.0;
    }
    return fmi3OK;
}

static fmi3Status set_values(fmi3Instance c, const char *call, const fmi3ValueReference vr[],
                             size_t nvr, const void *values, size_t nValues, char ftype,
                             const char *ftype_name) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    if (wrong_phase(inst, call,
                    IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALIZATION) | IN(PHASE_STEP) |
                        IN(PHASE_FAILED)))
        return fmi3Error;
    if (check_request(inst, call, vr, nvr, values, nValues, ftype, ftype_name, 1))
        return fmi3Error;
    for (size_t k = 0; k < nvr; ++k) {
        double x;
        if (ftype == VT_REAL) x = ((const fmi3Float64 *)values)[k];
        else if (ftype == VT_INTEGER) x = (double)((const fmi3Int32 *)values)[k];
        else x = ((const fmi3Boolean *)values)[k] ? 1.0 : 0.0;
        inst->v[vr[k]] = x;
    }
    if (nvr > 0) inst->outputs_stale = 1;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    return get_values(c, "fmi3GetFloat64", vr, nvr, values, nValues, VT_REAL, "Float64");
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    return get_values(c, "fmi3GetInt32", vr, nvr, values, nValues, VT_INTEGER, "Int32");
}
fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues) {
    return get_values(c, "fmi3GetBoolean", vr, nvr, values, nValues, VT_BOOLEAN, "Boolean");
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    return set_values(c, "fmi3SetFloat64", vr, nvr, values, nValues, VT_REAL, "Float64");
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues) {
    return set_values(c, "fmi3SetInt32", vr, nvr, values, nValues, VT_INTEGER, "Int32");
}
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    return set_values(c, "fmi3SetBoolean", vr, nvr, values, nValues, VT_BOOLEAN, "Boolean");
}

/* The FMI 3.0 types no variable of this FMU has: any value reference is of another type. */
#define NO_SUCH_TYPE(T, ctype)                                                                 \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,           \
                          ctype values[], size_t nValues) {                                    \
        return get_values(c, "fmi3Get" #T, vr, nvr, (void *)values, nValues, 0, #T);           \
    }                                                                                          \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,           \
                          const ctype values[], size_t nValues) {                              \
        return set_values(c, "fmi3Set" #T, vr, nvr, (const void *)values, nValues, 0, #T);     \
    }
NO_SUCH_TYPE(Float32, fmi3Float32)
NO_SUCH_TYPE(Int8, fmi3Int8)
NO_SUCH_TYPE(UInt8, fmi3UInt8)
NO_SUCH_TYPE(Int16, fmi3Int16)
NO_SUCH_TYPE(UInt16, fmi3UInt16)
NO_SUCH_TYPE(UInt32, fmi3UInt32)
NO_SUCH_TYPE(Int64, fmi3Int64)
NO_SUCH_TYPE(UInt64, fmi3UInt64)
NO_SUCH_TYPE(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    return get_values(c, "fmi3GetBinary", vr, nvr, (void *)values, nValues, 0, "Binary");
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    return set_values(c, "fmi3SetBinary", vr, nvr, (const void *)values, nValues, 0, "Binary");
}
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    return get_values(c, "fmi3GetClock", vr, nvr, (void *)values, nvr, 0, "Clock");
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    return set_values(c, "fmi3SetClock", vr, nvr, (const void *)values, nvr, 0, "Clock");
}

/* ------------------------------------------------------------------ dependencies */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    return not_provided(c, "fmi3GetNumberOfVariableDependencies",
                        "providesPerElementDependencies = false; see ModelStructure");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents;
    (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    return not_provided(c, "fmi3GetVariableDependencies",
                        "providesPerElementDependencies = false; see ModelStructure");
}

/* ------------------------------------------------------------------ FMU state */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    if (FMUState == NULL) {
        fmu_log_error(inst, "fmi3GetFMUState: FMUState is NULL; the call had no effect");
        return fmi3Error;
    }
    SavedState *st = (SavedState *)(*FMUState != NULL ? *FMUState : malloc(sizeof(SavedState)));
    if (st == NULL) {
        fmu_log_error(inst, "fmi3GetFMUState: out of memory");
        return fmi3Error;
    }
    if (*FMUState != NULL && st->magic != STATE_MAGIC) {
        fmu_log_error(inst, "fmi3GetFMUState: *FMUState is not a state of this FMU (pass NULL "
                      "for a new one); the call had no effect");
        return fmi3Error;
    }
    save_state(inst, st);
    *FMUState = (fmi3FMUState)st;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    const SavedState *st = (const SavedState *)FMUState;
    if (st == NULL || st->magic != STATE_MAGIC) {
        fmu_log_error(inst, "fmi3SetFMUState: %s; the state is unchanged",
                      st == NULL ? "FMUState is NULL" : "not an FMU state of this FMU");
        return fmi3Error;
    }
    restore_state(inst, st);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    if (FMUState == NULL) {
        fmu_log_error(inst, "fmi3FreeFMUState: FMUState is NULL; the call had no effect");
        return fmi3Error;
    }
    SavedState *st = (SavedState *)*FMUState;
    if (st != NULL) {
        if (st->magic != STATE_MAGIC) {
            fmu_log_error(inst, "fmi3FreeFMUState: not an FMU state of this FMU; nothing freed");
            return fmi3Error;
        }
        st->magic = 0;
        free(st);
    }
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    const SavedState *st = (const SavedState *)FMUState;
    if (st == NULL || st->magic != STATE_MAGIC || size == NULL) {
        fmu_log_error(inst, "fmi3SerializedFMUStateSize: %s; the call had no effect",
                      size == NULL ? "size is NULL" : "not an FMU state of this FMU");
        return fmi3Error;
    }
    *size = serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    const SavedState *st = (const SavedState *)FMUState;
    if (st == NULL || st->magic != STATE_MAGIC || serializedState == NULL) {
        fmu_log_error(inst, "fmi3SerializeFMUState: %s; the call had no effect",
                      serializedState == NULL ? "the byte array is NULL"
                                              : "not an FMU state of this FMU");
        return fmi3Error;
    }
    if (size < serialized_size()) {
        fmu_log_error(inst, "fmi3SerializeFMUState: size %lu is below the state's %lu bytes; "
                      "the call had no effect", (unsigned long)size,
                      (unsigned long)serialized_size());
        return fmi3Error;
    }
    serialize_state(st, (unsigned char *)serializedState);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    if (FMUState == NULL) {
        fmu_log_error(inst, "fmi3DeserializeFMUState: FMUState is NULL; the call had no effect");
        return fmi3Error;
    }
    SavedState *st = (SavedState *)malloc(sizeof(SavedState));
    if (st == NULL) {
        fmu_log_error(inst, "fmi3DeserializeFMUState: out of memory");
        return fmi3Error;
    }
    char why[512];
    if (deserialize_state((const unsigned char *)serializedState, size, st, why, sizeof why)) {
        free(st);
        fmu_log_error(inst, "fmi3DeserializeFMUState: %s; the call had no effect", why);
        return fmi3Error;
    }
    if (*FMUState != NULL && ((SavedState *)*FMUState)->magic == STATE_MAGIC) {
        memcpy(*FMUState, st, sizeof *st);
        free(st);
    } else {
        *FMUState = (fmi3FMUState)st;
    }
    return fmi3OK;
}

/* ------------------------------------------------------------------ what this FMU lacks */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return not_provided(c, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives = "
                        "false");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return not_provided(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives = false");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return not_provided(c, "fmi3EnterConfigurationMode", "no structural parameters");
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return not_provided(c, "fmi3ExitConfigurationMode", "no structural parameters");
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return not_provided(c, "fmi3GetIntervalDecimal", "no clocks");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return not_provided(c, "fmi3GetIntervalFraction", "no clocks");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return not_provided(c, "fmi3GetShiftDecimal", "no clocks");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return not_provided(c, "fmi3GetShiftFraction", "no clocks");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr, (void)nvr, (void)intervals;
    return not_provided(c, "fmi3SetIntervalDecimal", "no clocks");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return not_provided(c, "fmi3SetIntervalFraction", "no clocks");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return not_provided(c, "fmi3SetShiftDecimal", "no clocks");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return not_provided(c, "fmi3SetShiftFraction", "no clocks");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    return not_provided(c, "fmi3EvaluateDiscreteStates", "hasEventMode = false");
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate, (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged, (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined, (void)nextEventTime;
    return not_provided(c, "fmi3UpdateDiscreteStates", "hasEventMode = false");
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    return not_provided(c, "fmi3EnterContinuousTimeMode", "co-simulation only");
}
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return not_provided(c, "fmi3CompletedIntegratorStep", "co-simulation only");
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    (void)time;
    return not_provided(c, "fmi3SetTime", "co-simulation only");
}
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates, (void)nContinuousStates;
    return not_provided(c, "fmi3SetContinuousStates", "co-simulation only");
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives, (void)nContinuousStates;
    return not_provided(c, "fmi3GetContinuousStateDerivatives", "co-simulation only");
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators, (void)nEventIndicators;
    return not_provided(c, "fmi3GetEventIndicators", "co-simulation only");
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates, (void)nContinuousStates;
    return not_provided(c, "fmi3GetContinuousStates", "co-simulation only");
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals, (void)nContinuousStates;
    return not_provided(c, "fmi3GetNominalsOfContinuousStates", "co-simulation only");
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    (void)nEventIndicators;
    return not_provided(c, "fmi3GetNumberOfEventIndicators", "co-simulation only");
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    (void)nContinuousStates;
    return not_provided(c, "fmi3GetNumberOfContinuousStates", "co-simulation only");
}
fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    return not_provided(c, "fmi3EnterStepMode", "hasEventMode = false: fmi3ExitInitializationMode "
                        "enters Step Mode");
}
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return not_provided(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder = 0");
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    return not_provided(c, "fmi3ActivateModelPartition", "co-simulation only");
}

/* ------------------------------------------------------------------ co-simulation */
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *inst = live(c);
    if (inst == NULL) return fmi3Error;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL) {
        fmu_log_error(inst, "fmi3DoStep: %s is NULL; the call had no effect",
                      eventHandlingNeeded == NULL   ? "eventHandlingNeeded"
                      : terminateSimulation == NULL ? "terminateSimulation"
                      : earlyReturn == NULL         ? "earlyReturn"
                                                    : "lastSuccessfulTime");
        return fmi3Error;
    }
    *eventHandlingNeeded = false; /* no events */
    *terminateSimulation = false; /* the FMU never ends a simulation by itself */
    *earlyReturn = false;         /* every accepted step is whole */
    fmi3Status result;
    if (inst->phase != PHASE_STEP) {
        char a[32];
        const char *why = inst->phase == PHASE_TERMINATED ? "the instance is terminated"
                          : inst->phase == PHASE_FAILED
                              ? (inst->failed[0] ? inst->failed : "initialization failed")
                              : "fmi3ExitInitializationMode was not called";
        fmu_log_discard(inst, "step at t = %s refused: %s",
                        fmt_real(a, currentCommunicationPoint), why);
        result = fmi3Discard;
    } else {
        int status = do_step(inst, currentCommunicationPoint, communicationStepSize);
        result = status == MODEL_OK ? fmi3OK : status == MODEL_DISCARD ? fmi3Discard : fmi3Error;
    }
    *lastSuccessfulTime = inst->last_time;
    return result;
}
