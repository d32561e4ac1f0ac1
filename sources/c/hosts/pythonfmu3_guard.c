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
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

typedef enum {
    GUARD_NONE, GUARD_FIXED, GUARD_TUNABLE, GUARD_INPUT, GUARD_OUTPUT, GUARD_CALCULATED,
    GUARD_LOCAL, GUARD_CONSTANT
} guard_kind;

typedef struct {
    const char *name;
    guard_kind kind;
} guard_var;

#include "guard_table.h"

__asm__(".symver dlopen,dlopen@GLIBC_2.2.5");
__asm__(".symver dlsym,dlsym@GLIBC_2.2.5");
__asm__(".symver dladdr,dladdr@GLIBC_2.2.5");
__asm__(".symver dlerror,dlerror@GLIBC_2.2.5");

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

static int loaded; /* 1: every function bound; -1: loading failed */
static char load_error[1024];
static volatile char lock;

static void take(void) { while (__atomic_test_and_set(&lock, __ATOMIC_ACQUIRE)) {} }
static void give(void) { __atomic_clear(&lock, __ATOMIC_RELEASE); }

/* at load: pythonfmu3's binary from this library's directory, every function bound (else
 * each forwarded function answers fmi3Error and instantiation logs load_error) */
__attribute__((constructor)) static void load(void) {
    Dl_info me;
    char path[4096];
    const char *slash;
    void *h = NULL;
    int done = 0;
#define X(f) guard_to_##f = (void *)not_loaded;
    GUARD_FORWARDED(X)
#undef X
    if (!dladdr((const void *)&loaded, &me) || !me.dli_fname || !(slash = strrchr(me.dli_fname, '/'))) {
        snprintf(load_error, sizeof load_error, "cannot locate %s", GUARD_BINARY);
    } else if ((size_t)snprintf(path, sizeof path, "%.*s/%s", (int)(slash - me.dli_fname),
                                me.dli_fname, GUARD_BINARY) >= sizeof path) {
        snprintf(load_error, sizeof load_error, "path of %s too long", GUARD_BINARY);
    } else if (!dlopen(me.dli_fname, RTLD_LAZY | RTLD_NOLOAD | RTLD_NODELETE)) {
        snprintf(load_error, sizeof load_error, "cannot pin %s: %s", me.dli_fname, dlerror());
    } else if (!(h = dlopen(path, RTLD_NOW | RTLD_LOCAL))) {
        snprintf(load_error, sizeof load_error, "cannot load pythonfmu3's binary: %s", dlerror());
    } else {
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

/* ---- instances and states -------------------------------------------------- */

typedef struct record {
    struct record *next;
    void *key;          /* the instance (instances) or the FMU state (states) */
    void *owner;        /* states: the instance that saved it */
    int initialized;    /* 1 after fmi3ExitInitializationMode (until fmi3Reset) */
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
} record;

#define READY(fail) if (__atomic_load_n(&loaded, __ATOMIC_ACQUIRE) <= 0) return fail;

static record *instances, *early_states;

static record *find(record *list, void *key) {
    for (; list; list = list->next)
        if (list->key == key) return list;
    return NULL;
}

static void add(record **list, record *r) {
    take();
    r->next = *list;
    *list = r;
    give();
}

static void drop(record **list, void *key) {
    record **p, *r = NULL;
    take();
    for (p = list; *p; p = &(*p)->next)
        if ((*p)->key == key) {
            r = *p;
            *p = r->next;
            break;
        }
    give();
    free(r);
}

static record *instance(void *c) {
    record *r;
    take();
    r = find(instances, c);
    give();
    return r;
}

static int is_early(fmi3FMUState s) {
    int early;
    take();
    early = find(early_states, s) != NULL;
    give();
    return early;
}

static void remember_early(fmi3Instance c, fmi3FMUState s) {
    record *e;
    if (!s || is_early(s) || !(e = (record *)calloc(1, sizeof *e))) return;
    e->key = s;
    e->owner = c;
    add(&early_states, e);
}

static void say(record *r, const char *text) {
    if (r && r->logger) r->logger(r->env, fmi3Error, "logStatusError", text);
}

#define OK(st) ((st) == fmi3OK || (st) == fmi3Warning)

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
    record **p, *gone = NULL;
    if (loaded <= 0) return;
    drop(&instances, c);
    take();
    for (p = &early_states; *p;)
        if ((*p)->owner == c) {
            record *r = *p;
            *p = r->next;
            r->next = gone;
            gone = r;
        } else {
            p = &(*p)->next;
        }
    give();
    while (gone) {
        record *r = gone;
        gone = r->next;
        free(r);
    }
    inner.FreeInstance(c);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    READY(fmi3Error)
    fmi3Status st = inner.ExitInitializationMode(c);
    record *r = instance(c);
    if (r && OK(st)) r->initialized = 1;
    return st;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    READY(fmi3Error)
    fmi3Status st = inner.Reset(c);
    record *r = instance(c);
    if (r && OK(st)) r->initialized = 0;
    return st;
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    READY(fmi3Error)
    fmi3Status st = inner.GetFMUState(c, state);
    record *r = instance(c);
    if (r && OK(st) && state && *state) {
        if (!r->initialized)
            remember_early(c, *state);
        else if (is_early(*state))
            drop(&early_states, *state);
    }
    return st;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    READY(fmi3Error)
    fmi3Status st = inner.SetFMUState(c, state);
    record *r = instance(c);
    if (r && OK(st)) r->initialized = !is_early(state);
    return st;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    READY(fmi3Error)
    void *key = state ? *state : NULL;
    fmi3Status st = inner.FreeFMUState(c, state);
    if (key) drop(&early_states, key);
    return st;
}

#define GUARD_TRAILER "\nagv-cosim guard phase "
#define GUARD_TRAILER_SIZE (sizeof GUARD_TRAILER - 1 + 1)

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
    if (OK(st)) {
        memcpy(b + size - GUARD_TRAILER_SIZE, GUARD_TRAILER, sizeof GUARD_TRAILER - 1);
        b[size - 1] = is_early(s) ? 'I' : 'S';
    }
    return st;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t size, fmi3FMUState *s) {
    READY(fmi3Error)
    fmi3Status st;
    int early = 0;
    if (b && size >= GUARD_TRAILER_SIZE &&
        memcmp(b + size - GUARD_TRAILER_SIZE, GUARD_TRAILER, sizeof GUARD_TRAILER - 1) == 0 &&
        (b[size - 1] == 'I' || b[size - 1] == 'S')) {
        early = b[size - 1] == 'I';
        size -= GUARD_TRAILER_SIZE;
    }
    st = inner.DeserializeFMUState(c, b, size, s);
    if (OK(st) && s && *s) {
        if (early)
            remember_early(c, *s);
        else if (is_early(*s))
            drop(&early_states, *s);
    }
    return st;
}

/* ---- values: refused as the native twins refuse them ---------------------------- */

static const char *not_settable(guard_kind k, int initialized) {
    switch (k) {
    case GUARD_FIXED:
        return initialized ? "a fixed parameter, settable only before initialization ends" : NULL;
    case GUARD_OUTPUT:
        return initialized ? "an output; its start value is settable only before initialization ends" : NULL;
    case GUARD_TUNABLE:
    case GUARD_INPUT:
        return NULL;
    case GUARD_CALCULATED:
        return "an output calculated at initialization (initial=\"calculated\"), not settable";
    case GUARD_CONSTANT:
        return "a constant, not settable";
    default:
        return "a local or the independent variable, not settable";
    }
}

static fmi3Status check(fmi3Instance c, const char *fn, const char *type, const fmi3ValueReference vr[],
                        size_t nvr, const void *value, size_t nValues, const guard_var *vars, size_t n,
                        int set) {
    record *r = instance(c);
    const char *why = NULL;
    char text[512];
    size_t k;
    if (!c) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    if (!vr || !value) {
        snprintf(text, sizeof text, "%s: NULL argument", fn);
    } else if (nValues != nvr) {
        snprintf(text, sizeof text, "%s: %zu values for %zu value references (no arrays here)",
                 fn, nValues, nvr);
    } else {
        for (k = 0; k < nvr; k++) {
            if (vr[k] >= n || vars[vr[k]].kind == GUARD_NONE) {
                if (n == 0)
                    snprintf(text, sizeof text, "%s: this FMU has no variables of that type", fn);
                else
                    snprintf(text, sizeof text, "%s: no %s variable with value reference %u", fn, type, vr[k]);
                break;
            }
            if (set && (why = not_settable(vars[vr[k]].kind, r && r->initialized)) != NULL) {
                snprintf(text, sizeof text, "%s: %s is %s", fn, vars[vr[k]].name, why);
                break;
            }
        }
        if (k == nvr) return fmi3OK;
    }
    say(r, text);
    return fmi3Error;
}

#define GUARD_COUNT(a) (sizeof(a) / sizeof((a)[0]) - 1)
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
