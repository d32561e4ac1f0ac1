/* pythonfmu_guard: the linux64 binary of every pythonfmu FMU, in front of pythonfmu's own.
 *
 * pythonfmu 0.7.0 turns every Python exception into fmi2Fatal, so a pythonfmu FMU cannot
 * refuse a write to a fixed parameter after initialisation with fmi2Error, as FMI 2.0
 * requires (docs/fmi-notes.md). This library is binaries/linux64/<modelIdentifier>.so; it
 * loads pythonfmu's binary, renamed <modelIdentifier>_pythonfmu.so in the same directory
 * (GUARD_BINARY), with RTLD_LOCAL on the first call and forwards every FMI 2.0 call to it
 * unchanged, except what the native twins' runtime (sources/c/agv_fmu.c) refuses and
 * pythonfmu would answer with fmi2Fatal (the instance dead) or a crash; the guard answers
 * those fmi2Error with the twins' log line, without forwarding, and the instance runs on:
 *   - fmi2Get/Set{Real,Integer,Boolean,String} with nvr > 0 and a NULL array;
 *   - a value reference of no variable of that type (wrong type, unknown; Boolean and
 *     String: this FMU has none);
 *   - between fmi2ExitInitializationMode and fmi2Reset of an instance, a write to a fixed
 *     parameter or an output (FMI 2.0: then only inputs and tunable parameters); at any
 *     time a write to a constant, a calculated output or a local variable.
 * The variables come from guard_table.h, generated at build time from the FMU's own
 * modelDescription.xml (orchestrator/building/guard.py). Instances are tracked by their
 * component pointer (fmi2Instantiate adds, fmi2FreeInstance removes); fmi2SetFMUstate sets
 * the phase of the state restored: a state taken before the end of initialisation is
 * remembered as such, also through serialisation (the guard appends GUARD_TRAILER and the
 * phase to pythonfmu's bytes and strips them again); any other state (also bytes without
 * the trailer) is after it. pythonfmu's library is never unloaded (unloading it while the
 * interpreter lives crashes the garbage collector), and neither is this one (RTLD_NODELETE:
 * Ecos closes and reopens an FMU's library between two of its instances, which reset the
 * records of the first).
 *
 * What both guards share (the kinds and their refusal, the instance registry, the phase
 * trailer, loading the inner binary) is pythonfmu_guard_core.h; this file is FMI 2.0's entry
 * points on it, as pythonfmu3_guard.c is FMI 3.0's.
 */
#define _GNU_SOURCE /* dladdr, in pythonfmu_guard_core.h */
#include "fmi2Functions.h"

#define GUARD_STATUS fmi2Status
#define GUARD_OK fmi2OK
#define GUARD_WARNING fmi2Warning
#define GUARD_ERROR fmi2Error
#define GUARD_LOGGER fmi2CallbackLogger
#define GUARD_ENV fmi2ComponentEnvironment
#define GUARD_VR fmi2ValueReference
#define GUARD_LOCAL_TEXT "a local variable, not settable"
#define GUARD_NO_VARIABLES(type) ((type)[0] == 'B' || (type)[0] == 'S')
#include "pythonfmu_guard_core.h"

/* the host formats the message printf-style: pass it as an argument, never as format */
static void say(record *r, const char *text) {
    if (r && r->logger) r->logger(r->env, r->name, fmi2Error, "logStatusError", "%s", text);
}

/* every FMI 2.0 function: X(name) */
#define GUARD_FUNCTIONS(X) \
    X(GetTypesPlatform) X(GetVersion) X(SetDebugLogging) X(Instantiate) X(FreeInstance) \
    X(SetupExperiment) X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate) \
    X(Reset) X(GetReal) X(GetInteger) X(GetBoolean) X(GetString) X(SetReal) X(SetInteger) \
    X(SetBoolean) X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate) \
    X(SerializedFMUstateSize) X(SerializeFMUstate) X(DeSerializeFMUstate) \
    X(GetDirectionalDerivative) X(SetRealInputDerivatives) X(GetRealOutputDerivatives) \
    X(DoStep) X(CancelStep) X(GetStatus) X(GetRealStatus) X(GetIntegerStatus) \
    X(GetBooleanStatus) X(GetStringStatus)

static struct {
#define X(f) fmi2##f##TYPE *f;
    GUARD_FUNCTIONS(X)
#undef X
} inner;

/* Load pythonfmu's binary from this library's directory (once); 1 if loaded. */
static int load(void) {
    void *h;
    int done;
    take();
    done = loaded;
    if (done) {
        give();
        return done > 0;
    }
    if ((h = guard_open("pythonfmu's binary")) != NULL) {
        done = 1;
#define X(f) if (!(inner.f = (fmi2##f##TYPE *)dlsym(h, "fmi2" #f))) done = 0;
        GUARD_FUNCTIONS(X)
#undef X
        if (!done) snprintf(load_error, sizeof load_error, "%s lacks an FMI 2.0 function", GUARD_BINARY);
    }
    __atomic_store_n(&loaded, done ? 1 : -1, __ATOMIC_RELEASE);
    give();
    return done;
}

/* ---- the exported functions ------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return load() ? inner.GetTypesPlatform() : fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return load() ? inner.GetVersion() : fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmi2Component c;
    record *r;
    const char *name = instanceName ? instanceName : "";
    if (!load()) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "%s", load_error);
        return NULL;
    }
    c = inner.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
    if (!c) return NULL;
    r = (record *)calloc(1, sizeof *r);
    if (!r || !(r->name = (char *)malloc(strlen(name) + 1))) {
        free(r);
        inner.FreeInstance(c);
        return NULL;
    }
    strcpy(r->name, name);
    r->key = c;
    if (functions) {
        r->logger = functions->logger;
        r->env = functions->componentEnvironment;
    }
    add(&instances, r);
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    READY()
    forget(c);
    inner.FreeInstance(c);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    READY(fmi2Error)
    fmi2Status st = inner.ExitInitializationMode(c);
    set_phase(c, st, 1);
    return st;
}

fmi2Status fmi2Reset(fmi2Component c) {
    READY(fmi2Error)
    fmi2Status st = inner.Reset(c);
    set_phase(c, st, 0);
    return st;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    READY(fmi2Error)
    fmi2Status st = inner.GetFMUstate(c, state);
    got_state(c, st, state);
    return st;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    READY(fmi2Error)
    fmi2Status st = inner.SetFMUstate(c, state);
    set_state(c, st, state);
    return st;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    READY(fmi2Error)
    void *key = state ? *state : NULL;
    fmi2Status st = inner.FreeFMUstate(c, state);
    if (key) drop(&early_states, key);
    return st;
}

/* ---- values: refused as the native twins refuse them (check) ------------------------ */

#define GUARD_VALUES(T, CT)                                                                       \
    fmi2Status fmi2Set##T(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,             \
                          const CT value[]) {                                                     \
        READY(fmi2Error)                                                                          \
        if (check(c, "fmi2Set" #T, #T, vr, nvr, value, nvr, GUARD_VARS_##T,                      \
                  GUARD_COUNT(GUARD_VARS_##T), 1))                                                \
            return fmi2Error;                                                                     \
        return nvr ? inner.Set##T(c, vr, nvr, value) : fmi2OK;                                    \
    }                                                                                             \
    fmi2Status fmi2Get##T(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CT value[]) { \
        READY(fmi2Error)                                                                          \
        if (check(c, "fmi2Get" #T, #T, vr, nvr, value, nvr, GUARD_VARS_##T,                       \
                  GUARD_COUNT(GUARD_VARS_##T), 0))                                                \
            return fmi2Error;                                                                     \
        return nvr ? inner.Get##T(c, vr, nvr, value) : fmi2OK;                                    \
    }
GUARD_VALUES(Real, fmi2Real)
GUARD_VALUES(Integer, fmi2Integer)
GUARD_VALUES(Boolean, fmi2Boolean)
GUARD_VALUES(String, fmi2String)

/* ---- serialised states: the phase travels with pythonfmu's bytes (seal, unseal) ------ */

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    READY(fmi2Error)
    fmi2Status st = inner.SerializedFMUstateSize(c, s, size);
    if (OK(st) && size) *size += GUARD_TRAILER_SIZE;
    return st;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) {
    READY(fmi2Error)
    fmi2Status st;
    if (!b || size < GUARD_TRAILER_SIZE) {
        say(instance(c), "fmi2SerializeFMUstate: NULL argument or a buffer smaller than "
                         "fmi2SerializedFMUstateSize");
        return fmi2Error;
    }
    st = inner.SerializeFMUstate(c, s, b, size - GUARD_TRAILER_SIZE);
    if (OK(st)) seal(s, b, size);
    return st;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s) {
    READY(fmi2Error)
    int early = unseal(b, &size);
    fmi2Status st = inner.DeSerializeFMUstate(c, b, size, s);
    deserialized(c, st, s, early);
    return st;
}

/* ---- forwarded unchanged ------------------------------------------------------ */

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    READY(fmi2Error) return inner.SetDebugLogging(c, on, n, cat);
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop) {
    READY(fmi2Error) return inner.SetupExperiment(c, tolDef, tol, start, stopDef, stop);
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { READY(fmi2Error) return inner.EnterInitializationMode(c); }
fmi2Status fmi2Terminate(fmi2Component c) { READY(fmi2Error) return inner.Terminate(c); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[],
                                        fmi2Real dz[]) {
    READY(fmi2Error) return inner.GetDirectionalDerivative(c, u, nu, z, nz, du, dz);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    READY(fmi2Error) return inner.SetRealInputDerivatives(c, vr, n, order, v);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    READY(fmi2Error) return inner.GetRealOutputDerivatives(c, vr, n, order, v);
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    READY(fmi2Error) return inner.DoStep(c, t, h, noSetPrior);
}
fmi2Status fmi2CancelStep(fmi2Component c) { READY(fmi2Error) return inner.CancelStep(c); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    READY(fmi2Error) return inner.GetStatus(c, k, v);
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    READY(fmi2Error) return inner.GetRealStatus(c, k, v);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    READY(fmi2Error) return inner.GetIntegerStatus(c, k, v);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    READY(fmi2Error) return inner.GetBooleanStatus(c, k, v);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    READY(fmi2Error) return inner.GetStringStatus(c, k, v);
}
