/* agv_fmu: the version-neutral core of every native FMU (see agv_fmu.h).
 *
 * Compiled once per FMU with that FMU's generated fmu_vars.h (its GUID or instantiation
 * token, value references and variable table) and linked with its model file and the entry
 * points of one FMI version (agv_fmi2.c or agv_fmi3.c), which check the version's state
 * machine and call this core. The rules, the same in both versions:
 *   - fixed parameters can be set until initialisation ends, inputs at any time but after
 *     termination or an error, outputs (initial="exact": their start values) until
 *     initialisation ends; calculated outputs, locals and time never;
 *   - every variable can be read at any time;
 *   - FMU state (get, set, serialise) is supported for the whole state: values, the model's
 *     State, the start time and the state machine; a state to restore has every field checked
 *     first (check_snapshot and the parameters' ranges, check_ranges, and the model's
 *     restored(), agv_fmu.h) and is refused with an error naming the field.
 * Every error is logged as one line with category logStatusError, with logging on or off, so
 * a host always has the reason.
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "agv_pymath.h"

#if AGV_FMI_VERSION == 3
#define AGV_IDENTITY "instantiation token"
#else
#define AGV_IDENTITY "GUID"
#endif

static const agv_variable VARIABLES[AGV_N_VARS] = AGV_VARIABLES;
static const agv_check CHECKS[] = AGV_CHECKS;

static void vlog(agv_instance *c, int status, const char *category, const char *fmt, va_list ap) {
    char buf[512];
    if (!c || !c->emit) return;
    if (!c->logging && status == AGV_OK) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    c->emit(c, status, category, buf);
}

int agv_error(agv_instance *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(c, AGV_FAILED, "logStatusError", fmt, ap);
    va_end(ap);
    return AGV_FAILED;
}

int agv_fail(agv_instance *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(c, AGV_FAILED, "logStatusError", fmt, ap);
    va_end(ap);
    return -1;
}

/* 0 if every parameter of CHECKS is in its range (agv_check, agv_fmu.h), else agv_fail with
 * the first one's refusal, as the Python twin words it (agv_laws.interface.check_parameters) */
static int check_ranges(agv_instance *c) {
    char buf[AGV_REPR_SIZE];
    int k;
    for (k = 0; CHECKS[k].text; k++) {
        const agv_check *b = &CHECKS[k];
        double v = b->type == AGV_REAL ? c->r[b->vr] : (double)c->i[b->vr];
        int ok = !isnan(v) && (!(b->flags & AGV_FINITE) || isfinite(v));
        if (ok && (b->flags & AGV_MIN)) ok = b->flags & AGV_MIN_OPEN ? v > b->min : v >= b->min;
        if (ok && (b->flags & AGV_MAX)) ok = b->flags & AGV_MAX_OPEN ? v < b->max : v <= b->max;
        if (ok) continue;
        if (b->type == AGV_INTEGER) return agv_fail(c, "%s, got %d", b->text, c->i[b->vr]);
        return agv_fail(c, "%s, got %s", b->text, agv_repr(v, buf));
    }
    return 0;
}

void agv_reset(agv_instance *c) {
    int k;
    for (k = 0; k < AGV_N_VARS; k++) {
        c->r[k] = VARIABLES[k].type == AGV_REAL ? VARIABLES[k].start : 0.0;
        c->i[k] = VARIABLES[k].type == AGV_INTEGER ? (int)VARIABLES[k].start : 0;
    }
    memset(c->model, 0, agv_this_model.state_size);
    c->start_time = 0.0;
    c->state = AGV_INSTANTIATED;
}

/* ---- the instance ----------------------------------------------------------- */

/* the host's bytes follow the instance, aligned for any type */
#define AGV_HOST_OFFSET ((sizeof(agv_instance) + sizeof(double) - 1) / sizeof(double) * sizeof(double))

agv_instance *agv_new(const char *name, int logging, agv_emit emit, const void *host, size_t host_size) {
    agv_instance *c;
    size_t n;
    name = name ? name : "";
    n = strlen(name) + 1;
    c = (agv_instance *)calloc(1, AGV_HOST_OFFSET + host_size);
    if (!c) return NULL;
    c->name = (char *)malloc(n);
    c->model = calloc(1, agv_this_model.state_size ? agv_this_model.state_size : 1);
    if (!c->name || !c->model) {
        free(c->name);
        free(c->model);
        free(c);
        return NULL;
    }
    memcpy(c->name, name, n);
    c->host = (char *)c + AGV_HOST_OFFSET;
    if (host && host_size) memcpy(c->host, host, host_size);
    c->emit = emit;
    c->logging = logging ? 1 : 0;
    agv_reset(c);
    return c;
}

void agv_free(agv_instance *c) {
    if (!c) return;
    free(c->model);
    free(c->name);
    free(c);
}

int agv_start(agv_instance *c, const char *fn, double start_time) {
    if (!isfinite(start_time)) return agv_error(c, "%s: the start time must be finite", fn);
    c->start_time = start_time;
#ifdef AGV_VR_TIME
    c->r[AGV_VR_TIME] = start_time;
#endif
    return AGV_OK;
}

int agv_initialize(agv_instance *c) {
    if (check_ranges(c) != 0 || agv_this_model.initialize(c) != 0) {
        c->state = AGV_ERROR;
        return AGV_FAILED;
    }
    c->state = AGV_STEPPING;
    return AGV_OK;
}

int agv_step(agv_instance *c, double t, double h) {
    if (agv_this_model.step(c, t, h) != 0) {
        c->state = AGV_ERROR;
        return AGV_FAILED;
    }
#ifdef AGV_VR_TIME
    c->r[AGV_VR_TIME] = t + h;
#endif
    return AGV_OK;
}

/* ---- values -------------------------------------------------------------- */

static int is_variable(unsigned int vr, int type) {
    return vr < AGV_N_VARS && VARIABLES[vr].causality != AGV_UNUSED && VARIABLES[vr].type == type;
}

/* Why value reference vr of type `type` cannot be set now (NULL if it can). */
static const char *not_settable(const agv_instance *c, unsigned int vr, int type) {
    const agv_variable *v;
    if (!is_variable(vr, type)) return "no such variable";
    v = &VARIABLES[vr];
    switch (v->causality) {
    case AGV_PARAMETER:
        return c->state == AGV_INSTANTIATED || c->state == AGV_INITIALIZATION
                   ? NULL : "a fixed parameter, settable only before initialization ends";
    case AGV_INPUT:
        return c->state == AGV_TERMINATED || c->state == AGV_ERROR ? "an input, not settable now" : NULL;
    case AGV_OUTPUT:
        return c->state == AGV_INSTANTIATED || c->state == AGV_INITIALIZATION
                   ? NULL : "an output; its start value is settable only before initialization ends";
    case AGV_CALCULATED:
        return "an output calculated at initialization (initial=\"calculated\"), not settable";
    case AGV_INDEPENDENT:
        return "the independent variable (the end of the last step), not settable";
    default:
        return "a local variable, not settable";
    }
}

static int check_get(agv_instance *c, const char *fn, const unsigned int vr[], size_t nvr, const void *value,
                     int type) {
    size_t k;
    if (!c) return AGV_FAILED;
    if (nvr > 0 && (!vr || !value)) return agv_error(c, "%s: NULL argument", fn);
    for (k = 0; k < nvr; k++)
        if (!is_variable(vr[k], type))
            return agv_error(c, "%s: no %s variable with value reference %u", fn, agv_type_name[type], vr[k]);
    return AGV_OK;
}

static int check_set(agv_instance *c, const char *fn, const unsigned int vr[], size_t nvr, const void *value,
                     int type) {
    size_t k;
    if (!c) return AGV_FAILED;
    if (nvr > 0 && (!vr || !value)) return agv_error(c, "%s: NULL argument", fn);
    for (k = 0; k < nvr; k++) {
        const char *why = not_settable(c, vr[k], type);
        if (why) {
            if (is_variable(vr[k], type)) return agv_error(c, "%s: %s is %s", fn, VARIABLES[vr[k]].name, why);
            return agv_error(c, "%s: no %s variable with value reference %u", fn, agv_type_name[type], vr[k]);
        }
    }
    return AGV_OK;
}

int agv_get_real(agv_instance *c, const char *fn, const unsigned int vr[], size_t nvr, double value[]) {
    size_t k;
    int st = check_get(c, fn, vr, nvr, value, AGV_REAL);
    if (st != AGV_OK) return st;
    for (k = 0; k < nvr; k++) value[k] = c->r[vr[k]];
    return AGV_OK;
}

int agv_set_real(agv_instance *c, const char *fn, const unsigned int vr[], size_t nvr, const double value[]) {
    size_t k;
    int st = check_set(c, fn, vr, nvr, value, AGV_REAL);
    if (st != AGV_OK) return st;
    for (k = 0; k < nvr; k++) c->r[vr[k]] = value[k];
    return AGV_OK;
}

int agv_get_integer(agv_instance *c, const char *fn, const unsigned int vr[], size_t nvr, int value[]) {
    size_t k;
    int st = check_get(c, fn, vr, nvr, value, AGV_INTEGER);
    if (st != AGV_OK) return st;
    for (k = 0; k < nvr; k++) value[k] = c->i[vr[k]];
    return AGV_OK;
}

int agv_set_integer(agv_instance *c, const char *fn, const unsigned int vr[], size_t nvr, const int value[]) {
    size_t k;
    int st = check_set(c, fn, vr, nvr, value, AGV_INTEGER);
    if (st != AGV_OK) return st;
    for (k = 0; k < nvr; k++) c->i[vr[k]] = value[k];
    return AGV_OK;
}

int agv_no_such(agv_instance *c, const char *fn, size_t nvr) {
    if (!c) return AGV_FAILED;
    if (nvr == 0) return AGV_OK;
    return agv_error(c, "%s: this FMU has no variables of that type", fn);
}

int agv_unsupported(agv_instance *c, const char *fn) {
    if (!c) return AGV_FAILED;
    return agv_error(c, "%s is not supported", fn);
}

/* ---- FMU state ------------------------------------------------------------ */

/* The whole state of an instance: the values (FMI 3.0: time's too), the model's State (plain
 * data, no pointers: every model file's State is doubles and ints), the start time and the
 * state machine. Not in it: the instance name, the callbacks and the logging flag, which
 * belong to the instance. Serialised as AGV_STATE_TAG, the GUID (FMI 3.0: the instantiation
 * token), the snapshot's size, then the snapshot's bytes (native byte order: a state is
 * restored by the same binary). */
typedef struct {
    double r[AGV_N_VARS];
    int i[AGV_N_VARS];
    double start_time;
    agv_state state;
    size_t model_size;
    double model[1]; /* agv_this_model.state_size bytes follow (double: aligned for any State) */
} agv_snapshot;

#define AGV_STATE_TAG "agv-cosim FMU state 1\n"
#define AGV_SNAPSHOT_SIZE (offsetof(agv_snapshot, model) + (agv_this_model.state_size ? agv_this_model.state_size : 1))
#define AGV_HEADER_SIZE (sizeof AGV_STATE_TAG - 1 + sizeof AGV_GUID - 1 + sizeof(size_t))

static void snapshot_of(const agv_instance *c, agv_snapshot *s) {
    memcpy(s->r, c->r, sizeof s->r);
    memcpy(s->i, c->i, sizeof s->i);
    s->start_time = c->start_time;
    s->state = c->state;
    s->model_size = agv_this_model.state_size;
    memcpy(s->model, c->model, agv_this_model.state_size);
}

int agv_get_state(agv_instance *c, const char *fn, void **out) {
    agv_snapshot *s;
    if (!c) return AGV_FAILED;
    if (!out) return agv_error(c, "%s: NULL argument", fn);
    s = *out ? (agv_snapshot *)*out : (agv_snapshot *)calloc(1, AGV_SNAPSHOT_SIZE);
    if (!s) return agv_error(c, "%s: out of memory", fn);
    snapshot_of(c, s); /* a given state is overwritten (*FMUstate != NULL) */
    *out = s;
    return AGV_OK;
}

/* ---- restoring a state: every field checked before use ---------------------- */

#define AGV_WHY_SIZE 512

/* the logger of the scratch instance of check_snapshot: keeps the message in its host bytes */
static void capture(const agv_instance *c, int status, const char *category, const char *message) {
    (void)status; (void)category;
    snprintf((char *)c->host, AGV_WHY_SIZE, "%s", message);
}

/* AGV_OK if snapshot s can be restored into c: the runtime's fields (the phase, the start
 * time, the model's size), a model State that is zero before initialisation, and after it
 * the model's own check (agv_model.restored, see agv_fmu.h) on a scratch instance holding
 * the snapshot's values; else AGV_FAILED with one line naming the field. */
static int check_snapshot(agv_instance *c, const char *fn, const agv_snapshot *s) {
    agv_instance scratch;
    char why[AGV_WHY_SIZE] = "";
    size_t k;
    if (s->model_size != agv_this_model.state_size)
        return agv_error(c, "%s: not a state of this FMU", fn);
    if ((int)s->state < (int)AGV_INSTANTIATED || (int)s->state > (int)AGV_CONTINUOUS_TIME)
        return agv_error(c, "%s: refused, the state's phase is %d (must be %d to %d)", fn, (int)s->state,
                         (int)AGV_INSTANTIATED, (int)AGV_CONTINUOUS_TIME);
    if (s->state == AGV_STEPPING && c->model_exchange)
        return agv_error(c, "%s: refused, the state is a co-simulation instance's (step mode), this "
                            "instance is Model Exchange", fn);
    if ((s->state == AGV_EVENT_MODE || s->state == AGV_CONTINUOUS_TIME) && !c->model_exchange)
        return agv_error(c, "%s: refused, the state is a Model Exchange instance's (%s), this instance "
                            "is co-simulation", fn, s->state == AGV_EVENT_MODE ? "event mode" : "continuous-time mode");
    if (!isfinite(s->start_time))
        return agv_error(c, "%s: refused, the state's start time is not finite", fn);
#ifdef AGV_VR_TIME
    if (!isfinite(s->r[AGV_VR_TIME]))
        return agv_error(c, "%s: refused, the state's time is not finite", fn);
#endif
    if (s->state == AGV_INSTANTIATED || s->state == AGV_INITIALIZATION) {
        const unsigned char *m = (const unsigned char *)s->model;
        for (k = 0; k < agv_this_model.state_size; k++)
            if (m[k])
                return agv_error(c, "%s: refused, the state's model fields are set before initialization "
                                    "ended (byte %lu is not 0)", fn, (unsigned long)k);
        return AGV_OK;
    }
    if (s->state == AGV_TERMINATED || s->state == AGV_ERROR) /* the model is never used again */
        return AGV_OK;
    memcpy(scratch.r, s->r, sizeof scratch.r);
    memcpy(scratch.i, s->i, sizeof scratch.i);
    scratch.model = (void *)s->model; /* restored() only reads it */
    scratch.start_time = s->start_time;
    scratch.state = s->state;
    scratch.logging = 1;
    scratch.name = c->name;
    scratch.emit = capture;
    scratch.host = why;
    scratch.model_exchange = c->model_exchange;
    if (check_ranges(&scratch) != 0 || agv_this_model.restored(&scratch) != 0)
        return agv_error(c, "%s: refused, the state's %s", fn, why[0] ? why : "fields are out of range");
    return AGV_OK;
}

int agv_set_state(agv_instance *c, const char *fn, const void *state) {
    const agv_snapshot *s = (const agv_snapshot *)state;
    if (!c) return AGV_FAILED;
    if (!s) return agv_error(c, "%s: NULL state", fn);
    if (check_snapshot(c, fn, s) != AGV_OK) return AGV_FAILED;
    memcpy(c->r, s->r, sizeof c->r);
    memcpy(c->i, s->i, sizeof c->i);
    c->start_time = s->start_time;
    c->state = s->state;
    memcpy(c->model, s->model, agv_this_model.state_size);
    return AGV_OK;
}

void agv_free_state(void **state) {
    if (state) {
        free(*state);
        *state = NULL;
    }
}

int agv_state_size(agv_instance *c, const char *fn, const void *state, size_t *n) {
    if (!c) return AGV_FAILED;
    if (!state || !n) return agv_error(c, "%s: NULL argument", fn);
    *n = AGV_HEADER_SIZE + AGV_SNAPSHOT_SIZE;
    return AGV_OK;
}

int agv_serialize(agv_instance *c, const char *fn, const void *state, unsigned char b[], size_t n) {
    size_t size = AGV_SNAPSHOT_SIZE;
    char *p = (char *)b;
    if (!c) return AGV_FAILED;
    if (!state || !b) return agv_error(c, "%s: NULL argument", fn);
    if (n != AGV_HEADER_SIZE + size)
        return agv_error(c, "%s: %lu bytes given, the state takes %lu", fn, (unsigned long)n,
                         (unsigned long)(AGV_HEADER_SIZE + size));
    memcpy(p, AGV_STATE_TAG, sizeof AGV_STATE_TAG - 1);
    p += sizeof AGV_STATE_TAG - 1;
    memcpy(p, AGV_GUID, sizeof AGV_GUID - 1);
    p += sizeof AGV_GUID - 1;
    memcpy(p, &size, sizeof size);
    p += sizeof size;
    memcpy(p, state, size);
    return AGV_OK;
}

int agv_deserialize(agv_instance *c, const char *fn, const unsigned char b[], size_t n, void **out) {
    size_t size = AGV_SNAPSHOT_SIZE, recorded;
    const char *p = (const char *)b;
    agv_snapshot *s;
    if (!c) return AGV_FAILED;
    if (!b || !out) return agv_error(c, "%s: NULL argument", fn);
    if (n < AGV_HEADER_SIZE || memcmp(p, AGV_STATE_TAG, sizeof AGV_STATE_TAG - 1) != 0)
        return agv_error(c, "%s: not a serialized state of an agv-cosim FMU", fn);
    p += sizeof AGV_STATE_TAG - 1;
    if (memcmp(p, AGV_GUID, sizeof AGV_GUID - 1) != 0)
        return agv_error(c, "%s: the state is of another FMU (%s is not " AGV_GUID ")", fn, AGV_IDENTITY);
    p += sizeof AGV_GUID - 1;
    memcpy(&recorded, p, sizeof recorded);
    p += sizeof recorded;
    if (n != AGV_HEADER_SIZE + size)
        return agv_error(c, "%s: %lu bytes, this FMU's state takes %lu", fn, (unsigned long)n,
                         (unsigned long)(AGV_HEADER_SIZE + size));
    if (recorded != size)
        return agv_error(c, "%s: the state's header records %lu bytes of state, this FMU's state has %lu", fn,
                         (unsigned long)recorded, (unsigned long)size);
    s = (agv_snapshot *)calloc(1, size); /* checked before it replaces a given state */
    if (!s) return agv_error(c, "%s: out of memory", fn);
    memcpy(s, p, size);
    if (check_snapshot(c, fn, s) != AGV_OK) {
        free(s);
        return AGV_FAILED;
    }
    if (*out) {
        memcpy(*out, s, size);
        free(s);
    } else {
        *out = s;
    }
    return AGV_OK;
}
