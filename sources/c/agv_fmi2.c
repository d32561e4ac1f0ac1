/* agv_fmi2: the FMI 2.0 co-simulation functions of every native FMU, on the runtime's core
 * (agv_fmu.c, agv_fmu.h).
 *
 * Written against the FMI 2.0 headers that fmpy ships (fmpy/c-code). The rules, as in
 * FMI 2.0's state machine (the values' rules are the core's, agv_fmu.c):
 *   - fmi2SetupExperiment only after fmi2Instantiate or fmi2Reset, fmi2EnterInitializationMode
 *     once after it;
 *   - fmi2DoStep only between fmi2ExitInitializationMode and fmi2Terminate, and never after
 *     an fmi2Error (then only fmi2Reset and fmi2FreeInstance make sense);
 *   - FMU state (get, set, serialise) for the whole state (canGetAndSetFMUstate and
 *     canSerializeFMUstate are "true");
 *   - directional derivatives, input derivatives, fmi2CancelStep and the asynchronous status
 *     functions are not supported (the model description says so) and return fmi2Error.
 */
#include <stddef.h>
#include <string.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "fmi2Functions.h"

#if AGV_FMI_VERSION != 2
#error "agv_fmi2.c needs the fmu_vars.h of an FMI 2.0 model description"
#endif

/* the core's statuses are fmi2Status's (agv_fmu.h) */
typedef char agv_ok_is_fmi2OK[(int)fmi2OK == AGV_OK ? 1 : -1];
typedef char agv_failed_is_fmi2Error[(int)fmi2Error == AGV_FAILED ? 1 : -1];

const char *const agv_type_name[2] = {"Real", "Integer"};

/* the logger of an FMI 2.0 instance: its host bytes are the fmi2CallbackFunctions */
static void emit2(const agv_instance *c, int status, const char *category, const char *message) {
    const fmi2CallbackFunctions *cb = (const fmi2CallbackFunctions *)c->host;
    /* the host formats the message printf-style: pass it as an argument, never as format */
    if (cb->logger) cb->logger(cb->componentEnvironment, c->name, (fmi2Status)status, category, "%s", message);
}

#define INSTANCE(comp) agv_instance *c = (agv_instance *)(comp)

/* ---- common functions ---------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmi2CallbackFunctions none;
    const char *name = instanceName ? instanceName : "";
    (void)fmuResourceLocation;
    (void)visible;
    if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, AGV_GUID) != 0) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError", "%s",
                              fmuType != fmi2CoSimulation ? "only co-simulation is supported"
                                                          : "GUID does not match " AGV_GUID);
        return NULL;
    }
    memset(&none, 0, sizeof none);
    return agv_new(name, loggingOn, emit2, functions ? functions : &none, sizeof none);
}

void fmi2FreeInstance(fmi2Component comp) { agv_free((agv_instance *)comp); }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    INSTANCE(comp);
    (void)nCategories;
    (void)categories;
    if (!c) return fmi2Error;
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    INSTANCE(comp);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi2Error;
    if (c->state != AGV_INSTANTIATED)
        return (fmi2Status)agv_error(c, "fmi2SetupExperiment is allowed only after fmi2Instantiate or fmi2Reset");
    return (fmi2Status)agv_start(c, "fmi2SetupExperiment", startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    INSTANCE(comp);
    if (!c) return fmi2Error;
    if (c->state != AGV_INSTANTIATED)
        return (fmi2Status)agv_error(c, "fmi2EnterInitializationMode is allowed only once, after fmi2Instantiate");
    c->state = AGV_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    INSTANCE(comp);
    if (!c) return fmi2Error;
    if (c->state != AGV_INITIALIZATION)
        return (fmi2Status)agv_error(c, "fmi2ExitInitializationMode outside initialization mode");
    return (fmi2Status)agv_initialize(c);
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    INSTANCE(comp);
    if (!c) return fmi2Error;
    c->state = AGV_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    INSTANCE(comp);
    if (!c) return fmi2Error;
    agv_reset(c);
    return fmi2OK;
}

/* ---- values -------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return (fmi2Status)agv_get_real((agv_instance *)c, "fmi2GetReal", vr, nvr, value);
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return (fmi2Status)agv_set_real((agv_instance *)c, "fmi2SetReal", vr, nvr, value);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return (fmi2Status)agv_get_integer((agv_instance *)c, "fmi2GetInteger", vr, nvr, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return (fmi2Status)agv_set_integer((agv_instance *)c, "fmi2SetInteger", vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return (fmi2Status)agv_no_such((agv_instance *)c, "fmi2GetBoolean", nvr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return (fmi2Status)agv_no_such((agv_instance *)c, "fmi2GetString", nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return (fmi2Status)agv_no_such((agv_instance *)c, "fmi2SetBoolean", nvr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return (fmi2Status)agv_no_such((agv_instance *)c, "fmi2SetString", nvr);
}

/* ---- FMU state ------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    return (fmi2Status)agv_get_state((agv_instance *)c, "fmi2GetFMUstate", state);
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    return (fmi2Status)agv_set_state((agv_instance *)c, "fmi2SetFMUstate", state);
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (!c) return fmi2Error;
    agv_free_state(state);
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *n) {
    return (fmi2Status)agv_state_size((agv_instance *)c, "fmi2SerializedFMUstateSize", state, n);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte b[], size_t n) {
    return (fmi2Status)agv_serialize((agv_instance *)c, "fmi2SerializeFMUstate", state, (unsigned char *)b, n);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *state) {
    return (fmi2Status)agv_deserialize((agv_instance *)c, "fmi2DeSerializeFMUstate", (const unsigned char *)b, n,
                                       state);
}

/* ---- not supported (declared so in the model description) ---------------- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return (fmi2Status)agv_unsupported((agv_instance *)c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)agv_unsupported((agv_instance *)c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)agv_unsupported((agv_instance *)c, "fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2CancelStep(fmi2Component c) {
    return (fmi2Status)agv_unsupported((agv_instance *)c, "fmi2CancelStep");
}

/* ---- co-simulation ------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    INSTANCE(comp);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (c->state != AGV_STEPPING)
        return (fmi2Status)agv_error(c, "fmi2DoStep before initialization ended, after fmi2Terminate or after "
                                        "an error");
#ifdef AGV_FAULT_ERROR_AT
    /* Test builds only (tests/robustness/test_faults.py): fail with fmi2Error from this time on. */
    if (currentCommunicationPoint >= AGV_FAULT_ERROR_AT) {
        c->state = AGV_ERROR;
        return (fmi2Status)agv_error(c, "injected fmi2Error at t = %g s", currentCommunicationPoint);
    }
#endif
    return (fmi2Status)agv_step(c, currentCommunicationPoint, communicationStepSize);
}

/* fmi2DoStep never returns fmi2Pending, so there is no asynchronous status to ask for */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return (fmi2Status)agv_unsupported((agv_instance *)c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s; (void)value;
    return (fmi2Status)agv_unsupported((agv_instance *)c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return (fmi2Status)agv_unsupported((agv_instance *)c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return (fmi2Status)agv_unsupported((agv_instance *)c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return (fmi2Status)agv_unsupported((agv_instance *)c, "fmi2GetStringStatus");
}
