/* pythonfmu3_guard: the x86_64-linux binary of every FMI 3.0 pythonfmu3 FMU, in front of
 * pythonfmu3's own (issue #32); the FMI 3.0 counterpart of pythonfmu_guard.c.
 *
 * pythonfmu3 0.3.4 turns every Python exception into fmi3Fatal (and releases the instance's
 * Python objects), so an FMI 3.0 pythonfmu3 FMU cannot refuse a write to a fixed parameter
 * after initialisation with fmi3Error. This library is binaries/x86_64-linux/<id>.so; it
 * loads pythonfmu3's binary, renamed <id>_pythonfmu.so in the same directory (GUARD_BINARY),
 * with RTLD_LOCAL when it is loaded itself, and answers fmi3Error with a log line, without
 * forwarding (the instance runs on), what the native runtime refuses:
 *   - fmi3Get/Set{Float64,Int32,Int64,UInt64,Boolean,String} with nvr > 0 and a NULL array,
 *     nValues other than nvr (these FMUs have no arrays), a value reference of no variable
 *     of that type (the other four types: this FMU has none);
 *   - between fmi3ExitInitializationMode and fmi3Reset, a write to a fixed parameter or an
 *     output; at any time a write to a calculated output, a local or the independent variable.
 * The variables come from guard_table.h, generated from the FMU's own modelDescription.xml
 * (orchestrator/building/fmi3.py: guard_table). The phase of an instance travels with its
 * states as in pythonfmu_guard.c (states taken before initialisation ended are remembered,
 * and serialised bytes carry a trailer with the phase). Every other FMI 3.0 function is a
 * jump to pythonfmu3's (GUARD_FORWARD: no argument touched, whatever its signature).
 * What both guards share is pythonfmu_guard_core.h; this file is FMI 3.0's entry points on it.
 */
#define _GNU_SOURCE /* dladdr, in pythonfmu_guard_core.h */
#include "fmi3Functions.h"

#define GUARD_STATUS fmi3Status
#define GUARD_OK fmi3OK
#define GUARD_WARNING fmi3Warning
#define GUARD_ERROR fmi3Error
#define GUARD_LOGGER fmi3LogMessageCallback
#define GUARD_ENV fmi3InstanceEnvironment
#define GUARD_VR fmi3ValueReference
#define GUARD_LOCAL_TEXT "a local or the independent variable, not settable"
#define GUARD_NO_VARIABLES(type) 1
#include "pythonfmu_guard_core.h"

static void say(record *r, const char *text) {
    if (r && r->logger) r->logger(r->env, fmi3Error, "logStatusError", text);
}

/* the functions the guard defines itself (the rest: GUARD_FORWARD) */
#define GUARD_OWN(X) \
    X(GetVersion) X(InstantiateCoSimulation) X(InstantiateModelExchange) X(FreeInstance) X(ExitInitializationMode) X(Reset) \
    X(GetFMUState) X(SetFMUState) X(FreeFMUState) X(SerializedFMUStateSize) \
    X(SerializeFMUState) X(DeserializeFMUState) X(GetFloat64) X(SetFloat64) X(GetInt32) \
    X(SetInt32) X(GetInt64) X(SetInt64) X(GetUInt64) X(SetUInt64) X(GetBoolean) X(SetBoolean) \
    X(GetString) X(SetString)
#define GUARD_FORWARDED(X) \
    X(ActivateModelPartition) X(CompletedIntegratorStep) X(DoStep) X(EnterConfigurationMode) \
    X(EnterContinuousTimeMode) X(EnterEventMode) X(EnterInitializationMode) X(EnterStepMode) \
    X(EvaluateDiscreteStates) X(ExitConfigurationMode) X(GetAdjointDerivative) X(GetBinary) \
    X(GetClock) X(GetContinuousStateDerivatives) X(GetContinuousStates) \
    X(GetDirectionalDerivative) X(GetEventIndicators) X(GetFloat32) X(GetInt16) X(GetInt8) \
    X(GetIntervalDecimal) X(GetIntervalFraction) X(GetNominalsOfContinuousStates) \
    X(GetNumberOfContinuousStates) X(GetNumberOfEventIndicators) \
    X(GetNumberOfVariableDependencies) X(GetOutputDerivatives) X(GetShiftDecimal) \
    X(GetShiftFraction) X(GetUInt16) X(GetUInt32) X(GetUInt8) X(GetVariableDependencies) \
    X(InstantiateScheduledExecution) X(SetBinary) X(SetClock) \
    X(SetContinuousStates) X(SetDebugLogging) X(SetFloat32) X(SetInt16) X(SetInt8) \
    X(SetIntervalDecimal) X(SetIntervalFraction) X(SetShiftDecimal) X(SetShiftFraction) \
    X(SetTime) X(SetUInt16) X(SetUInt32) X(SetUInt8) X(Terminate) X(UpdateDiscreteStates)

static struct {
#define X(f) fmi3##f##TYPE *f;
    GUARD_OWN(X)
#undef X
} inner;

/* the forwarded functions' targets, read by the jumps below (hidden: not exported) */
#define X(f) __attribute__((visibility("hidden"))) void *guard_to_##f;
GUARD_FORWARDED(X)
#undef X

static fmi3Status not_loaded(void) { return fmi3Error; }

/* fmi3<f>: jmp *guard_to_<f>(%rip): the caller's arguments and return address untouched */
#define X(f) __asm__(".text\n.globl fmi3" #f "\n.type fmi3" #f ", @function\nfmi3" #f ":\n" \
                     "\tjmp *guard_to_" #f "(%rip)\n.size fmi3" #f ", .-fmi3" #f "\n");
GUARD_FORWARDED(X)
#undef X

/* at load: pythonfmu3's binary from this library's directory, every function bound (else
 * each forwarded function answers fmi3Error and instantiation logs load_error) */
__attribute__((constructor)) static void load(void) {
    void *h;
    int done = 0;
#define X(f) guard_to_##f = (void *)not_loaded;
    GUARD_FORWARDED(X)
#undef X
    if ((h = guard_open("pythonfmu3's binary")) != NULL) {
        done = 1;
#define X(f) if (!(inner.f = (fmi3##f##TYPE *)dlsym(h, "fmi3" #f))) done = 0;
        GUARD_OWN(X)
#undef X
#define X(f) { void *p = dlsym(h, "fmi3" #f); if (p) guard_to_##f = p; else done = 0; }
        GUARD_FORWARDED(X)
#undef X
        if (!done) snprintf(load_error, sizeof load_error, "%s lacks an FMI 3.0 function", GUARD_BINARY);
    }
    __atomic_store_n(&loaded, done ? 1 : -1, __ATOMIC_RELEASE);
}

/* ---- the functions the guard defines -------------------------------------------- */

const char *fmi3GetVersion(void) { return loaded > 0 ? inner.GetVersion() : fmi3Version; }

/* the instance c (NULL: none) recorded with its logger; NULL if it cannot be */
static fmi3Instance registered(fmi3Instance c, fmi3LogMessageCallback logMessage,
                               fmi3InstanceEnvironment instanceEnvironment) {
    record *r;
    if (!c) return NULL;
    if (!(r = (record *)calloc(1, sizeof *r))) {
        inner.FreeInstance(c);
        return NULL;
    }
    r->key = c;
    r->logger = logMessage;
    r->env = instanceEnvironment;
    add(&instances, r);
    return c;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    fmi3Instance c;
    if (loaded <= 0) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", load_error);
        return NULL;
    }
    c = inner.InstantiateCoSimulation(instanceName, instantiationToken, resourcePath, visible,
                                      loggingOn, eventModeUsed, earlyReturnAllowed,
                                      requiredIntermediateVariables, nRequiredIntermediateVariables,
                                      instanceEnvironment, logMessage, intermediateUpdate);
    return registered(c, logMessage, instanceEnvironment);
}

/* a Model Exchange instance (the AgvPlant): registered, so refused as a co-simulation one */
fmi3Instance fmi3InstantiateModelExchange(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage) {
    if (loaded <= 0) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", load_error);
        return NULL;
    }
    return registered(inner.InstantiateModelExchange(instanceName, instantiationToken, resourcePath,
                                                     visible, loggingOn, instanceEnvironment,
                                                     logMessage),
                      logMessage, instanceEnvironment);
}

void fmi3FreeInstance(fmi3Instance c) {
    if (loaded <= 0) return;
    forget(c);
    inner.FreeInstance(c);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    READY(fmi3Error)
    fmi3Status st = inner.ExitInitializationMode(c);
    set_phase(c, st, 1);
    return st;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    READY(fmi3Error)
    fmi3Status st = inner.Reset(c);
    set_phase(c, st, 0);
    return st;
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    READY(fmi3Error)
    fmi3Status st = inner.GetFMUState(c, state);
    got_state(c, st, state);
    return st;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    READY(fmi3Error)
    fmi3Status st = inner.SetFMUState(c, state);
    set_state(c, st, state);
    return st;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    READY(fmi3Error)
    void *key = state ? *state : NULL;
    fmi3Status st = inner.FreeFMUState(c, state);
    if (key) drop(&early_states, key);
    return st;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState s, size_t *size) {
    READY(fmi3Error)
    fmi3Status st = inner.SerializedFMUStateSize(c, s, size);
    if (OK(st) && size) *size += GUARD_TRAILER_SIZE;
    return st;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState s, fmi3Byte b[], size_t size) {
    READY(fmi3Error)
    fmi3Status st;
    if (!b || size < GUARD_TRAILER_SIZE) {
        say(instance(c), "fmi3SerializeFMUState: NULL argument or a buffer smaller than "
                         "fmi3SerializedFMUStateSize");
        return fmi3Error;
    }
    st = inner.SerializeFMUState(c, s, b, size - GUARD_TRAILER_SIZE);
    if (OK(st)) seal(s, b, size);
    return st;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t size, fmi3FMUState *s) {
    READY(fmi3Error)
    int early = unseal(b, &size);
    fmi3Status st = inner.DeserializeFMUState(c, b, size, s);
    deserialized(c, st, s, early);
    return st;
}

/* ---- values: refused as the native twins refuse them (check) ------------------------ */

#define GUARD_VALUES(T, CT)                                                                        \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,              \
                          const CT value[], size_t nValues) {                                      \
        READY(fmi3Error)                                                                           \
        if (check(c, "fmi3Set" #T, #T, vr, nvr, value, nValues, GUARD_VARS_##T,                    \
                  GUARD_COUNT(GUARD_VARS_##T), 1))                                                 \
            return fmi3Error;                                                                      \
        return nvr ? inner.Set##T(c, vr, nvr, value, nValues) : fmi3OK;                            \
    }                                                                                              \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CT value[],   \
                          size_t nValues) {                                                        \
        READY(fmi3Error)                                                                           \
        if (check(c, "fmi3Get" #T, #T, vr, nvr, value, nValues, GUARD_VARS_##T,                    \
                  GUARD_COUNT(GUARD_VARS_##T), 0))                                                 \
            return fmi3Error;                                                                      \
        return nvr ? inner.Get##T(c, vr, nvr, value, nValues) : fmi3OK;                            \
    }
GUARD_VALUES(Float64, fmi3Float64)
GUARD_VALUES(Int32, fmi3Int32)
GUARD_VALUES(Int64, fmi3Int64)
GUARD_VALUES(UInt64, fmi3UInt64)
GUARD_VALUES(Boolean, fmi3Boolean)
GUARD_VALUES(String, fmi3String)
