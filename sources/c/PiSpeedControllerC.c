/* PiSpeedControllerC: the PI wheel-speed controller (15)-(17) as an FMI 2.0
 * co-simulation FMU in C, a drop-in replacement for PiSpeedController.fmu.
 *
 * Same interface (names, value references, causality, variability, start
 * values) as the Python FMU, see PiSpeedControllerC.xml, and the same law as
 * agv_laws.control.PiController:
 *
 *     err = v_ref - v;  I' = I + err*h;  M = Kp*err + Ki*I'
 *     if M > M_max:  M = M_max,  keep I' only if err < 0   (conditional integration)
 *     if M < -M_max: M = -M_max, keep I' only if err > 0
 *     otherwise keep I'
 *
 * The arithmetic is the same sequence of IEEE double operations as the Python
 * code; build with -ffp-contract=off so no fused multiply-add changes a bit.
 *
 * Written against the FMI 2.0 headers that fmpy ships (fmpy/c-code). MODEL_GUID
 * is passed by the build (-DMODEL_GUID=...) from PiSpeedControllerC.xml.
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef MODEL_GUID
#error "MODEL_GUID must be defined by the build (the guid of PiSpeedControllerC.xml)"
#endif

enum { VR_KP = 0, VR_KI = 1, VR_M_MAX = 2, VR_V_REF = 3, VR_V = 4, VR_M = 5, N_VARS = 6 };

#define DEFAULT_KP 100.0    /* [N m s/m], agv_laws.params.PI_KP */
#define DEFAULT_KI 1000.0   /* [N m/m],   agv_laws.params.PI_KI */
#define DEFAULT_M_MAX INFINITY /* [N m], no limit */

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR } State;

typedef struct {
    double value[N_VARS];
    double integral; /* [m] */
    State state;
    fmi2CallbackFunctions cb;
    char *name;
    int logging;
} Instance;

static const char *NAMES[N_VARS] = {"Kp", "Ki", "M_max", "v_ref", "v", "M"};

static void logf_(Instance *c, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    if (!c || !c->cb.logger) return;
    if (!c->logging && status == fmi2OK) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    /* the message goes through the host's printf-style formatting: pass it as an argument */
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", buf);
}

static fmi2Status fail(Instance *c, const char *fmt, const char *what, double value) {
    char buf[256];
    snprintf(buf, sizeof buf, fmt, what, value);
    logf_(c, fmi2Error, "logStatusError", "%s", buf);
    return fmi2Error;
}

static void set_defaults(Instance *c) {
    c->value[VR_KP] = DEFAULT_KP;
    c->value[VR_KI] = DEFAULT_KI;
    c->value[VR_M_MAX] = DEFAULT_M_MAX;
    c->value[VR_V_REF] = 0.0;
    c->value[VR_V] = 0.0;
    c->value[VR_M] = 0.0;
    c->integral = 0.0;
    c->state = ST_INSTANTIATED;
}

/* ---- common functions ---------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "",
                              fmi2Error, "logStatusError", "%s",
                              fmuType != fmi2CoSimulation ? "only co-simulation is supported"
                                                          : "GUID does not match " MODEL_GUID);
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    {
        const char *name = instanceName ? instanceName : "";
        size_t n = strlen(name) + 1;
        c->name = (char *)malloc(n);
        if (!c->name) {
            free(c);
            return NULL;
        }
        memcpy(c->name, name, n);
    }
    if (functions) c->cb = *functions;
    c->logging = loggingOn ? 1 : 0;
    set_defaults(c);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return;
    free(c->name);
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *c = (Instance *)comp;
    (void)nCategories;
    (void)categories;
    if (!c) return fmi2Error;
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)comp;
    (void)toleranceDefined; (void)tolerance; (void)startTime; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi2Error;
    if (c->state != ST_INSTANTIATED) {
        logf_(c, fmi2Error, "logStatusError", "fmi2SetupExperiment is allowed only after fmi2Instantiate");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->state != ST_INSTANTIATED) {
        logf_(c, fmi2Error, "logStatusError", "fmi2EnterInitializationMode called twice");
        return fmi2Error;
    }
    c->state = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    double M_max;
    if (!c) return fmi2Error;
    if (c->state != ST_INIT) {
        logf_(c, fmi2Error, "logStatusError", "fmi2ExitInitializationMode outside initialization mode");
        return fmi2Error;
    }
    /* the checks of PiSpeedController.exit_initialization_mode, same messages */
    if (!isfinite(c->value[VR_KP])) {
        c->state = ST_ERROR;
        return fail(c, "%s must be finite, got %g", "Kp", c->value[VR_KP]);
    }
    if (!isfinite(c->value[VR_KI])) {
        c->state = ST_ERROR;
        return fail(c, "%s must be finite, got %g", "Ki", c->value[VR_KI]);
    }
    M_max = c->value[VR_M_MAX];
    if (isnan(M_max) || M_max <= 0.0) {
        c->state = ST_ERROR;
        return fail(c, "%s must be > 0 N.m (inf = no limit), got %g", "M_max", M_max);
    }
    c->integral = 0.0;
    c->state = ST_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    c->state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    set_defaults(c);
    return fmi2OK;
}

/* ---- values -------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS) {
            logf_(c, fmi2Error, "logStatusError", "fmi2GetReal: no Real with value reference %u", vr[i]);
            return fmi2Error;
        }
        value[i] = c->value[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS || vr[i] == VR_M) {
            logf_(c, fmi2Error, "logStatusError", "fmi2SetReal: value reference %u is not a parameter or input",
                  vr[i]);
            return fmi2Error;
        }
        if (vr[i] <= VR_M_MAX && c->state != ST_INSTANTIATED && c->state != ST_INIT) {
            logf_(c, fmi2Error, "logStatusError",
                  "fmi2SetReal: %s is a fixed parameter, settable only before initialization ends",
                  NAMES[vr[i]]);
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; i++) c->value[vr[i]] = value[i];
    return fmi2OK;
}

static fmi2Status no_such(Instance *c, const char *fn, size_t nvr) {
    if (nvr == 0) return fmi2OK;
    logf_(c, fmi2Error, "logStatusError", "%s: this FMU has no variables of that type", fn);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr; (void)value;
    return no_such((Instance *)c, "fmi2GetInteger", nvr);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return no_such((Instance *)c, "fmi2GetBoolean", nvr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return no_such((Instance *)c, "fmi2GetString", nvr);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr; (void)value;
    return no_such((Instance *)c, "fmi2SetInteger", nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return no_such((Instance *)c, "fmi2SetBoolean", nvr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return no_such((Instance *)c, "fmi2SetString", nvr);
}

/* ---- not supported (declared so in the model description) ---------------- */

static fmi2Status unsupported(fmi2Component comp, const char *fn) {
    logf_((Instance *)comp, fmi2Error, "logStatusError", "%s is not supported", fn);
    return fmi2Error;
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
    Instance *c = (Instance *)comp;
    double err, integral, M, M_max;
    (void)currentCommunicationPoint;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (c->state != ST_STEP) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DoStep before initialization ended or after an error");
        return fmi2Error;
    }
#ifdef AGV_FAULT_ERROR_AT
    /* Test builds only (tests/test_faults.py): fail with fmi2Error from this time on. */
    if (currentCommunicationPoint >= AGV_FAULT_ERROR_AT) {
        logf_(c, fmi2Error, "logStatusError", "injected fmi2Error at t = %g s",
              currentCommunicationPoint);
        c->state = ST_ERROR;
        return fmi2Error;
    }
#endif
    /* agv_laws.control.PiController.step, operation for operation */
    M_max = c->value[VR_M_MAX];
    err = c->value[VR_V_REF] - c->value[VR_V];
    integral = c->integral + err * communicationStepSize;
    M = c->value[VR_KP] * err + c->value[VR_KI] * integral;
    if (M > M_max) {
        M = M_max;
        if (err < 0.0) c->integral = integral;
    } else if (M < -M_max) {
        M = -M_max;
        if (err > 0.0) c->integral = integral;
    } else {
        c->integral = integral;
    }
    c->value[VR_M] = M;
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
