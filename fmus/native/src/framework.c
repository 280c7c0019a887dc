/* The FMI-version-independent part of every native FMU: values, checks, logging, state. */
#include "framework.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

double grid_time(double t) { return nearbyint(t * 1e9) / 1e9; }

const char *fmt_real(char *buf, double x) {
    if (isnan(x)) return strcpy(buf, "nan");
    if (isinf(x)) return strcpy(buf, x > 0 ? "inf" : "-inf");
    int prec = 1;
    for (; prec < 17; ++prec) { /* the fewest significant digits that read back as x */
        snprintf(buf, 32, "%.*e", prec - 1, x);
        if (strtod(buf, NULL) == x) break;
    }
    snprintf(buf, 32, "%.*e", prec - 1, x);
    int exp10 = atoi(strchr(buf, 'e') + 1);
    /* Python's repr: positional for exponents -4..15 (whole numbers with ".0"), else as %e */
    if (exp10 >= -4 && exp10 < 16) {
        int decimals = prec - 1 - exp10;
        snprintf(buf, 32, "%.*f", decimals > 0 ? decimals : 0, x);
        if (!strchr(buf, '.')) strcat(buf, ".0");
    }
    return buf;
}

const char *fmt_value(char *buf, char type, double x) {
    if (type == VT_INTEGER) {
        snprintf(buf, 32, "%.0f", x);
        return buf;
    }
    if (type == VT_BOOLEAN) return strcpy(buf, x != 0.0 ? "True" : "False");
    return fmt_real(buf, x);
}

/* '%' doubled: the host's logger treats the message as a format (FMI 2.0, 2.1.5). */
static void escape_percent(const char *in, char *out, size_t size) {
    size_t j = 0;
    for (size_t i = 0; in[i] != '\0' && j + 2 < size; ++i) {
        if (in[i] == '%') out[j++] = '%';
        out[j++] = in[i];
    }
    out[j] = '\0';
}

void fmu_vlog(Instance *inst, LogLevel level, const char *fmt, va_list ap) {
    if (inst == NULL || inst->host == NULL || inst->host->sink == NULL || inst->host->quiet > 0)
        return;
    if (level == LOG_INFO && !inst->logging_on) return;
    char raw[2048], msg[4096];
    int n = snprintf(raw, sizeof raw, "%s: ", inst->instance_name);
    if (n < 0 || (size_t)n >= sizeof raw) n = 0;
    vsnprintf(raw + n, sizeof raw - (size_t)n, fmt, ap);
    if (inst->capturing && level == LOG_ERROR && inst->failed[0] == '\0') {
        const char *why = raw + n;
        const char *prefix = "initialization failed: ";
        size_t used = 0;
        if (strncmp(why, prefix, strlen(prefix)) != 0) {
            used = strlen(prefix);
            memcpy(inst->failed, prefix, used);
        }
        size_t room = sizeof inst->failed - 1 - used, len = strlen(why);
        memcpy(inst->failed + used, why, len < room ? len : room);
        inst->failed[used + (len < room ? len : room)] = '\0';
    }
    if (inst->host->percent_is_format) escape_percent(raw, msg, sizeof msg);
    else memcpy(msg, raw, sizeof raw); /* FMI 3.0: plain text */
    inst->host->sink(inst, level, msg);
}

void fmu_log(Instance *inst, LogLevel level, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fmu_vlog(inst, level, fmt, ap);
    va_end(ap);
}

void fmu_log_error(Instance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fmu_vlog(inst, LOG_ERROR, fmt, ap);
    va_end(ap);
}

void fmu_log_discard(Instance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fmu_vlog(inst, LOG_DISCARD, fmt, ap);
    va_end(ap);
}

void instance_reset(Instance *inst) {
    for (int vr = 0; vr < N_VARS; ++vr) inst->v[vr] = MODEL_VARS[vr].start;
    memset(&inst->s, 0, sizeof inst->s);
    inst->phase = PHASE_INSTANTIATED;
    inst->outputs_stale = 1;
    inst->start_time = 0.0;
    inst->last_time = 0.0;
    inst->capturing = 0;
    inst->failed[0] = '\0';
}

static void append(char *buf, size_t size, const char *text) {
    size_t used = strlen(buf);
    if (used + 1 >= size) return;
    if (used > 0) {
        strncat(buf, "; ", size - used - 1);
        used = strlen(buf);
    }
    strncat(buf, text, size - used - 1);
}

int check_parameters(const Instance *inst, char *buf, size_t size) {
    int problems = 0;
    char one[512], val[32];
    if (size > 0) buf[0] = '\0';
    for (int vr = 0; vr < N_VARS; ++vr) {
        const VarInfo *p = &MODEL_VARS[vr];
        if (p->causality != VC_PARAMETER) continue;
        double x = inst->v[vr];
        fmt_value(val, p->type, x);
        if (p->type == VT_REAL && !isfinite(x)) {
            snprintf(one, sizeof one, "parameter %s = %s is not finite", p->name, val);
            append(buf, size, one);
            ++problems;
            continue;
        }
        if (p->has_min && x < p->min) {
            snprintf(one, sizeof one, "parameter %s = %s is below its minimum %s", p->name, val,
                     p->min_text);
            append(buf, size, one);
            ++problems;
        }
        if (p->has_max && x > p->max) {
            snprintf(one, sizeof one, "parameter %s = %s is above its maximum %s", p->name, val,
                     p->max_text);
            append(buf, size, one);
            ++problems;
        }
        if (p->n_items > 0 && (x < 1.0 || x > (double)p->n_items)) {
            snprintf(one, sizeof one, "parameter %s = %s is not one of its items %s", p->name,
                     val, p->items_text);
            append(buf, size, one);
            ++problems;
        }
    }
    return problems;
}

void refresh_initial_outputs(Instance *inst) {
    char buf[8];
    inst->outputs_stale = 0;
    if (check_parameters(inst, buf, sizeof buf) > 0) return;
    HostCallbacks *host = (HostCallbacks *)inst->host;
    host->quiet++;
    (void)model_setup(inst);
    host->quiet--;
}

int exit_initialization(Instance *inst) {
    char problems[4096];
    int status = MODEL_OK;
    inst->failed[0] = '\0';
    inst->capturing = 1;
    if (check_parameters(inst, problems, sizeof problems) > 0) {
        fmu_log_error(inst, "initialization failed: %s", problems);
        status = MODEL_ERROR;
    } else if (model_setup(inst) != MODEL_OK) {
        /* model_setup logged the problem itself */
        status = MODEL_ERROR;
    }
    inst->capturing = 0;
    if (status != MODEL_OK) {
        inst->phase = PHASE_FAILED;
        /* NaN outputs: a host that ignores the status shows the failure in its results, and
         * connected FMUs refuse their steps (as the Python kind) */
        for (int vr = 0; vr < N_VARS; ++vr)
            if (MODEL_VARS[vr].causality == VC_OUTPUT && MODEL_VARS[vr].type == VT_REAL)
                inst->v[vr] = NAN;
        return MODEL_ERROR;
    }
    inst->phase = PHASE_STEP;
    inst->last_time = inst->start_time;
    return MODEL_OK;
}

int do_step(Instance *inst, double t, double h) {
    char a[32], b[32];
    if (!(h > 0.0 && isfinite(h) && isfinite(t))) {
        fmu_log_discard(inst, "step at t = %s refused: the step size %s must be positive and "
                        "finite", fmt_real(a, t), fmt_real(b, h));
        return MODEL_DISCARD;
    }
    double tg = grid_time(t);
    if (tg < inst->last_time) {
        fmu_log_error(inst, "step at t = %s refused: it starts before the end of the last "
                      "step, t = %s (time never goes back; restore an FMU state to repeat a "
                      "step)", fmt_real(a, t), fmt_real(b, inst->last_time));
        return MODEL_ERROR;
    }
    char bad[1024] = "";
    int n_bad = 0;
    for (int vr = 0; vr < N_VARS; ++vr) {
        const VarInfo *p = &MODEL_VARS[vr];
        if (p->causality == VC_INPUT && p->type == VT_REAL && !isfinite(inst->v[vr])) {
            char one[256];
            snprintf(one, sizeof one, "%s%s = %s", n_bad ? ", " : "", p->name,
                     fmt_real(a, inst->v[vr]));
            strncat(bad, one, sizeof bad - strlen(bad) - 1);
            ++n_bad;
        }
    }
    if (n_bad > 0) {
        fmu_log_discard(inst, "step at t = %s refused: non-finite input %s", fmt_real(a, t), bad);
        return MODEL_DISCARD;
    }
    int status = model_step(inst, tg, h);
    if (status == MODEL_OK) inst->last_time = grid_time(t + h);
    return status;
}

void save_state(const Instance *inst, SavedState *out) {
    memset(out, 0, sizeof *out);
    out->magic = STATE_MAGIC;
    out->phase = inst->phase;
    out->outputs_stale = inst->outputs_stale;
    out->start_time = inst->start_time;
    out->last_time = inst->last_time;
    memcpy(out->v, inst->v, sizeof out->v);
    memcpy(&out->s, &inst->s, sizeof out->s);
}

void restore_state(Instance *inst, const SavedState *in) {
    inst->phase = in->phase;
    inst->outputs_stale = in->outputs_stale;
    inst->start_time = in->start_time;
    inst->last_time = in->last_time;
    memcpy(inst->v, in->v, sizeof inst->v);
    memcpy(&inst->s, &in->s, sizeof inst->s);
}

/* Header: 8 bytes "REMUSST1", the GUID text padded to 64 bytes, the payload size (8 bytes). */
#define HEADER_TAG "REMUSST1"
#define GUID_FIELD 64
#define HEADER_SIZE (8 + GUID_FIELD + 8)

size_t serialized_size(void) { return HEADER_SIZE + sizeof(SavedState); }

void serialize_state(const SavedState *st, unsigned char *out) {
    memset(out, 0, HEADER_SIZE);
    memcpy(out, HEADER_TAG, 8);
    size_t g = strlen(MODEL_GUID_TEXT);
    memcpy(out + 8, MODEL_GUID_TEXT, g < GUID_FIELD ? g : GUID_FIELD);
    unsigned long long n = (unsigned long long)sizeof(SavedState);
    for (int i = 0; i < 8; ++i) out[8 + GUID_FIELD + i] = (unsigned char)(n >> (8 * i));
    memcpy(out + HEADER_SIZE, st, sizeof *st);
}

int deserialize_state(const unsigned char *in, size_t size, SavedState *st, char *why,
                      size_t why_size) {
    if (in == NULL || size < HEADER_SIZE || memcmp(in, HEADER_TAG, 8) != 0) {
        snprintf(why, why_size, "the %lu bytes are not a serialised FMU state of this FMU kind",
                 (unsigned long)size);
        return 1;
    }
    char guid[GUID_FIELD + 1];
    memcpy(guid, in + 8, GUID_FIELD);
    guid[GUID_FIELD] = '\0';
    if (strcmp(guid, MODEL_GUID_TEXT) != 0) {
        snprintf(why, why_size, "the state is of another FMU or build (GUID %.64s, this FMU is "
                 "%s %s)", guid, MODEL_NAME_TEXT, MODEL_GUID_TEXT);
        return 1;
    }
    unsigned long long n = 0;
    for (int i = 0; i < 8; ++i) n |= (unsigned long long)in[8 + GUID_FIELD + i] << (8 * i);
    if (n != sizeof(SavedState) || size != HEADER_SIZE + sizeof(SavedState)) {
        snprintf(why, why_size, "the state has %lu bytes, a state of this FMU has %lu",
                 (unsigned long)size, (unsigned long)serialized_size());
        return 1;
    }
    memcpy(st, in + HEADER_SIZE, sizeof *st);
    if (st->magic != STATE_MAGIC || st->phase < PHASE_INSTANTIATED ||
        st->phase > PHASE_TERMINATED) {
        snprintf(why, why_size, "the state bytes are damaged");
        return 1;
    }
    return 0;
}
