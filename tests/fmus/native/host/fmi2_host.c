/* A small FMI 2.0 co-simulation host in C99: loads the FMUs a plan file names, couples them
 * with the project master's algorithm (Jacobi, t_k = t0 + k h from the step counter, the
 * initialisation passes) and writes the recorded outputs as CSV with 17 digits.
 *
 *   fmi2_host PLAN.txt OUT.csv
 *
 * The plan (written by tests/fmus/native/host_plan.py from a bound scenario), one directive a
 * line, fields separated by a tab:
 *   fmu     NAME  BINARY  UNZIPPED_DIR  GUID   instantiate (component order = plan order)
 *   start   NAME  TYPE(R|I|B)  VR  VALUE        a start value, set before initialisation
 *   connect SRC  SRC_VR  DST  DST_VR             a Real connection
 *   record  NAME  VR  COLUMN                     a recorded Real output
 *   time    T0  H  N_STEPS  EVERY                the time grid and the recording interval
 * Exit status 0 on success, 1 with a message on the first failing call. It loads the FMUs with
 * the platform's loader (dlopen, LoadLibrary) and needs nothing else: no Python, no preload. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Library;
static Library open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(Library lib, const char *name) { return (void *)GetProcAddress(lib, name); }
#else
#include <dlfcn.h>
typedef void *Library;
static Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(Library lib, const char *name) { return dlsym(lib, name); }
#endif

#include "fmi2Functions.h"

#define MAX_FMUS 16
#define MAX_LINKS 512
#define MAX_COLUMNS 512
#define MAX_STARTS 2048

typedef struct {
    char name[64];
    Library lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} Fmu;

typedef struct { int src, dst; fmi2ValueReference src_vr, dst_vr; } Link;
typedef struct { int fmu; char type; fmi2ValueReference vr; double value; } Start;
typedef struct { int fmu; fmi2ValueReference vr; char name[128]; } Column;

static Fmu fmus[MAX_FMUS];
static int n_fmus;
static Link links[MAX_LINKS];
static int n_links;
static Start starts[MAX_STARTS];
static int n_starts;
static Column columns[MAX_COLUMNS];
static int n_columns;
static double link_value[MAX_LINKS];

static void die(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "fmi2_host: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(1);
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    if (status >= fmi2Warning)
        fprintf(stderr, "[%s] %s %d %s\n", instance ? instance : "?", category ? category : "",
                (int)status, message ? message : "");
}

static int find(const char *name) {
    for (int i = 0; i < n_fmus; ++i)
        if (strcmp(fmus[i].name, name) == 0) return i;
    die("unknown component %s in the plan", name);
    return -1;
}

static void *need(Fmu *f, const char *name) {
    void *p = symbol(f->lib, name);
    if (p == NULL) die("%s: the binary does not export %s", f->name, name);
    return p;
}

static void check(const Fmu *f, const char *call, fmi2Status s) {
    if (s > fmi2Warning) die("%s: %s returned status %d", f->name, call, (int)s);
}

static char *field(char **cursor) {
    char *s = *cursor;
    if (s == NULL) return NULL;
    char *tab = strchr(s, '\t');
    if (tab != NULL) {
        *tab = '\0';
        *cursor = tab + 1;
    } else {
        *cursor = NULL;
    }
    return s;
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: fmi2_host PLAN.txt OUT.csv\n");
        return 2;
    }
    FILE *plan = fopen(argv[1], "r");
    if (plan == NULL) die("cannot open the plan %s", argv[1]);
    static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    double t0 = 0.0, h = 0.0;
    long n_steps = 0, every = 1;
    char line[8192];
    while (fgets(line, sizeof line, plan) != NULL) {
        line[strcspn(line, "\r\n")] = '\0';
        char *cur = line;
        char *kind = field(&cur);
        if (kind == NULL || kind[0] == '\0' || kind[0] == '#') continue;
        if (strcmp(kind, "fmu") == 0) {
            if (n_fmus == MAX_FMUS) die("more than %d FMUs", MAX_FMUS);
            Fmu *f = &fmus[n_fmus];
            char *name = field(&cur), *binary = field(&cur), *dir = field(&cur),
                 *guid = field(&cur);
            if (guid == NULL) die("fmu line without name, binary, folder and GUID");
            snprintf(f->name, sizeof f->name, "%s", name);
            f->lib = open_library(binary);
            if (f->lib == NULL) die("%s: cannot load %s", name, binary);
            f->instantiate = (fmi2InstantiateTYPE *)need(f, "fmi2Instantiate");
            f->setup_experiment = (fmi2SetupExperimentTYPE *)need(f, "fmi2SetupExperiment");
            f->enter_init = (fmi2EnterInitializationModeTYPE *)need(f, "fmi2EnterInitializationMode");
            f->exit_init = (fmi2ExitInitializationModeTYPE *)need(f, "fmi2ExitInitializationMode");
            f->set_real = (fmi2SetRealTYPE *)need(f, "fmi2SetReal");
            f->set_integer = (fmi2SetIntegerTYPE *)need(f, "fmi2SetInteger");
            f->set_boolean = (fmi2SetBooleanTYPE *)need(f, "fmi2SetBoolean");
            f->get_real = (fmi2GetRealTYPE *)need(f, "fmi2GetReal");
            f->do_step = (fmi2DoStepTYPE *)need(f, "fmi2DoStep");
            f->terminate = (fmi2TerminateTYPE *)need(f, "fmi2Terminate");
            f->free_instance = (fmi2FreeInstanceTYPE *)need(f, "fmi2FreeInstance");
            char uri[4200];
            snprintf(uri, sizeof uri, "file:///%s/resources", dir[0] == '/' ? dir + 1 : dir);
            f->c = f->instantiate(name, fmi2CoSimulation, guid, uri, &callbacks, fmi2False,
                                  fmi2False);
            if (f->c == NULL) die("%s: fmi2Instantiate returned NULL", name);
            ++n_fmus;
        } else if (strcmp(kind, "start") == 0) {
            if (n_starts == MAX_STARTS) die("more than %d start values", MAX_STARTS);
            Start *s = &starts[n_starts++];
            char *name = field(&cur), *type = field(&cur), *vr = field(&cur), *v = field(&cur);
            if (v == NULL) die("start line without name, type, vr and value");
            s->fmu = find(name);
            s->type = type[0];
            s->vr = (fmi2ValueReference)strtoul(vr, NULL, 10);
            s->value = strtod(v, NULL);
        } else if (strcmp(kind, "connect") == 0) {
            if (n_links == MAX_LINKS) die("more than %d connections", MAX_LINKS);
            Link *l = &links[n_links++];
            char *src = field(&cur), *svr = field(&cur), *dst = field(&cur), *dvr = field(&cur);
            if (dvr == NULL) die("connect line without src, src vr, dst and dst vr");
            l->src = find(src);
            l->dst = find(dst);
            l->src_vr = (fmi2ValueReference)strtoul(svr, NULL, 10);
            l->dst_vr = (fmi2ValueReference)strtoul(dvr, NULL, 10);
        } else if (strcmp(kind, "record") == 0) {
            if (n_columns == MAX_COLUMNS) die("more than %d columns", MAX_COLUMNS);
            Column *col = &columns[n_columns++];
            char *name = field(&cur), *vr = field(&cur), *label = field(&cur);
            if (label == NULL) die("record line without name, vr and column");
            col->fmu = find(name);
            col->vr = (fmi2ValueReference)strtoul(vr, NULL, 10);
            snprintf(col->name, sizeof col->name, "%s", label);
        } else if (strcmp(kind, "time") == 0) {
            char *a = field(&cur), *b = field(&cur), *c = field(&cur), *d = field(&cur);
            if (d == NULL) die("time line without t0, h, steps and every");
            t0 = strtod(a, NULL);
            h = strtod(b, NULL);
            n_steps = strtol(c, NULL, 10);
            every = strtol(d, NULL, 10);
        } else {
            die("unknown plan directive %s", kind);
        }
    }
    fclose(plan);
    if (!(h > 0.0) || n_steps < 1 || every < 1) die("the plan has no valid time line");

    FILE *out = fopen(argv[2], "w");
    if (out == NULL) die("cannot write %s", argv[2]);
    double stop = t0 + (double)n_steps * h;
    for (int i = 0; i < n_fmus; ++i)
        check(&fmus[i], "fmi2SetupExperiment",
              fmus[i].setup_experiment(fmus[i].c, fmi2False, 0.0, t0, fmi2True, stop));
    for (int k = 0; k < n_starts; ++k) {
        Start *s = &starts[k];
        Fmu *f = &fmus[s->fmu];
        if (s->type == 'R') {
            check(f, "fmi2SetReal", f->set_real(f->c, &s->vr, 1, &s->value));
        } else if (s->type == 'I') {
            fmi2Integer x = (fmi2Integer)s->value;
            check(f, "fmi2SetInteger", f->set_integer(f->c, &s->vr, 1, &x));
        } else {
            fmi2Boolean x = s->value != 0.0 ? fmi2True : fmi2False;
            check(f, "fmi2SetBoolean", f->set_boolean(f->c, &s->vr, 1, &x));
        }
    }
    for (int i = 0; i < n_fmus; ++i)
        check(&fmus[i], "fmi2EnterInitializationMode", fmus[i].enter_init(fmus[i].c));
    /* as many passes as components, so a chain of any order settles */
    for (int pass = 0; pass < n_fmus; ++pass) {
        for (int l = 0; l < n_links; ++l) {
            Fmu *f = &fmus[links[l].src];
            check(f, "fmi2GetReal", f->get_real(f->c, &links[l].src_vr, 1, &link_value[l]));
        }
        for (int l = 0; l < n_links; ++l) {
            Fmu *f = &fmus[links[l].dst];
            check(f, "fmi2SetReal", f->set_real(f->c, &links[l].dst_vr, 1, &link_value[l]));
        }
    }
    for (int i = 0; i < n_fmus; ++i)
        check(&fmus[i], "fmi2ExitInitializationMode", fmus[i].exit_init(fmus[i].c));

    fprintf(out, "time");
    for (int j = 0; j < n_columns; ++j) fprintf(out, ",%s", columns[j].name);
    fprintf(out, "\n");
    for (long k = 0; k <= n_steps; ++k) {
        double t = t0 + (double)k * h;
        for (int l = 0; l < n_links; ++l) {
            Fmu *f = &fmus[links[l].src];
            check(f, "fmi2GetReal", f->get_real(f->c, &links[l].src_vr, 1, &link_value[l]));
        }
        if (k % every == 0) {
            fprintf(out, "%.17g", t);
            for (int j = 0; j < n_columns; ++j) {
                Fmu *f = &fmus[columns[j].fmu];
                double y;
                check(f, "fmi2GetReal", f->get_real(f->c, &columns[j].vr, 1, &y));
                fprintf(out, ",%.17g", y);
            }
            fprintf(out, "\n");
        }
        if (k == n_steps) break;
        for (int l = 0; l < n_links; ++l) { /* Jacobi: everyone sees the outputs at t_k */
            Fmu *f = &fmus[links[l].dst];
            check(f, "fmi2SetReal", f->set_real(f->c, &links[l].dst_vr, 1, &link_value[l]));
        }
        for (int i = 0; i < n_fmus; ++i)
            check(&fmus[i], "fmi2DoStep", fmus[i].do_step(fmus[i].c, t, h, fmi2True));
    }
    for (int i = 0; i < n_fmus; ++i) {
        check(&fmus[i], "fmi2Terminate", fmus[i].terminate(fmus[i].c));
        fmus[i].free_instance(fmus[i].c);
    }
    fclose(out);
    return 0;
}
