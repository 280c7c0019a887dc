/* The FMI 3.0 twin of the FMI 2.0 host next to it: the same plan file, algorithm and CSV,
 * through the FMI 3.0 co-simulation calls (fmi3InstantiateCoSimulation without Event Mode,
 * the experiment given to fmi3EnterInitializationMode, fmi3DoStep with its out-arguments).
 *
 *   fmi3_host PLAN.txt OUT.csv
 *
 * The plan's fmu lines name the FMI 3.0 binary and the instantiation token. Exit status 0 on
 * success, 1 with a message on the first failing call, or on a step that returns early, asks
 * for event handling or ends elsewhere than t + h (these FMUs never do). */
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

/* the standard header declares two callbacks with () parameter lists */
#if defined(__GNUC__) || defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wstrict-prototypes"
#endif
#include "fmi3Functions.h"
#if defined(__GNUC__) || defined(__clang__)
#pragma GCC diagnostic pop
#endif

#define MAX_FMUS 16
#define MAX_LINKS 512
#define MAX_COLUMNS 512
#define MAX_STARTS 2048

typedef struct {
    char name[64];
    Library lib;
    fmi3Instance c;
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3EnterInitializationModeTYPE *enter_init;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3SetFloat64TYPE *set_real;
    fmi3SetInt32TYPE *set_integer;
    fmi3SetBooleanTYPE *set_boolean;
    fmi3GetFloat64TYPE *get_real;
    fmi3DoStepTYPE *do_step;
    fmi3TerminateTYPE *terminate;
    fmi3FreeInstanceTYPE *free_instance;
} Fmu;

typedef struct { int src, dst; fmi3ValueReference src_vr, dst_vr; } Link;
typedef struct { int fmu; char type; fmi3ValueReference vr; double value; } Start;
typedef struct { int fmu; fmi3ValueReference vr; char name[128]; } Column;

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
    fprintf(stderr, "fmi3_host: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(1);
}

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    if (status >= fmi3Warning)
        fprintf(stderr, "%s %d %s\n", category ? category : "", (int)status,
                message ? message : "");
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

static void check(const Fmu *f, const char *call, fmi3Status s) {
    if (s > fmi3Warning) die("%s: %s returned status %d", f->name, call, (int)s);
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
        fprintf(stderr, "usage: fmi3_host PLAN.txt OUT.csv\n");
        return 2;
    }
    FILE *plan = fopen(argv[1], "r");
    if (plan == NULL) die("cannot open the plan %s", argv[1]);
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
            f->instantiate =
                (fmi3InstantiateCoSimulationTYPE *)need(f, "fmi3InstantiateCoSimulation");
            f->enter_init = (fmi3EnterInitializationModeTYPE *)need(f, "fmi3EnterInitializationMode");
            f->exit_init = (fmi3ExitInitializationModeTYPE *)need(f, "fmi3ExitInitializationMode");
            f->set_real = (fmi3SetFloat64TYPE *)need(f, "fmi3SetFloat64");
            f->set_integer = (fmi3SetInt32TYPE *)need(f, "fmi3SetInt32");
            f->set_boolean = (fmi3SetBooleanTYPE *)need(f, "fmi3SetBoolean");
            f->get_real = (fmi3GetFloat64TYPE *)need(f, "fmi3GetFloat64");
            f->do_step = (fmi3DoStepTYPE *)need(f, "fmi3DoStep");
            f->terminate = (fmi3TerminateTYPE *)need(f, "fmi3Terminate");
            f->free_instance = (fmi3FreeInstanceTYPE *)need(f, "fmi3FreeInstance");
            char resources[4200]; /* FMI 3.0: a native path with a trailing separator */
            snprintf(resources, sizeof resources, "%s/resources/", dir);
            f->c = f->instantiate(name, guid, resources, false, false, false, false, NULL, 0,
                                  NULL, logger, NULL);
            if (f->c == NULL) die("%s: fmi3InstantiateCoSimulation returned NULL", name);
            ++n_fmus;
        } else if (strcmp(kind, "start") == 0) {
            if (n_starts == MAX_STARTS) die("more than %d start values", MAX_STARTS);
            Start *s = &starts[n_starts++];
            char *name = field(&cur), *type = field(&cur), *vr = field(&cur), *v = field(&cur);
            if (v == NULL) die("start line without name, type, vr and value");
            s->fmu = find(name);
            s->type = type[0];
            s->vr = (fmi3ValueReference)strtoul(vr, NULL, 10);
            s->value = strtod(v, NULL);
        } else if (strcmp(kind, "connect") == 0) {
            if (n_links == MAX_LINKS) die("more than %d connections", MAX_LINKS);
            Link *l = &links[n_links++];
            char *src = field(&cur), *svr = field(&cur), *dst = field(&cur), *dvr = field(&cur);
            if (dvr == NULL) die("connect line without src, src vr, dst and dst vr");
            l->src = find(src);
            l->dst = find(dst);
            l->src_vr = (fmi3ValueReference)strtoul(svr, NULL, 10);
            l->dst_vr = (fmi3ValueReference)strtoul(dvr, NULL, 10);
        } else if (strcmp(kind, "record") == 0) {
            if (n_columns == MAX_COLUMNS) die("more than %d columns", MAX_COLUMNS);
            Column *col = &columns[n_columns++];
            char *name = field(&cur), *vr = field(&cur), *label = field(&cur);
            if (label == NULL) die("record line without name, vr and column");
            col->fmu = find(name);
            col->vr = (fmi3ValueReference)strtoul(vr, NULL, 10);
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
    for (int k = 0; k < n_starts; ++k) {
        Start *s = &starts[k];
        Fmu *f = &fmus[s->fmu];
        if (s->type == 'R') {
            check(f, "fmi3SetFloat64", f->set_real(f->c, &s->vr, 1, &s->value, 1));
        } else if (s->type == 'I') {
            fmi3Int32 x = (fmi3Int32)s->value;
            check(f, "fmi3SetInt32", f->set_integer(f->c, &s->vr, 1, &x, 1));
        } else {
            fmi3Boolean x = s->value != 0.0;
            check(f, "fmi3SetBoolean", f->set_boolean(f->c, &s->vr, 1, &x, 1));
        }
    }
    for (int i = 0; i < n_fmus; ++i)
        check(&fmus[i], "fmi3EnterInitializationMode",
              fmus[i].enter_init(fmus[i].c, false, 0.0, t0, true, stop));
    /* as many passes as components, so a chain of any order settles */
    for (int pass = 0; pass < n_fmus; ++pass) {
        for (int l = 0; l < n_links; ++l) {
            Fmu *f = &fmus[links[l].src];
            check(f, "fmi3GetFloat64", f->get_real(f->c, &links[l].src_vr, 1, &link_value[l], 1));
        }
        for (int l = 0; l < n_links; ++l) {
            Fmu *f = &fmus[links[l].dst];
            check(f, "fmi3SetFloat64", f->set_real(f->c, &links[l].dst_vr, 1, &link_value[l], 1));
        }
    }
    for (int i = 0; i < n_fmus; ++i)
        check(&fmus[i], "fmi3ExitInitializationMode", fmus[i].exit_init(fmus[i].c));

    fprintf(out, "time");
    for (int j = 0; j < n_columns; ++j) fprintf(out, ",%s", columns[j].name);
    fprintf(out, "\n");
    for (long k = 0; k <= n_steps; ++k) {
        double t = t0 + (double)k * h;
        for (int l = 0; l < n_links; ++l) {
            Fmu *f = &fmus[links[l].src];
            check(f, "fmi3GetFloat64", f->get_real(f->c, &links[l].src_vr, 1, &link_value[l], 1));
        }
        if (k % every == 0) {
            fprintf(out, "%.17g", t);
            for (int j = 0; j < n_columns; ++j) {
                Fmu *f = &fmus[columns[j].fmu];
                double y;
                check(f, "fmi3GetFloat64", f->get_real(f->c, &columns[j].vr, 1, &y, 1));
                fprintf(out, ",%.17g", y);
            }
            fprintf(out, "\n");
        }
        if (k == n_steps) break;
        for (int l = 0; l < n_links; ++l) { /* Jacobi: everyone sees the outputs at t_k */
            Fmu *f = &fmus[links[l].dst];
            check(f, "fmi3SetFloat64", f->set_real(f->c, &links[l].dst_vr, 1, &link_value[l], 1));
        }
        for (int i = 0; i < n_fmus; ++i) {
            fmi3Boolean event = true, terminate = true, early = true;
            fmi3Float64 last = -1.0;
            check(&fmus[i], "fmi3DoStep", fmus[i].do_step(fmus[i].c, t, h, true, &event,
                                                          &terminate, &early, &last));
            /* the end of the step on the FMU's nanosecond grid */
            double off = last - (t + h);
            if (event || terminate || early || off > 1e-9 || off < -1e-9)
                die("%s: fmi3DoStep at t = %.17g: eventHandlingNeeded %d, terminateSimulation "
                    "%d, earlyReturn %d, lastSuccessfulTime %.17g", fmus[i].name, t, event,
                    terminate, early, last);
        }
    }
    for (int i = 0; i < n_fmus; ++i) {
        check(&fmus[i], "fmi3Terminate", fmus[i].terminate(fmus[i].c));
        fmus[i].free_instance(fmus[i].c);
    }
    fclose(out);
    return 0;
}
