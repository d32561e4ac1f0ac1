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
 *   - FMU state, directional derivatives and input derivatives are not supported (the
 *     model description says so) and return fmi2Error.
 * Every fmi2Error is logged as one line with category logStatusError, with logging on or
 * off, so a host always has the reason.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_vars.h"
#include "agv_fmu.h"

static const agv_variable VARIABLES[AGV_N_VARS] = AGV_VARIABLES;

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
    if (agv_this_model.initialize(c) != 0) {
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

/* ---- not supported (declared so in the model description) ---------------- */

static fmi2Status unsupported(fmi2Component comp, const char *fn) {
    if (!comp) return fmi2Error;
    return error((agv_instance *)comp, "%s is not supported", fn);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return unsupported(c, "fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; return unsupported(c, "fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return unsupported(c, "fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)s; (void)n;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)s; (void)b; (void)n;
    return unsupported(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)s; (void)b; (void)n;
    return unsupported(c, "fmi2DeSerializeFMUstate");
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
