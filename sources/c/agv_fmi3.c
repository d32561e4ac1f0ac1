/* agv_fmi3: the FMI 3.0 functions of every native FMU, on the runtime's core (agv_fmu.c,
 * agv_fmu.h): the same model file, the same values, checks and state bytes as the FMI 2.0
 * entry points (agv_fmi2.c); co-simulation, and Model Exchange for a model with continuous
 * states (AGV_MODEL_CONTINUOUS, agv_fmu.h).
 *
 * Written against the FMI 3.0 headers that fmpy ships (fmpy/c-code). The model description
 * (orchestrator/building/build_c3.py) declares co-simulation (and, for a model with
 * continuous states, Model Exchange), Float64 reals and Int32 integer parameters, time as
 * the independent variable (AGV_VR_TIME: the end of the last step, or in Model Exchange the
 * last fmi3SetTime), no event mode in co-simulation, no early return, no intermediate update,
 * FMU state and its serialisation. The rules, as in FMI 3.0's state machine (the values'
 * rules are the core's, agv_fmu.c):
 *   - fmi3EnterInitializationMode once after fmi3Instantiate... or fmi3Reset, with a
 *     finite start time (time's value until the first step); fmi3ExitInitializationMode
 *     enters step mode (eventModeUsed is ignored: hasEventMode="false"), or in Model
 *     Exchange event mode;
 *   - fmi3DoStep only in step mode, never after an fmi3Error (then only fmi3Reset and
 *     fmi3FreeInstance make sense); it never asks for event handling, never terminates the
 *     simulation and never returns early (earlyReturnAllowed is ignored), so its
 *     lastSuccessfulTime is the end of the step;
 *   - every variable is a scalar: a get or set with a count of values other than the count
 *     of value references is refused;
 *   - the other types (Float32, Int8 ... UInt64, Boolean, String, Binary, Clock) have no
 *     variables: a call with none is fmi3OK, with some fmi3Error;
 *   - what the model description does not declare is refused with fmi3Error and a line:
 *     model exchange for a model without continuous states, scheduled execution, event mode
 *     in co-simulation, configuration mode, clocks, directional and adjoint derivatives,
 *     output derivatives, variable dependencies.
 * Model Exchange (fmi3InstantiateModelExchange, for a model with continuous states):
 *   - fmi3ExitInitializationMode enters event mode; fmi3UpdateDiscreteStates (event mode:
 *     the model's event hook, its discrete update, which may refuse the parameters: then
 *     fmi3Error and the error state) reports whether it changed the states
 *     (valuesOfContinuousStatesChanged), never needs another iteration (the update is
 *     idempotent), never changes the nominals, and defines no time event;
 *     fmi3EnterContinuousTimeMode (event mode) and fmi3EnterEventMode
 *     (continuous-time mode) switch; fmi3CompletedIntegratorStep (continuous-time mode) never
 *     asks for an event or a termination;
 *   - fmi3SetContinuousStates only in continuous-time mode; fmi3SetTime (a finite time: the
 *     FMU state must stay restorable) in event and continuous-time mode; the states, their
 *     derivatives, nominals (1.0) and the model's event indicators can be read in both; the
 *     counts in any phase; a count other than the model's is refused;
 *   - the derivatives' variables der(<state>) and the event indicators' variables read the
 *     model's right-hand side and indicators at the current states and inputs, after
 *     initialisation, in either interface;
 *   - fmi3DoStep is refused, and the Model Exchange functions on a co-simulation instance.
 * Every fmi3Error is logged as one line with category logStatusError, with logging on or off.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "fmi3Functions.h"

#if AGV_FMI_VERSION != 3 || !defined(AGV_VR_TIME)
#error "agv_fmi3.c needs the fmu_vars.h of an FMI 3.0 model description"
#endif

/* the core's statuses are fmi3Status's (agv_fmu.h) */
typedef char agv_ok_is_fmi3OK[(int)fmi3OK == AGV_OK ? 1 : -1];
typedef char agv_failed_is_fmi3Error[(int)fmi3Error == AGV_FAILED ? 1 : -1];

const char *const agv_type_name[2] = {"Float64", "Int32"};

#if AGV_N_STATES > 0
static const unsigned int DERIVATIVES[AGV_N_STATES] = AGV_DERIVATIVES;
#endif
#if AGV_N_EVENT_INDICATORS > 0
static const unsigned int INDICATORS[AGV_N_EVENT_INDICATORS] = AGV_EVENT_INDICATORS;
#endif

/* the model's continuous states, if its interface declares them (else NULL) */
static const agv_continuous *continuous(void) {
#if AGV_N_STATES > 0
    return agv_this_model.continuous;
#else
    return NULL;
#endif
}

/* what an FMI 3.0 instance keeps of its host: the instance environment and the logger */
typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} host3;

static void emit3(const agv_instance *c, int status, const char *category, const char *message) {
    const host3 *h = (const host3 *)c->host;
    if (h->log) h->log(h->env, (fmi3Status)status, category, message);
}

#define INSTANCE(comp) agv_instance *c = (agv_instance *)(comp)
#define STATUS(x) ((fmi3Status)(x))

/* ---- common functions ---------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    INSTANCE(instance);
    (void)nCategories;
    (void)categories;
    if (!c) return fmi3Error;
    c->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

static void refuse_instance(fmi3InstanceEnvironment env, fmi3LogMessageCallback log, const char *why) {
    if (log) log(env, fmi3Error, "logStatusError", why);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    host3 h;
    (void)resourcePath; (void)visible;
    /* hasEventMode, canReturnEarlyAfterIntermediateUpdate and providesIntermediateUpdate are
     * "false": FMI 3.0 says the FMU ignores these */
    (void)eventModeUsed; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (!instantiationToken || strcmp(instantiationToken, AGV_GUID) != 0) {
        refuse_instance(instanceEnvironment, logMessage, "instantiation token does not match " AGV_GUID);
        return NULL;
    }
    h.env = instanceEnvironment;
    h.log = logMessage;
    return agv_new(instanceName, loggingOn, emit3, &h, sizeof h);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    host3 h;
    agv_instance *c;
    (void)resourcePath; (void)visible;
    if (!continuous()) { /* a model without continuous states */
        refuse_instance(instanceEnvironment, logMessage, "only co-simulation is supported");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, AGV_GUID) != 0) {
        refuse_instance(instanceEnvironment, logMessage, "instantiation token does not match " AGV_GUID);
        return NULL;
    }
    h.env = instanceEnvironment;
    h.log = logMessage;
    c = agv_new(instanceName, loggingOn, emit3, &h, sizeof h);
    if (c) c->model_exchange = 1;
    return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    refuse_instance(instanceEnvironment, logMessage, "only co-simulation is supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { agv_free((agv_instance *)instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    INSTANCE(instance);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi3Error;
    if (c->state != AGV_INSTANTIATED)
        return STATUS(agv_error(c, "fmi3EnterInitializationMode is allowed only once, after "
                                   "fmi3InstantiateCoSimulation, fmi3InstantiateModelExchange or fmi3Reset"));
    if (agv_start(c, "fmi3EnterInitializationMode", startTime) != AGV_OK) return fmi3Error;
    c->state = AGV_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    INSTANCE(instance);
    if (!c) return fmi3Error;
    if (c->state != AGV_INITIALIZATION)
        return STATUS(agv_error(c, "fmi3ExitInitializationMode outside initialization mode"));
    if (agv_initialize(c) != AGV_OK) return fmi3Error;
    if (c->model_exchange) c->state = AGV_EVENT_MODE; /* the initial event iteration follows */
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INSTANCE(instance);
    if (!c) return fmi3Error;
    c->state = AGV_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE(instance);
    if (!c) return fmi3Error;
    agv_reset(c);
    return fmi3OK;
}

/* ---- values -------------------------------------------------------------- */

/* fmi3OK if every variable asked for gets one value (all are scalars) */
static int scalars(agv_instance *c, const char *fn, size_t nvr, size_t nValues) {
    if (!c) return AGV_FAILED;
    if (nValues != nvr)
        return agv_error(c, "%s: %lu values for %lu value references (every variable is a scalar)", fn,
                         (unsigned long)nValues, (unsigned long)nvr);
    return AGV_OK;
}

#if AGV_N_STATES > 0
/* 1 if vr asks for a value reference in [first, last] */
static int asks_for(const fmi3ValueReference vr[], size_t nvr, unsigned int first, unsigned int last) {
    size_t k;
    for (k = 0; k < nvr; k++)
        if (vr[k] >= first && vr[k] <= last) return 1;
    return 0;
}

/* the values of the derivatives and of the event indicators, the model's right-hand side and
 * indicators now, if vr asks for one of them after initialisation (before it they read their
 * start value, 0) */
static void refresh_continuous(agv_instance *c, const fmi3ValueReference vr[], size_t nvr) {
    double dx[AGV_N_STATES];
    size_t k;
    if (!vr || (c->state != AGV_STEPPING && c->state != AGV_EVENT_MODE && c->state != AGV_CONTINUOUS_TIME))
        return;
    if (asks_for(vr, nvr, AGV_FIRST_DERIVATIVE, AGV_LAST_DERIVATIVE)) {
        agv_this_model.continuous->derivatives(c, dx);
        for (k = 0; k < AGV_N_STATES; k++) c->r[DERIVATIVES[k]] = dx[k];
    }
#if AGV_N_EVENT_INDICATORS > 0
    if (asks_for(vr, nvr, AGV_FIRST_EVENT_INDICATOR, AGV_LAST_EVENT_INDICATOR)) {
        double z[AGV_N_EVENT_INDICATORS];
        agv_this_model.continuous->indicators(c, z);
        for (k = 0; k < AGV_N_EVENT_INDICATORS; k++) c->r[INDICATORS[k]] = z[k];
    }
#endif
}
#endif

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    INSTANCE(instance);
    if (scalars(c, "fmi3GetFloat64", nvr, nValues) != AGV_OK) return fmi3Error;
#if AGV_N_STATES > 0
    refresh_continuous(c, vr, nvr);
#endif
    return STATUS(agv_get_real(c, "fmi3GetFloat64", vr, nvr, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    INSTANCE(instance);
    if (scalars(c, "fmi3SetFloat64", nvr, nValues) != AGV_OK) return fmi3Error;
    return STATUS(agv_set_real(c, "fmi3SetFloat64", vr, nvr, values));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    INSTANCE(instance);
    if (scalars(c, "fmi3GetInt32", nvr, nValues) != AGV_OK) return fmi3Error;
    return STATUS(agv_get_integer(c, "fmi3GetInt32", vr, nvr, values));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    INSTANCE(instance);
    if (scalars(c, "fmi3SetInt32", nvr, nValues) != AGV_OK) return fmi3Error;
    return STATUS(agv_set_integer(c, "fmi3SetInt32", vr, nvr, values));
}

/* the types without variables: fmi3OK for none, else fmi3Error */
#define NO_SUCH_GET(fn, T)                                                                              \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T values[], size_t nValues) { \
        (void)vr; (void)values; (void)nValues;                                                          \
        return STATUS(agv_no_such((agv_instance *)instance, #fn, nvr));                                 \
    }
#define NO_SUCH_SET(fn, T)                                                                              \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const T values[],   \
                  size_t nValues) {                                                                     \
        (void)vr; (void)values; (void)nValues;                                                          \
        return STATUS(agv_no_such((agv_instance *)instance, #fn, nvr));                                 \
    }

NO_SUCH_GET(fmi3GetFloat32, fmi3Float32)
NO_SUCH_GET(fmi3GetInt8, fmi3Int8)
NO_SUCH_GET(fmi3GetUInt8, fmi3UInt8)
NO_SUCH_GET(fmi3GetInt16, fmi3Int16)
NO_SUCH_GET(fmi3GetUInt16, fmi3UInt16)
NO_SUCH_GET(fmi3GetUInt32, fmi3UInt32)
NO_SUCH_GET(fmi3GetInt64, fmi3Int64)
NO_SUCH_GET(fmi3GetUInt64, fmi3UInt64)
NO_SUCH_GET(fmi3GetBoolean, fmi3Boolean)
NO_SUCH_GET(fmi3GetString, fmi3String)
NO_SUCH_SET(fmi3SetFloat32, fmi3Float32)
NO_SUCH_SET(fmi3SetInt8, fmi3Int8)
NO_SUCH_SET(fmi3SetUInt8, fmi3UInt8)
NO_SUCH_SET(fmi3SetInt16, fmi3Int16)
NO_SUCH_SET(fmi3SetUInt16, fmi3UInt16)
NO_SUCH_SET(fmi3SetUInt32, fmi3UInt32)
NO_SUCH_SET(fmi3SetInt64, fmi3Int64)
NO_SUCH_SET(fmi3SetUInt64, fmi3UInt64)
NO_SUCH_SET(fmi3SetBoolean, fmi3Boolean)
NO_SUCH_SET(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return STATUS(agv_no_such((agv_instance *)instance, "fmi3GetBinary", nvr));
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return STATUS(agv_no_such((agv_instance *)instance, "fmi3SetBinary", nvr));
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)values;
    return STATUS(agv_no_such((agv_instance *)instance, "fmi3GetClock", nvr));
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)values;
    return STATUS(agv_no_such((agv_instance *)instance, "fmi3SetClock", nvr));
}

/* ---- FMU state: the FMI 2.0 runtime's, the same bytes ----------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    return STATUS(agv_get_state((agv_instance *)instance, "fmi3GetFMUState", state));
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    return STATUS(agv_set_state((agv_instance *)instance, "fmi3SetFMUState", state));
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    if (!instance) return fmi3Error;
    agv_free_state(state);
    return fmi3OK;
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    return STATUS(agv_state_size((agv_instance *)instance, "fmi3SerializedFMUStateSize", state, size));
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte b[], size_t size) {
    return STATUS(agv_serialize((agv_instance *)instance, "fmi3SerializeFMUState", state, b, size));
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte b[], size_t size, fmi3FMUState *state) {
    return STATUS(agv_deserialize((agv_instance *)instance, "fmi3DeserializeFMUState", b, size, state));
}

/* ---- not supported (the model description declares none of it) ------------------- */

#define UNSUPPORTED(instance, fn) STATUS(agv_unsupported((agv_instance *)(instance), fn))

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return UNSUPPORTED(instance, "fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return UNSUPPORTED(instance, "fmi3GetVariableDependencies");
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return UNSUPPORTED(instance, "fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return UNSUPPORTED(instance, "fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return UNSUPPORTED(instance, "fmi3EnterConfigurationMode");
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return UNSUPPORTED(instance, "fmi3ExitConfigurationMode");
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return UNSUPPORTED(instance, "fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return UNSUPPORTED(instance, "fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    return UNSUPPORTED(instance, "fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return UNSUPPORTED(instance, "fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals;
    return UNSUPPORTED(instance, "fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return UNSUPPORTED(instance, "fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    return UNSUPPORTED(instance, "fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return UNSUPPORTED(instance, "fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return UNSUPPORTED(instance, "fmi3EvaluateDiscreteStates");
}
/* ---- Model Exchange ------------------------------------------------------------- */

/* bit masks of the phases a Model Exchange function is allowed in */
#define IN(phase) (1u << (phase))
#define EVENT_OR_CONTINUOUS (IN(AGV_EVENT_MODE) | IN(AGV_CONTINUOUS_TIME))
#define ANY_PHASE 0xffffu

static const char *phase_name(agv_state s) {
    switch (s) {
    case AGV_INSTANTIATED: return "the instantiated phase";
    case AGV_INITIALIZATION: return "initialization mode";
    case AGV_STEPPING: return "step mode";
    case AGV_TERMINATED: return "the terminated phase";
    case AGV_EVENT_MODE: return "event mode";
    case AGV_CONTINUOUS_TIME: return "continuous-time mode";
    default: return "the error state";
    }
}

/* AGV_OK if c is a Model Exchange instance in one of the phases `allowed`, else AGV_FAILED
 * after a logged line (a co-simulation instance: the function is not supported) */
static int me_call(agv_instance *c, const char *fn, unsigned allowed) {
    if (!c) return AGV_FAILED;
    if (!c->model_exchange) return agv_error(c, "%s is not supported by a co-simulation instance", fn);
    if (!(allowed & IN(c->state))) return agv_error(c, "%s is not allowed in %s", fn, phase_name(c->state));
    return AGV_OK;
}

/* AGV_OK if n, the count a host gives, is the model's count `want` and values is not NULL */
static int me_count(agv_instance *c, const char *fn, const void *values, size_t n, size_t want, const char *what) {
    if (n != want)
        return agv_error(c, "%s: %lu %s given, the model has %lu", fn, (unsigned long)n, what, (unsigned long)want);
    if (n > 0 && !values) return agv_error(c, "%s: NULL argument", fn);
    return AGV_OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    INSTANCE(instance);
    if (c && !c->model_exchange) return UNSUPPORTED(c, "fmi3EnterEventMode");
    if (me_call(c, "fmi3EnterEventMode", IN(AGV_CONTINUOUS_TIME)) != AGV_OK) return fmi3Error;
    c->state = AGV_EVENT_MODE;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    INSTANCE(instance);
    int changed = 0;
    if (c && !c->model_exchange) return UNSUPPORTED(c, "fmi3UpdateDiscreteStates");
    if (me_call(c, "fmi3UpdateDiscreteStates", IN(AGV_EVENT_MODE)) != AGV_OK) return fmi3Error;
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged ||
        !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime)
        return STATUS(agv_error(c, "fmi3UpdateDiscreteStates: NULL argument"));
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    if (continuous()->event(c, &changed) != 0) { /* the model refuses its parameters (logged) */
        c->state = AGV_ERROR;
        return fmi3Error;
    }
    *valuesOfContinuousStatesChanged = changed ? fmi3True : fmi3False;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    INSTANCE(instance);
    if (me_call(c, "fmi3EnterContinuousTimeMode", IN(AGV_EVENT_MODE)) != AGV_OK) return fmi3Error;
    c->state = AGV_CONTINUOUS_TIME;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    INSTANCE(instance);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (me_call(c, "fmi3CompletedIntegratorStep", IN(AGV_CONTINUOUS_TIME)) != AGV_OK) return fmi3Error;
    if (!enterEventMode || !terminateSimulation)
        return STATUS(agv_error(c, "fmi3CompletedIntegratorStep: NULL argument"));
    *enterEventMode = fmi3False; /* no step events */
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    INSTANCE(instance);
    if (me_call(c, "fmi3SetTime", EVENT_OR_CONTINUOUS) != AGV_OK) return fmi3Error;
    if (!isfinite(time)) /* a state with it could not be restored (agv_fmu.c) */
        return STATUS(agv_error(c, "fmi3SetTime: the time must be finite"));
    c->r[AGV_VR_TIME] = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    INSTANCE(instance);
    if (me_call(c, "fmi3SetContinuousStates", IN(AGV_CONTINUOUS_TIME)) != AGV_OK ||
        me_count(c, "fmi3SetContinuousStates", continuousStates, nContinuousStates, AGV_N_STATES,
                 "continuous states") != AGV_OK)
        return fmi3Error;
    continuous()->set_states(c, continuousStates);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    INSTANCE(instance);
    if (me_call(c, "fmi3GetContinuousStateDerivatives", EVENT_OR_CONTINUOUS) != AGV_OK ||
        me_count(c, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates, AGV_N_STATES,
                 "derivatives") != AGV_OK)
        return fmi3Error;
    continuous()->derivatives(c, derivatives);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    INSTANCE(instance);
    if (me_call(c, "fmi3GetEventIndicators", EVENT_OR_CONTINUOUS) != AGV_OK ||
        me_count(c, "fmi3GetEventIndicators", eventIndicators, nEventIndicators, continuous()->n_indicators,
                 "event indicators") != AGV_OK)
        return fmi3Error;
    if (nEventIndicators > 0) continuous()->indicators(c, eventIndicators);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    INSTANCE(instance);
    if (me_call(c, "fmi3GetContinuousStates", EVENT_OR_CONTINUOUS) != AGV_OK ||
        me_count(c, "fmi3GetContinuousStates", continuousStates, nContinuousStates, AGV_N_STATES,
                 "continuous states") != AGV_OK)
        return fmi3Error;
    continuous()->get_states(c, continuousStates);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    INSTANCE(instance);
    size_t k;
    if (me_call(c, "fmi3GetNominalsOfContinuousStates", EVENT_OR_CONTINUOUS) != AGV_OK ||
        me_count(c, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates, AGV_N_STATES,
                 "continuous states") != AGV_OK)
        return fmi3Error;
    for (k = 0; k < nContinuousStates; k++) nominals[k] = 1.0; /* the Python twin's, pythonfmu3's default */
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    INSTANCE(instance);
    if (me_call(c, "fmi3GetNumberOfEventIndicators", ANY_PHASE) != AGV_OK) return fmi3Error;
    if (!nEventIndicators) return STATUS(agv_error(c, "fmi3GetNumberOfEventIndicators: NULL argument"));
    *nEventIndicators = continuous()->n_indicators;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    INSTANCE(instance);
    if (me_call(c, "fmi3GetNumberOfContinuousStates", ANY_PHASE) != AGV_OK) return fmi3Error;
    if (!nContinuousStates) return STATUS(agv_error(c, "fmi3GetNumberOfContinuousStates: NULL argument"));
    *nContinuousStates = AGV_N_STATES;
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return UNSUPPORTED(instance, "fmi3ActivateModelPartition");
}

/* ---- co-simulation ------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    /* step mode follows fmi3ExitInitializationMode directly: there is no event mode to leave */
    return UNSUPPORTED(instance, "fmi3EnterStepMode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return UNSUPPORTED(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    INSTANCE(instance);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi3Error;
    if (c->model_exchange) return STATUS(agv_error(c, "fmi3DoStep: a Model Exchange instance does not step"));
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return STATUS(agv_error(c, "fmi3DoStep: NULL argument"));
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = c->r[AGV_VR_TIME];
    if (c->state != AGV_STEPPING)
        return STATUS(agv_error(c, "fmi3DoStep before initialization ended, after fmi3Terminate or after "
                                   "an error"));
#ifdef AGV_FAULT_ERROR_AT
    /* Test builds only (tests/robustness/test_faults.py): fail with fmi3Error from this time on. */
    if (currentCommunicationPoint >= AGV_FAULT_ERROR_AT) {
        c->state = AGV_ERROR;
        return STATUS(agv_error(c, "injected fmi3Error at t = %g s", currentCommunicationPoint));
    }
#endif
    if (agv_step(c, currentCommunicationPoint, communicationStepSize) != AGV_OK) return fmi3Error;
    *lastSuccessfulTime = c->r[AGV_VR_TIME]; /* the end of the step: no early return */
    return fmi3OK;
}
