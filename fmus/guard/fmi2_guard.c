/* The FMI 2.0 co-simulation entry points of a remus-cosim FMU of the python kind.
 *
 * pythonfmu 0.7.0's runtime (the FMU's <Model>_pythonfmu.so next to this
 * library) trusts what a host passes: a resource location that does not lead
 * to the FMU's resources makes its fmi2Instantiate call a NULL class (the
 * host's process dies), a URI form other than file:///abs is misread, another
 * FMU's resources are loaded as if they were this FMU's (it never looks at the
 * GUID), invalid UTF-8 given to fmi2SetString is a Python exception it turns
 * into fmi2Fatal and a crash at exit, and it answers fmi2OK for every call the
 * model refuses (it has no way to map a refusal to fmi2Error). This library is
 * what the host loads: it checks the arguments, refuses what the runtime
 * cannot survive with a log line saying what and where, and forwards the rest.
 * The model logs every refusal at fmi2Error (fmus/base.py); a set or a step
 * during which it did so answers fmi2Error here, as FMI 2.0 asks.
 *
 * Built by fmus/build.py with MODEL_IDENTIFIER, MODEL_GUID and SLAVE_MODULE
 * defined (the model's name, its GUID and the slave module named by
 * resources/slavemodule.txt).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#ifndef MODEL_IDENTIFIER
#error "MODEL_IDENTIFIER must be defined"
#endif

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime,
               fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status,
                                   fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

/* One instance: the runtime's component and the callbacks handed to it. */
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;    /* the host's callbacks */
    fmi2CallbackFunctions mine;    /* what the runtime gets: our logger, this instance */
    int host_logging;              /* loggingOn as the host set it */
    fmi2Status worst;              /* worst status the model logged during the current call */
    char name[256];
} Guard;

/* ------------------------------------------------------------------ the runtime */
static void *runtime;

static void *runtime_symbol(const char *name)
{
    if (!runtime) {
        Dl_info info;
        char path[4096];
        if (!dladdr((void *)&runtime_symbol, &info) || !info.dli_fname)
            return NULL;
        const char *slash = strrchr(info.dli_fname, '/');
        int dir = slash ? (int)(slash - info.dli_fname) : 0;
        if (snprintf(path, sizeof path, "%.*s%s" MODEL_IDENTIFIER "_pythonfmu.so", dir,
                     info.dli_fname, slash ? "/" : "") >= (int)sizeof path)
            return NULL;
        /* never closed: pythonfmu's runtime keeps a thread that owns the interpreter */
        runtime = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!runtime)
            return NULL;
    }
    return dlsym(runtime, name);
}

/* ------------------------------------------------------------------ logging */
static void guard_log(const fmi2CallbackFunctions *cb, const char *instance, fmi2Status s,
                      const char *fmt, ...)
{
    char msg[6000];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    /* hosts take the message as a printf format (FMI 2.0): no conversion may be left */
    for (char *p = msg; (p = strchr(p, '%')) != NULL; p++)
        *p = '?';
    if (cb && cb->logger)
        cb->logger(cb->componentEnvironment, instance ? instance : "", s, "logStatusError", msg);
    else
        fprintf(stderr, "%s: %s\n", instance ? instance : MODEL_IDENTIFIER, msg);
}

/* The runtime's logger: note the worst status, pass the message on. The runtime
 * always logs (it drops every message otherwise); debug messages reach the host
 * only with logging on, warnings and errors always. */
static void runtime_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status s,
                           fmi2String category, fmi2String message, ...)
{
    Guard *g = (Guard *)env;
    if (!g)
        return;
    if (s > g->worst && s <= fmi2Fatal)
        g->worst = s;
    if ((g->host_logging || s >= fmi2Warning) && g->host.logger)
        g->host.logger(g->host.componentEnvironment, instance, s, category,
                       message ? message : "");  /* as the runtime passes it */
}

/* ------------------------------------------------------------------ resource location */
static int hexval(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The local folder a resource location names (file:///p, file:/p, file://localhost/p,
 * or a plain absolute path), percent-decoded, without a trailing slash; NULL with
 * *why set when it names none. */
static char *resource_folder(const char *loc, const char **why)
{
    const char *p = loc;
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "///", 3) == 0)
            p += 2;
        else if (strncmp(p, "//localhost/", 12) == 0)
            p += 11;
        else if (strncmp(p, "//", 2) == 0) {
            *why = "it names a host other than localhost";
            return NULL;
        }
    } else if (p[0] != '/') {
        *why = "it is neither a file URI nor an absolute path";
        return NULL;
    }
    if (p[0] != '/') {
        *why = "it is not an absolute path";
        return NULL;
    }
    size_t n = strlen(p);
    char *out = malloc(n + 1);
    if (!out) {
        *why = "out of memory";
        return NULL;
    }
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {
        if (p[i] == '%') {
            int hi = i + 2 < n ? hexval((unsigned char)p[i + 1]) : -1;
            int lo = hi >= 0 ? hexval((unsigned char)p[i + 2]) : -1;
            if (hi < 0 || lo < 0 || (hi == 0 && lo == 0)) {
                free(out);
                *why = "it has an invalid percent escape";
                return NULL;
            }
            out[j++] = (char)(hi * 16 + lo);
            i += 2;
        } else if (p[i] == '?' || p[i] == '#') {
            break;
        } else {
            out[j++] = p[i];
        }
    }
    while (j > 1 && out[j - 1] == '/')
        j--;
    out[j] = '\0';
    if (strstr(out, "%20")) {  /* the runtime would turn it into a space */
        free(out);
        *why = "its folder name contains \"%20\", which pythonfmu's runtime misreads";
        return NULL;
    }
    return out;
}

static int regular_file(const char *dir, const char *name)
{
    char path[4096];
    struct stat st;
    if (snprintf(path, sizeof path, "%s/%s", dir, name) >= (int)sizeof path)
        return 0;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* Why the folder is not this FMU's resources (NULL if it is). */
static const char *not_our_resources(const char *dir, char *other, size_t other_size)
{
    struct stat st;
    char path[4096];
    if (stat(dir, &st) != 0)
        return "the folder does not exist";
    if (!S_ISDIR(st.st_mode))
        return "it is not a folder";
    if (!regular_file(dir, "slavemodule.txt")) {
        if (snprintf(path, sizeof path, "%s/resources", dir) < (int)sizeof path
                && regular_file(path, "slavemodule.txt"))
            return "it is the FMU's root folder, not its resources/ folder";
        return "it has no slavemodule.txt (not the resources/ folder of an FMU)";
    }
    snprintf(path, sizeof path, "%s/slavemodule.txt", dir);
    FILE *f = fopen(path, "rb");
    if (!f)
        return "its slavemodule.txt cannot be read";
    size_t n = fread(other, 1, other_size - 1, f);
    fclose(f);
    other[n] = '\0';
    while (n > 0 && (other[n - 1] == '\n' || other[n - 1] == '\r' || other[n - 1] == ' '))
        other[--n] = '\0';
    if (strcmp(other, SLAVE_MODULE) != 0)
        return "they are another FMU's resources";
    if (snprintf(path, sizeof path, "%s.py", SLAVE_MODULE) >= (int)sizeof path
            || !regular_file(dir, path))
        return "the slave module " SLAVE_MODULE ".py is missing";
    return NULL;
}

/* ------------------------------------------------------------------ UTF-8 */
static int valid_utf8(const unsigned char *s)
{
    while (*s) {
        unsigned c = *s++;
        int more;
        unsigned min;
        if (c < 0x80) continue;
        else if ((c & 0xE0) == 0xC0) { more = 1; min = 0x80; c &= 0x1F; }
        else if ((c & 0xF0) == 0xE0) { more = 2; min = 0x800; c &= 0x0F; }
        else if ((c & 0xF8) == 0xF0) { more = 3; min = 0x10000; c &= 0x07; }
        else return 0;
        for (int k = 0; k < more; k++) {
            if ((*s & 0xC0) != 0x80) return 0;
            c = (c << 6) | (*s++ & 0x3F);
        }
        if (c < min || c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF)) return 0;
    }
    return 1;
}

/* ------------------------------------------------------------------ life cycle */
typedef fmi2Component (*instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                       const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                     fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                     const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const char *name = instanceName ? instanceName : "";
    const char *why = NULL;
    char other[512] = "";
    if (!instanceName || !*instanceName) {
        guard_log(functions, name, fmi2Error, MODEL_IDENTIFIER ": fmi2Instantiate: the "
                  "instance name is empty; nothing was instantiated");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        guard_log(functions, name, fmi2Error, MODEL_IDENTIFIER ": fmi2Instantiate: only "
                  "co-simulation is supported (fmuType = %d); nothing was instantiated",
                  (int)fmuType);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        guard_log(functions, name, fmi2Error, MODEL_IDENTIFIER ": fmi2Instantiate: GUID %s "
                  "is not this FMU's (" MODEL_GUID "): the modelDescription.xml the host read "
                  "is not this binary's; nothing was instantiated", fmuGUID ? fmuGUID : "NULL");
        return NULL;
    }
    if (!fmuResourceLocation) {
        guard_log(functions, name, fmi2Error, MODEL_IDENTIFIER ": fmi2Instantiate: no "
                  "resource location (NULL); nothing was instantiated");
        return NULL;
    }
    char *dir = resource_folder(fmuResourceLocation, &why);
    if (dir)
        why = not_our_resources(dir, other, sizeof other);
    if (why) {
        guard_log(functions, name, fmi2Error, MODEL_IDENTIFIER ": fmi2Instantiate: resource "
                  "location '%s' does not lead to this FMU's resources: %s%s%s%s; nothing was "
                  "instantiated", fmuResourceLocation, why, *other ? " (slavemodule.txt names " : "",
                  other, *other ? ", this FMU is " SLAVE_MODULE ")" : "");
        free(dir);
        return NULL;
    }
    instantiate_t inst = (instantiate_t)runtime_symbol("fmi2Instantiate");
    if (!inst) {
        guard_log(functions, name, fmi2Error, MODEL_IDENTIFIER ": fmi2Instantiate: cannot "
                  "load the runtime " MODEL_IDENTIFIER "_pythonfmu.so next to this binary: %s",
                  dlerror());
        free(dir);
        return NULL;
    }
    Guard *g = calloc(1, sizeof *g);
    char *uri = malloc(strlen(dir) + 8);
    if (!g || !uri) {
        free(g); free(uri); free(dir);
        return NULL;
    }
    strcpy(uri, "file://");
    strcat(uri, dir);
    free(dir);
    if (functions)
        g->host = *functions;
    g->mine = g->host;
    g->mine.logger = runtime_logger;
    g->mine.componentEnvironment = g;
    g->host_logging = loggingOn;
    snprintf(g->name, sizeof g->name, "%s", name);
    g->inner = inst(instanceName, fmuType, fmuGUID, uri, &g->mine, visible, 1);
    free(uri);
    if (!g->inner) {
        free(g);
        return NULL;
    }
    return g;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Guard *g = (Guard *)c;
    if (!g)
        return;
    void (*f)(fmi2Component) = (void (*)(fmi2Component))runtime_symbol("fmi2FreeInstance");
    if (f)
        f(g->inner);
    free(g);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                                      const fmi2String categories[])
{
    (void)n; (void)categories;
    Guard *g = (Guard *)c;
    if (!g)
        return fmi2Error;
    g->host_logging = loggingOn;  /* the runtime keeps logging: refusals must be seen */
    return fmi2OK;
}

/* The model refuses a call by logging at fmi2Error. For the calls that change its
 * values or its time (fmi2Set<Type>, fmi2DoStep) that is the call's status: a value
 * it did not take, a step it did not make. The other calls keep the runtime's answer
 * (docs/fmus.md): a failed initialisation answers fmi2OK with NaN outputs and every
 * later step refused, a state it cannot restore leaves the state as it was. */
static int escalates(const char *call)
{
    return strcmp(call, "fmi2DoStep") == 0 || strcmp(call, "fmi2SetReal") == 0
        || strcmp(call, "fmi2SetInteger") == 0 || strcmp(call, "fmi2SetBoolean") == 0
        || strcmp(call, "fmi2SetString") == 0;
}

/* Forward a call; fmi2Error if it escalates and the model logged an error meanwhile. */
#define FORWARD(ret_name, params, args)                                                    \
    EXPORT fmi2Status ret_name params                                                      \
    {                                                                                      \
        Guard *g = (Guard *)c;                                                             \
        if (!g)                                                                            \
            return fmi2Error;                                                              \
        fmi2Status (*f) params = (fmi2Status (*) params)runtime_symbol(#ret_name);         \
        if (!f)                                                                            \
            return fmi2Error;                                                              \
        g->worst = fmi2OK;                                                                 \
        fmi2Status st_ = f args;                                                             \
        if (g->worst >= fmi2Error && st_ < fmi2Error && escalates(#ret_name))                \
            st_ = fmi2Error;                                                                 \
        return st_;                                                                         \
    }

#define C_INNER g->inner

FORWARD(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
        fmi2Real start, fmi2Boolean stopDef, fmi2Real stop),
        (C_INNER, tolDef, tol, start, stopDef, stop))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (C_INNER))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (C_INNER))
FORWARD(fmi2Terminate, (fmi2Component c), (C_INNER))
FORWARD(fmi2Reset, (fmi2Component c), (C_INNER))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (C_INNER, s))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (C_INNER, s))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (C_INNER, s))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n),
        (C_INNER, s, n))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte *b, size_t n),
        (C_INNER, s, b, n))
FORWARD(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte *b, size_t n,
        fmi2FMUstate *s), (C_INNER, b, n, s))
FORWARD(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference *u,
        size_t nu, const fmi2ValueReference *z, size_t nz, const fmi2Real *du, fmi2Real *dz),
        (C_INNER, u, nu, z, nz, du, dz))
FORWARD(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference *vr,
        size_t n, const fmi2Integer *order, const fmi2Real *v), (C_INNER, vr, n, order, v))
FORWARD(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference *vr,
        size_t n, const fmi2Integer *order, fmi2Real *v), (C_INNER, vr, n, order, v))
FORWARD(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior),
        (C_INNER, t, h, noSetPrior))
FORWARD(fmi2CancelStep, (fmi2Component c), (C_INNER))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *v),
        (C_INNER, k, v))
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real *v),
        (C_INNER, k, v))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v),
        (C_INNER, k, v))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v),
        (C_INNER, k, v))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *v),
        (C_INNER, k, v))

/* get/set: nothing to do for nvr = 0 (valid, and the arrays may be NULL then); NULL
 * arrays otherwise are refused before they reach the runtime */
#define VALUES(fn, vtype)                                                                \
    EXPORT fmi2Status fn(fmi2Component c, const fmi2ValueReference *vr, size_t n,        \
                           vtype v)                                                        \
    {                                                                                      \
        Guard *g = (Guard *)c;                                                             \
        if (!g)                                                                            \
            return fmi2Error;                                                              \
        if (n == 0)                                                                        \
            return fmi2OK;                                                                 \
        if (!vr || !v) {                                                                   \
            guard_log(&g->host, g->name, fmi2Error, #fn ": %zu values but a NULL "       \
                      "array; the call had no effect", n);                                 \
            return fmi2Error;                                                              \
        }                                                                                  \
        fmi2Status (*f)(fmi2Component, const fmi2ValueReference *, size_t, vtype) =        \
            (fmi2Status (*)(fmi2Component, const fmi2ValueReference *, size_t, vtype))     \
            runtime_symbol(#fn);                                                           \
        if (!f)                                                                            \
            return fmi2Error;                                                              \
        g->worst = fmi2OK;                                                                 \
        fmi2Status st_ = f(g->inner, vr, n, v);                                              \
        if (g->worst >= fmi2Error && st_ < fmi2Error && escalates(#fn))                      \
            st_ = fmi2Error;                                                                 \
        return st_;                                                                         \
    }

VALUES(fmi2GetReal, fmi2Real *)
VALUES(fmi2GetInteger, fmi2Integer *)
VALUES(fmi2GetBoolean, fmi2Boolean *)
VALUES(fmi2GetString, fmi2String *)
VALUES(fmi2SetReal, const fmi2Real *)
VALUES(fmi2SetInteger, const fmi2Integer *)
VALUES(fmi2SetBoolean, const fmi2Boolean *)

static fmi2Status fwd_fmi2SetString(fmi2Component c, const fmi2ValueReference *vr, size_t n,
                                    const fmi2String *v)
{
    Guard *g = (Guard *)c;
    fmi2Status (*f)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2String *) =
        (fmi2Status (*)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2String *))
        runtime_symbol("fmi2SetString");
    if (!f)
        return fmi2Error;
    for (size_t i = 0; i < n; i++) {
        if (!v[i] || !valid_utf8((const unsigned char *)v[i])) {
            guard_log(&g->host, g->name, fmi2Error, "fmi2SetString: the value for value "
                      "reference %u is %s; the call had no effect", vr[i],
                      v[i] ? "not valid UTF-8" : "NULL");
            return fmi2Error;
        }
    }
    g->worst = fmi2OK;
    fmi2Status s = f(g->inner, vr, n, v);
    if (g->worst >= fmi2Error && s < fmi2Error)
        s = fmi2Error;
    return s;
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference *vr, size_t n,
                                const fmi2String *v)
{
    Guard *g = (Guard *)c;
    if (!g)
        return fmi2Error;
    if (n == 0)
        return fmi2OK;
    if (!vr || !v) {
        guard_log(&g->host, g->name, fmi2Error, "fmi2SetString: %zu values but a NULL "
                  "array; the call had no effect", n);
        return fmi2Error;
    }
    return fwd_fmi2SetString(c, vr, n, v);
}
