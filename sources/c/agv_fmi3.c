/* agv_fmi3: the FMI 3.0 co-simulation entry points of the native twins, on the FMI 2.0 runtime.
 *
 * A native FMI 3.0 twin is the same model file (sources/c/<Name>C.c) and the same runtime
 * (agv_fmu.c, agv_pymath.c) as the FMI 2.0 twin: orchestrator/building/native3.py compiles
 * agv_fmu.c through agv_fmu2_hidden.c, which gives every fmi2 function the prefix agv2_ and
 * hides it, and this file implements the fmi3 functions on those: fmi3SetFloat64 is
 * fmi2SetReal, fmi3GetInt32 fmi2GetInteger, fmi3DoStep fmi2DoStep, the FMU state functions
 * the FMI 2.0 ones, and so on, so every value, check, refusal and state byte is the FMI 2.0
 * twin's. What FMI 3.0 adds:
 *   - fmi3EnterInitializationMode carries the experiment (fmi2SetupExperiment, then
 *     fmi2EnterInitializationMode);
 *   - nValues must equal nValueReferences (these FMUs have no arrays);
 *   - fmi3DoStep never sets eventHandlingNeeded, terminateSimulation or earlyReturn, and
 *     lastSuccessfulTime is the end of the step when it succeeded;
 *   - log messages are formatted here (the FMI 2.0 logger takes printf arguments), name the
 *     fmi3 function the host called (NAMES) and go to logMessage with the instance environment;
 *   - the other variable types (this FMU has none), Model Exchange, Scheduled Execution,
 *     clocks, configuration and event mode, derivatives and intermediate updates are refused
 *     with fmi3Error and a log line (NULL for the other instantiate functions).
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#include "fmi3Functions.h"

/* the FMI 2.0 runtime, prefixed and hidden (agv_fmu2_hidden.c) */
#define AGV2(f) extern fmi2##f##TYPE agv2_fmi2##f;
AGV2(Instantiate) AGV2(FreeInstance) AGV2(SetDebugLogging) AGV2(SetupExperiment)
AGV2(EnterInitializationMode) AGV2(ExitInitializationMode) AGV2(Terminate) AGV2(Reset)
AGV2(GetReal) AGV2(SetReal) AGV2(GetInteger) AGV2(SetInteger) AGV2(GetFMUstate)
AGV2(SetFMUstate) AGV2(FreeFMUstate) AGV2(SerializedFMUstateSize) AGV2(SerializeFMUstate)
AGV2(DeSerializeFMUstate) AGV2(DoStep)
#undef AGV2

typedef struct {
    fmi2Component c;                /* the FMI 2.0 instance */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    char name[64];
} agv3_instance;

#define INNER(inst) (((agv3_instance *)(inst))->c)
#define NEED(inst) if (!(inst)) return fmi3Error;

/* the FMI 2.0 runtime's function names in its messages, as the FMI 3.0 host called them */
static const char *const NAMES[][2] = {
    {"fmi2SetReal", "fmi3SetFloat64"}, {"fmi2GetReal", "fmi3GetFloat64"},
    {"fmi2SetInteger", "fmi3SetInt32"}, {"fmi2GetInteger", "fmi3GetInt32"},
    {"fmi2SetupExperiment", "fmi3EnterInitializationMode"},
    {"fmi2EnterInitializationMode", "fmi3EnterInitializationMode"},
    {"fmi2ExitInitializationMode", "fmi3ExitInitializationMode"}, {"fmi2Instantiate", "fmi3InstantiateCoSimulation"},
    {"fmi2Reset", "fmi3Reset"}, {"fmi2DoStep", "fmi3DoStep"}, {"fmi2GetFMUstate", "fmi3GetFMUState"},
    {"fmi2SetFMUstate", "fmi3SetFMUState"}, {"fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"},
    {"fmi2SerializeFMUstate", "fmi3SerializeFMUState"}, {"fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"},
    {NULL, NULL}};

/* ``text`` with each whole name of NAMES replaced, into ``out`` (``size`` bytes) */
static void renamed(const char *text, char *out, size_t size) {
    size_t o = 0;
    while (*text && o + 1 < size) {
        int k, done = 0;
        for (k = 0; NAMES[k][0] && !done; k++) {
            size_t n = strlen(NAMES[k][0]);
            char next = text[n];
            if (strncmp(text, NAMES[k][0], n) == 0 && !((next >= 'A' && next <= 'Z') || (next >= 'a' && next <= 'z'))) {
                int w = snprintf(out + o, size - o, "%s", NAMES[k][1]);
                o += w > 0 ? (size_t)w : 0;
                if (o >= size) o = size - 1;
                text += n;
                done = 1;
            }
        }
        if (!done) out[o++] = *text++;
    }
    out[o < size ? o : size - 1] = '\0';
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    agv3_instance *w = (agv3_instance *)env;
    char buf[1024], out[1280];
    va_list ap;
    (void)name;
    if (!w || !w->log) return;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    renamed(buf, out, sizeof out);
    w->log(w->env, (fmi3Status)status, category, out);
}

static fmi3Status refuse(fmi3Instance inst, const char *fn, const char *why) {
    agv3_instance *w = (agv3_instance *)inst;
    char buf[256];
    if (w && w->log) {
        snprintf(buf, sizeof buf, "%s: %s", fn, why);
        w->log(w->env, fmi3Error, "logStatusError", buf);
    }
    return fmi3Error;
}

/* ---- instance ------------------------------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    agv3_instance *w = (agv3_instance *)calloc(1, sizeof *w);
    fmi2CallbackFunctions cb;
    (void)resourcePath; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (!w) return NULL;
    w->env = instanceEnvironment;
    w->log = logMessage;
    snprintf(w->name, sizeof w->name, "%s", instanceName ? instanceName : "");
    memset(&cb, 0, sizeof cb);
    cb.logger = logger;
    cb.allocateMemory = calloc;
    cb.freeMemory = free;
    cb.componentEnvironment = w;
    w->c = agv2_fmi2Instantiate(instanceName, fmi2CoSimulation, instantiationToken, "", &cb,
                                visible ? fmi2True : fmi2False, loggingOn ? fmi2True : fmi2False);
    if (!w->c) {
        free(w);
        return NULL;
    }
    return w;
}

void fmi3FreeInstance(fmi3Instance inst) {
    if (!inst) return;
    agv2_fmi2FreeInstance(INNER(inst));
    free(inst);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance inst, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    NEED(inst)
    return (fmi3Status)agv2_fmi2SetDebugLogging(INNER(inst), loggingOn ? fmi2True : fmi2False,
                                                nCategories, categories);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance inst, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    fmi2Status st;
    NEED(inst)
    st = agv2_fmi2SetupExperiment(INNER(inst), toleranceDefined ? fmi2True : fmi2False, tolerance,
                                  startTime, stopTimeDefined ? fmi2True : fmi2False, stopTime);
    if (st > fmi2Warning) return (fmi3Status)st;
    return (fmi3Status)agv2_fmi2EnterInitializationMode(INNER(inst));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance inst) {
    NEED(inst) return (fmi3Status)agv2_fmi2ExitInitializationMode(INNER(inst));
}
fmi3Status fmi3Terminate(fmi3Instance inst) { NEED(inst) return (fmi3Status)agv2_fmi2Terminate(INNER(inst)); }
fmi3Status fmi3Reset(fmi3Instance inst) { NEED(inst) return (fmi3Status)agv2_fmi2Reset(INNER(inst)); }

/* ---- values: Float64 is Real, Int32 is Integer ---------------------------------- */

#define AGV_VALUES(T3, C3, T2)                                                                    \
    fmi3Status fmi3Get##T3(fmi3Instance inst, const fmi3ValueReference vr[], size_t nvr,          \
                           C3 values[], size_t nValues) {                                         \
        NEED(inst)                                                                                \
        if (nValues != nvr) return refuse(inst, "fmi3Get" #T3, "nValues differs from the number " \
                                          "of value references (this FMU has no arrays)");        \
        return (fmi3Status)agv2_fmi2Get##T2(INNER(inst), vr, nvr, values);                        \
    }                                                                                             \
    fmi3Status fmi3Set##T3(fmi3Instance inst, const fmi3ValueReference vr[], size_t nvr,          \
                           const C3 values[], size_t nValues) {                                   \
        NEED(inst)                                                                                \
        if (nValues != nvr) return refuse(inst, "fmi3Set" #T3, "nValues differs from the number " \
                                          "of value references (this FMU has no arrays)");        \
        return (fmi3Status)agv2_fmi2Set##T2(INNER(inst), vr, nvr, values);                        \
    }
AGV_VALUES(Float64, fmi3Float64, Real)
AGV_VALUES(Int32, fmi3Int32, Integer)

/* the types this FMU has no variables of */
#define AGV_NONE(T3, C3)                                                                          \
    fmi3Status fmi3Get##T3(fmi3Instance inst, const fmi3ValueReference vr[], size_t nvr,          \
                           C3 values[], size_t nValues) {                                         \
        (void)vr; (void)values; (void)nValues;                                                    \
        NEED(inst)                                                                                \
        return nvr ? refuse(inst, "fmi3Get" #T3, "this FMU has no variables of that type") : fmi3OK; \
    }                                                                                             \
    fmi3Status fmi3Set##T3(fmi3Instance inst, const fmi3ValueReference vr[], size_t nvr,          \
                           const C3 values[], size_t nValues) {                                   \
        (void)vr; (void)values; (void)nValues;                                                    \
        NEED(inst)                                                                                \
        return nvr ? refuse(inst, "fmi3Set" #T3, "this FMU has no variables of that type") : fmi3OK; \
    }
AGV_NONE(Float32, fmi3Float32)
AGV_NONE(Int8, fmi3Int8)
AGV_NONE(UInt8, fmi3UInt8)
AGV_NONE(Int16, fmi3Int16)
AGV_NONE(UInt16, fmi3UInt16)
AGV_NONE(UInt32, fmi3UInt32)
AGV_NONE(Int64, fmi3Int64)
AGV_NONE(UInt64, fmi3UInt64)
AGV_NONE(Boolean, fmi3Boolean)
AGV_NONE(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance inst, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    NEED(inst)
    return nvr ? refuse(inst, "fmi3GetBinary", "this FMU has no variables of that type") : fmi3OK;
}
fmi3Status fmi3SetBinary(fmi3Instance inst, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    NEED(inst)
    return nvr ? refuse(inst, "fmi3SetBinary", "this FMU has no variables of that type") : fmi3OK;
}
fmi3Status fmi3GetClock(fmi3Instance inst, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)values;
    NEED(inst)
    return nvr ? refuse(inst, "fmi3GetClock", "this FMU has no clocks") : fmi3OK;
}
fmi3Status fmi3SetClock(fmi3Instance inst, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)values;
    NEED(inst)
    return nvr ? refuse(inst, "fmi3SetClock", "this FMU has no clocks") : fmi3OK;
}

/* ---- stepping and the FMU state --------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance inst, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi2Status st;
    NEED(inst)
    st = agv2_fmi2DoStep(INNER(inst), currentCommunicationPoint, communicationStepSize,
                         noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime)
        *lastSuccessfulTime = st <= fmi2Warning ? currentCommunicationPoint + communicationStepSize
                                                : currentCommunicationPoint;
    return (fmi3Status)st;
}

fmi3Status fmi3GetFMUState(fmi3Instance inst, fmi3FMUState *state) {
    NEED(inst) return (fmi3Status)agv2_fmi2GetFMUstate(INNER(inst), (fmi2FMUstate *)state);
}
fmi3Status fmi3SetFMUState(fmi3Instance inst, fmi3FMUState state) {
    NEED(inst) return (fmi3Status)agv2_fmi2SetFMUstate(INNER(inst), (fmi2FMUstate)state);
}
fmi3Status fmi3FreeFMUState(fmi3Instance inst, fmi3FMUState *state) {
    NEED(inst) return (fmi3Status)agv2_fmi2FreeFMUstate(INNER(inst), (fmi2FMUstate *)state);
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance inst, fmi3FMUState state, size_t *size) {
    NEED(inst) return (fmi3Status)agv2_fmi2SerializedFMUstateSize(INNER(inst), (fmi2FMUstate)state, size);
}
fmi3Status fmi3SerializeFMUState(fmi3Instance inst, fmi3FMUState state, fmi3Byte b[], size_t size) {
    NEED(inst) return (fmi3Status)agv2_fmi2SerializeFMUstate(INNER(inst), (fmi2FMUstate)state, (fmi2Byte *)b, size);
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance inst, const fmi3Byte b[], size_t size, fmi3FMUState *state) {
    NEED(inst)
    return (fmi3Status)agv2_fmi2DeSerializeFMUstate(INNER(inst), (const fmi2Byte *)b, size, (fmi2FMUstate *)state);
}

/* ---- what these co-simulation FMUs do not do --------------------------------------- */

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", "only co-simulation is supported");
    return NULL;
}
fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", "only co-simulation is supported");
    return NULL;
}

#define AGV_UNSUPPORTED(name, ...) \
    fmi3Status fmi3##name(fmi3Instance inst, __VA_ARGS__) { return refuse(inst, "fmi3" #name, "not supported by this FMU"); }
#define AGV_UNSUPPORTED0(name) \
    fmi3Status fmi3##name(fmi3Instance inst) { return refuse(inst, "fmi3" #name, "not supported by this FMU"); }

#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
AGV_UNSUPPORTED0(EnterEventMode)
AGV_UNSUPPORTED0(EnterConfigurationMode)
AGV_UNSUPPORTED0(ExitConfigurationMode)
AGV_UNSUPPORTED0(EnterContinuousTimeMode)
AGV_UNSUPPORTED0(EnterStepMode)
AGV_UNSUPPORTED0(EvaluateDiscreteStates)
AGV_UNSUPPORTED(GetNumberOfVariableDependencies, fmi3ValueReference vr, size_t *n)
AGV_UNSUPPORTED(GetVariableDependencies, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                fmi3DependencyKind dependencyKinds[], size_t nDependencies)
AGV_UNSUPPORTED(GetDirectionalDerivative, const fmi3ValueReference unknowns[], size_t nUnknowns,
                const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                fmi3Float64 sensitivity[], size_t nSensitivity)
AGV_UNSUPPORTED(GetAdjointDerivative, const fmi3ValueReference unknowns[], size_t nUnknowns,
                const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                fmi3Float64 sensitivity[], size_t nSensitivity)
AGV_UNSUPPORTED(GetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
                fmi3IntervalQualifier qualifiers[])
AGV_UNSUPPORTED(GetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
AGV_UNSUPPORTED(GetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
AGV_UNSUPPORTED(GetShiftFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                fmi3UInt64 resolutions[])
AGV_UNSUPPORTED(SetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 intervals[])
AGV_UNSUPPORTED(SetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
                const fmi3UInt64 resolutions[])
AGV_UNSUPPORTED(SetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
AGV_UNSUPPORTED(SetShiftFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
                const fmi3UInt64 resolutions[])
AGV_UNSUPPORTED(UpdateDiscreteStates, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
AGV_UNSUPPORTED(CompletedIntegratorStep, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
AGV_UNSUPPORTED(SetTime, fmi3Float64 time)
AGV_UNSUPPORTED(SetContinuousStates, const fmi3Float64 continuousStates[], size_t nContinuousStates)
AGV_UNSUPPORTED(GetContinuousStateDerivatives, fmi3Float64 derivatives[], size_t nContinuousStates)
AGV_UNSUPPORTED(GetEventIndicators, fmi3Float64 eventIndicators[], size_t nEventIndicators)
AGV_UNSUPPORTED(GetContinuousStates, fmi3Float64 continuousStates[], size_t nContinuousStates)
AGV_UNSUPPORTED(GetNominalsOfContinuousStates, fmi3Float64 nominals[], size_t nContinuousStates)
AGV_UNSUPPORTED(GetNumberOfEventIndicators, size_t *nEventIndicators)
AGV_UNSUPPORTED(GetNumberOfContinuousStates, size_t *nContinuousStates)
AGV_UNSUPPORTED(GetOutputDerivatives, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
                fmi3Float64 values[], size_t nValues)
AGV_UNSUPPORTED(ActivateModelPartition, fmi3ValueReference clockReference, fmi3Float64 activationTime)
