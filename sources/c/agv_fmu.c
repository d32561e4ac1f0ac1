/* agv_fmu: the FMI 2.0 co-simulation functions of every native FMU (see agv_fmu.h).
 *
 * Compiled once per FMU with that FMU's generated fmu_vars.h (its GUID, value references
 * and variable table) and linked with its model file. Written against the FMI 2.0 headers
 * that fmpy ships (fmpy/c-code). The rules, as in FMI 2.0's state machine:
 *   - fixed parameters can be set until fmi2ExitInitializationMode, inputs at any time,
 *     outputs (initial="exact": their start values) until fmi2ExitInitializationMode;
 *   - every variable can be read at any time;
 *   - fmi2DoStep only between fmi2ExitInitializationMode and fmi2Terminate, and never after
 *     an fmi2Error (then only fmi2Reset and fmi2FreeInstance make sense);
 *   - FMU state (get, set, serialise) is supported for the whole state: values, the model's
 *     State, the start time and the state machine (canGetAndSetFMUstate and
 *     canSerializeFMUstate are "true"); a state to restore (fmi2SetFMUstate,
 *     fmi2DeSerializeFMUstate) has every field checked first (check_snapshot and the
 *     parameters' ranges, check_ranges, and the model's restored(), agv_fmu.h) and is refused
 *     with fmi2Error naming the field;
 *   - directional derivatives and input derivatives are not supported (the model
 *     description says so) and return fmi2Error.
 * Every fmi2Error is logged as one line with category logStatusError, with logging on or
 * off, so a host always has the reason.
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

static const agv_variable VARIABLES[AGV_N_VARS] = AGV_VARIABLES;
static const agv_check CHECKS[] = AGV_CHECKS;

static void vlog(agv_instance *c, fmi2Status status, const char *category, const char *fmt, va_list ap) {
    char buf[512];
    if (!c || !c->cb.logger) return;
    if (!c->logging && status == fmi2OK) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    /* the host formats the message printf-style: pass it as an argument, never as format */
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", buf);
}

static fmi2Status error(agv_instance *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(c, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
    return fmi2Error;
}

int agv_fail(agv_instance *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(c, fmi2Error, "logStatusError", fmt, ap);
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

static void set_start_values(agv_instance *c) {
    int k;
    for (k = 0; k < AGV_N_VARS; k++) {
        c->r[k] = VARIABLES[k].type == AGV_REAL ? VARIABLES[k].start : 0.0;
        c->i[k] = VARIABLES[k].type == AGV_INTEGER ? (int)VARIABLES[k].start : 0;
    }
    memset(c->model, 0, agv_this_model.state_size);
    c->start_time = 0.0;
    c->state = AGV_INSTANTIATED;
}

/* ---- common functions ---------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    agv_instance *c;
    const char *name = instanceName ? instanceName : "";
    size_t n = strlen(name) + 1;
    (void)fmuResourceLocation;
    (void)visible;
    if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, AGV_GUID) != 0) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError", "%s",
                              fmuType != fmi2CoSimulation ? "only co-simulation is supported"
                                                          : "GUID does not match " AGV_GUID);
        return NULL;
    }
    c = (agv_instance *)calloc(1, sizeof(agv_instance));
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
    if (functions) c->cb = *functions;
    c->logging = loggingOn ? 1 : 0;
    set_start_values(c);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    agv_instance *c = (agv_instance *)comp;
    if (!c) return;
    free(c->model);
    free(c->name);
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    agv_instance *c = (agv_instance *)comp;
    (void)nCategories;
    (void)categories;
    if (!c) return fmi2Error;
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    agv_instance *c = (agv_instance *)comp;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi2Error;
    if (c->state != AGV_INSTANTIATED)
        return error(c, "fmi2SetupExperiment is allowed only after fmi2Instantiate or fmi2Reset");
    if (!isfinite(startTime))
        return error(c, "fmi2SetupExperiment: the start time must be finite");
    c->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    agv_instance *c = (agv_instance *)comp;
    if (!c) return fmi2Error;
    if (c->state != AGV_INSTANTIATED)
        return error(c, "fmi2EnterInitializationMode is allowed only once, after fmi2Instantiate");
    c->state = AGV_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    agv_instance *c = (agv_instance *)comp;
    if (!c) return fmi2Error;
    if (c->state != AGV_INITIALIZATION)
        return error(c, "fmi2ExitInitializationMode outside initialization mode");
    if (check_ranges(c) != 0 || agv_this_model.initialize(c) != 0) {
        c->state = AGV_ERROR;
        return fmi2Error;
    }
    c->state = AGV_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    agv_instance *c = (agv_instance *)comp;
    if (!c) return fmi2Error;
    c->state = AGV_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    agv_instance *c = (agv_instance *)comp;
    if (!c) return fmi2Error;
    set_start_values(c);
    return fmi2OK;
}

/* ---- values -------------------------------------------------------------- */

static const char *TYPE_NAME[] = {"Real", "Integer"};

/* Why value reference vr of type `type` cannot be set now (NULL if it can). */
static const char *not_settable(const agv_instance *c, fmi2ValueReference vr, int type) {
    const agv_variable *v;
    if (vr >= AGV_N_VARS || VARIABLES[vr].causality == AGV_UNUSED || VARIABLES[vr].type != type)
        return "no such variable";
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
    default:
        return "a local variable, not settable";
    }
}

static fmi2Status check_get(agv_instance *c, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                            const void *value, int type) {
    size_t k;
    if (!c) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return error(c, "%s: NULL argument", fn);
    for (k = 0; k < nvr; k++)
        if (vr[k] >= AGV_N_VARS || VARIABLES[vr[k]].causality == AGV_UNUSED || VARIABLES[vr[k]].type != type)
            return error(c, "%s: no %s variable with value reference %u", fn, TYPE_NAME[type], vr[k]);
    return fmi2OK;
}

static fmi2Status check_set(agv_instance *c, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                            const void *value, int type) {
    size_t k;
    if (!c) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return error(c, "%s: NULL argument", fn);
    for (k = 0; k < nvr; k++) {
        const char *why = not_settable(c, vr[k], type);
        if (why) {
            if (vr[k] < AGV_N_VARS && VARIABLES[vr[k]].causality != AGV_UNUSED && VARIABLES[vr[k]].type == type)
                return error(c, "%s: %s is %s", fn, VARIABLES[vr[k]].name, why);
            return error(c, "%s: no %s variable with value reference %u", fn, TYPE_NAME[type], vr[k]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    agv_instance *c = (agv_instance *)comp;
    size_t k;
    fmi2Status st = check_get(c, "fmi2GetReal", vr, nvr, value, AGV_REAL);
    if (st != fmi2OK) return st;
    for (k = 0; k < nvr; k++) value[k] = c->r[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    agv_instance *c = (agv_instance *)comp;
    size_t k;
    fmi2Status st = check_set(c, "fmi2SetReal", vr, nvr, value, AGV_REAL);
    if (st != fmi2OK) return st;
    for (k = 0; k < nvr; k++) c->r[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    agv_instance *c = (agv_instance *)comp;
    size_t k;
    fmi2Status st = check_get(c, "fmi2GetInteger", vr, nvr, value, AGV_INTEGER);
    if (st != fmi2OK) return st;
    for (k = 0; k < nvr; k++) value[k] = c->i[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    agv_instance *c = (agv_instance *)comp;
    size_t k;
    fmi2Status st = check_set(c, "fmi2SetInteger", vr, nvr, value, AGV_INTEGER);
    if (st != fmi2OK) return st;
    for (k = 0; k < nvr; k++) c->i[vr[k]] = value[k];
    return fmi2OK;
}

static fmi2Status no_such(fmi2Component comp, const char *fn, size_t nvr) {
    if (!comp) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return error((agv_instance *)comp, "%s: this FMU has no variables of that type", fn);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return no_such(c, "fmi2GetBoolean", nvr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return no_such(c, "fmi2GetString", nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return no_such(c, "fmi2SetBoolean", nvr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return no_such(c, "fmi2SetString", nvr);
}

/* ---- FMU state ------------------------------------------------------------ */

/* The whole state of an instance: the values, the model's State (plain data, no pointers:
 * every model file's State is doubles and ints), the start time and the state machine. Not
 * in it: the instance name, the callbacks and the logging flag, which belong to the
 * instance. Serialised as AGV_STATE_TAG, the GUID, the snapshot's size, then the snapshot's
 * bytes (native byte order: a state is restored by the same binary). */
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

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *out) {
    agv_instance *c = (agv_instance *)comp;
    agv_snapshot *s;
    if (!c) return fmi2Error;
    if (!out) return error(c, "fmi2GetFMUstate: NULL argument");
    s = *out ? (agv_snapshot *)*out : (agv_snapshot *)calloc(1, AGV_SNAPSHOT_SIZE);
    if (!s) return error(c, "fmi2GetFMUstate: out of memory");
    snapshot_of(c, s); /* a given state is overwritten (FMI 2.0: *FMUstate != NULL) */
    *out = s;
    return fmi2OK;
}

/* ---- restoring a state: every field checked before use ---------------------- */

#define AGV_WHY_SIZE 512

/* the logger of the scratch instance of check_snapshot: keeps the message */
static void capture(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                    fmi2String fmt, ...) {
    va_list ap;
    (void)name; (void)status; (void)category;
    va_start(ap, fmt);
    vsnprintf((char *)env, AGV_WHY_SIZE, fmt, ap);
    va_end(ap);
}

/* fmi2OK if snapshot s can be restored into c: the runtime's fields (the phase, the start
 * time, the model's size), a model State that is zero before initialisation, and after it
 * the model's own check (agv_model.restored, see agv_fmu.h) on a scratch instance holding
 * the snapshot's values; else fmi2Error with one line naming the field. */
static fmi2Status check_snapshot(agv_instance *c, const char *fn, const agv_snapshot *s) {
    agv_instance scratch;
    char why[AGV_WHY_SIZE] = "";
    size_t k;
    if (s->model_size != agv_this_model.state_size)
        return error(c, "%s: not a state of this FMU", fn);
    if ((int)s->state < (int)AGV_INSTANTIATED || (int)s->state > (int)AGV_ERROR)
        return error(c, "%s: refused, the state's phase is %d (must be %d to %d)", fn, (int)s->state,
                     (int)AGV_INSTANTIATED, (int)AGV_ERROR);
    if (!isfinite(s->start_time))
        return error(c, "%s: refused, the state's start time is not finite", fn);
    if (s->state == AGV_INSTANTIATED || s->state == AGV_INITIALIZATION) {
        const unsigned char *m = (const unsigned char *)s->model;
        for (k = 0; k < agv_this_model.state_size; k++)
            if (m[k])
                return error(c, "%s: refused, the state's model fields are set before initialization "
                                "ended (byte %lu is not 0)", fn, (unsigned long)k);
        return fmi2OK;
    }
    if (s->state != AGV_STEPPING) /* terminated or failed: the model is never used again */
        return fmi2OK;
    memcpy(scratch.r, s->r, sizeof scratch.r);
    memcpy(scratch.i, s->i, sizeof scratch.i);
    scratch.model = (void *)s->model; /* restored() only reads it */
    scratch.start_time = s->start_time;
    scratch.state = s->state;
    scratch.logging = 1;
    scratch.name = c->name;
    memset(&scratch.cb, 0, sizeof scratch.cb);
    scratch.cb.logger = capture;
    scratch.cb.componentEnvironment = why;
    if (check_ranges(&scratch) != 0 || agv_this_model.restored(&scratch) != 0)
        return error(c, "%s: refused, the state's %s", fn, why[0] ? why : "fields are out of range");
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    agv_instance *c = (agv_instance *)comp;
    const agv_snapshot *s = (const agv_snapshot *)state;
    if (!c) return fmi2Error;
    if (!s) return error(c, "fmi2SetFMUstate: NULL state");
    if (check_snapshot(c, "fmi2SetFMUstate", s) != fmi2OK) return fmi2Error;
    memcpy(c->r, s->r, sizeof c->r);
    memcpy(c->i, s->i, sizeof c->i);
    c->start_time = s->start_time;
    c->state = s->state;
    memcpy(c->model, s->model, agv_this_model.state_size);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    if (!comp) return fmi2Error;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *n) {
    agv_instance *c = (agv_instance *)comp;
    if (!c) return fmi2Error;
    if (!state || !n) return error(c, "fmi2SerializedFMUstateSize: NULL argument");
    *n = AGV_HEADER_SIZE + AGV_SNAPSHOT_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte b[], size_t n) {
    agv_instance *c = (agv_instance *)comp;
    size_t size = AGV_SNAPSHOT_SIZE;
    char *p = (char *)b;
    if (!c) return fmi2Error;
    if (!state || !b) return error(c, "fmi2SerializeFMUstate: NULL argument");
    if (n != AGV_HEADER_SIZE + size)
        return error(c, "fmi2SerializeFMUstate: %lu bytes given, the state takes %lu", (unsigned long)n,
                     (unsigned long)(AGV_HEADER_SIZE + size));
    memcpy(p, AGV_STATE_TAG, sizeof AGV_STATE_TAG - 1);
    p += sizeof AGV_STATE_TAG - 1;
    memcpy(p, AGV_GUID, sizeof AGV_GUID - 1);
    p += sizeof AGV_GUID - 1;
    memcpy(p, &size, sizeof size);
    p += sizeof size;
    memcpy(p, state, size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte b[], size_t n, fmi2FMUstate *out) {
    agv_instance *c = (agv_instance *)comp;
    size_t size = AGV_SNAPSHOT_SIZE, recorded;
    const char *p = (const char *)b;
    agv_snapshot *s;
    if (!c) return fmi2Error;
    if (!b || !out) return error(c, "fmi2DeSerializeFMUstate: NULL argument");
    if (n < AGV_HEADER_SIZE || memcmp(p, AGV_STATE_TAG, sizeof AGV_STATE_TAG - 1) != 0)
        return error(c, "fmi2DeSerializeFMUstate: not a serialized state of an agv-cosim FMU");
    p += sizeof AGV_STATE_TAG - 1;
    if (memcmp(p, AGV_GUID, sizeof AGV_GUID - 1) != 0)
        return error(c, "fmi2DeSerializeFMUstate: the state is of another FMU (GUID is not " AGV_GUID ")");
    p += sizeof AGV_GUID - 1;
    memcpy(&recorded, p, sizeof recorded);
    p += sizeof recorded;
    if (n != AGV_HEADER_SIZE + size)
        return error(c, "fmi2DeSerializeFMUstate: %lu bytes, this FMU's state takes %lu", (unsigned long)n,
                     (unsigned long)(AGV_HEADER_SIZE + size));
    if (recorded != size)
        return error(c, "fmi2DeSerializeFMUstate: the state's header records %lu bytes of state, this "
                        "FMU's state has %lu", (unsigned long)recorded, (unsigned long)size);
    s = (agv_snapshot *)calloc(1, size); /* checked before it replaces a given state */
    if (!s) return error(c, "fmi2DeSerializeFMUstate: out of memory");
    memcpy(s, p, size);
    if (check_snapshot(c, "fmi2DeSerializeFMUstate", s) != fmi2OK) {
        free(s);
        return fmi2Error;
    }
    if (*out) {
        memcpy(*out, s, size);
        free(s);
    } else {
        *out = s;
    }
    return fmi2OK;
}

/* ---- not supported (declared so in the model description) ---------------- */

static fmi2Status unsupported(fmi2Component comp, const char *fn) {
    if (!comp) return fmi2Error;
    return error((agv_instance *)comp, "%s is not supported", fn);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

/* ---- co-simulation ------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    agv_instance *c = (agv_instance *)comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (c->state != AGV_STEPPING)
        return error(c, "fmi2DoStep before initialization ended, after fmi2Terminate or after an error");
#ifdef AGV_FAULT_ERROR_AT
    /* Test builds only (tests/test_faults.py): fail with fmi2Error from this time on. */
    if (currentCommunicationPoint >= AGV_FAULT_ERROR_AT) {
        c->state = AGV_ERROR;
        return error(c, "injected fmi2Error at t = %g s", currentCommunicationPoint);
    }
#endif
    if (agv_this_model.step(c, currentCommunicationPoint, communicationStepSize) != 0) {
        c->state = AGV_ERROR;
        return fmi2Error;
    }
    return fmi2OK;
}

static fmi2Status no_status(fmi2Component c, const char *fn) {
    /* fmi2DoStep never returns fmi2Pending, so there is no asynchronous status to ask for */
    return unsupported(c, fn);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return no_status(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s; (void)value;
    return no_status(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return no_status(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return no_status(c, "fmi2GetStringStatus");
}
