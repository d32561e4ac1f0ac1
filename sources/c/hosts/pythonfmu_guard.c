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
 * The dl functions are bound to their original symbol versions (glibc 2.34 gave them new
 * ones in libc), so this library needs no newer glibc than pythonfmu's binary does.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

/* what a write to a variable is allowed (guard_table.h is generated with these names) */
typedef enum {
    GUARD_NONE,       /* no variable of the type has this value reference */
    GUARD_FIXED,      /* fixed parameter: until initialisation ends */
    GUARD_TUNABLE,    /* tunable parameter: at any time */
    GUARD_INPUT,      /* input: at any time */
    GUARD_OUTPUT,     /* output with a start value (initial exact): until initialisation ends */
    GUARD_CALCULATED, /* output computed at initialisation, calculated parameter: never */
    GUARD_LOCAL,      /* local or independent: never */
    GUARD_CONSTANT    /* never */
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
static int loaded; /* 1: every function bound; -1: loading failed */
static char load_error[1024];
static volatile char lock; /* a spin lock: the tables below (no pthread: no newer glibc) */

static void take(void) { while (__atomic_test_and_set(&lock, __ATOMIC_ACQUIRE)) {} }
static void give(void) { __atomic_clear(&lock, __ATOMIC_RELEASE); }

/* Load pythonfmu's binary from this library's directory (once); 1 if loaded. */
static int load(void) {
    Dl_info me;
    char path[4096];
    const char *slash;
    void *h;
    int done;
    take();
    done = loaded;
    if (done) {
        give();
        return done > 0;
    }
    if (!dladdr((const void *)&loaded, &me) || !me.dli_fname || !(slash = strrchr(me.dli_fname, '/'))) {
        snprintf(load_error, sizeof load_error, "cannot locate %s", GUARD_BINARY);
    } else if ((size_t)snprintf(path, sizeof path, "%.*s/%s", (int)(slash - me.dli_fname),
                                me.dli_fname, GUARD_BINARY) >= sizeof path) {
        snprintf(load_error, sizeof load_error, "path of %s too long", GUARD_BINARY);
    } else if (!dlopen(me.dli_fname, RTLD_LAZY | RTLD_NOLOAD | RTLD_NODELETE)) {
        /* pinned like pythonfmu's binary: a host that closes and reopens the library (Ecos
         * does, between two instances of one FMU) keeps the records of its instances */
        snprintf(load_error, sizeof load_error, "cannot pin %s: %s", me.dli_fname, dlerror());
    } else if (!(h = dlopen(path, RTLD_NOW | RTLD_LOCAL))) {
        snprintf(load_error, sizeof load_error, "cannot load pythonfmu's binary: %s", dlerror());
    } else {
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

/* ---- instances and states -------------------------------------------------- */

typedef struct record {
    struct record *next;
    void *key;          /* the component (instances) or the FMU state (states) */
    void *owner;        /* states: the component that saved it */
    int initialized;    /* 1 after fmi2ExitInitializationMode (until fmi2Reset) */
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char *name;
} record;

/* every function but these three is called with an instance, so after a successful load;
 * without one it answers fmi2Error instead of calling through a NULL pointer */
#define READY(fail) if (__atomic_load_n(&loaded, __ATOMIC_ACQUIRE) <= 0) return fail;

static record *instances, *early_states; /* early_states: taken before initialisation ended */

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
    if (r) {
        free(r->name);
        free(r);
    }
}

static record *instance(void *c) {
    record *r;
    take();
    r = find(instances, c);
    give();
    return r;
}

static int is_early(fmi2FMUstate s);
static void remember_early(fmi2Component c, fmi2FMUstate s);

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
    record **p, *gone = NULL;
    READY()
    drop(&instances, c);
    take(); /* its states that were never freed: their addresses may come back */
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

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    READY(fmi2Error)
    fmi2Status st = inner.ExitInitializationMode(c);
    record *r = instance(c);
    if (r && (st == fmi2OK || st == fmi2Warning)) r->initialized = 1;
    return st;
}

fmi2Status fmi2Reset(fmi2Component c) {
    READY(fmi2Error)
    fmi2Status st = inner.Reset(c);
    record *r = instance(c);
    if (r && (st == fmi2OK || st == fmi2Warning)) r->initialized = 0;
    return st;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    READY(fmi2Error)
    fmi2Status st = inner.GetFMUstate(c, state);
    record *r = instance(c);
    if (r && (st == fmi2OK || st == fmi2Warning) && state && *state) {
        if (!r->initialized)
            remember_early(c, *state);
        else if (is_early(*state))
            drop(&early_states, *state); /* a given state overwritten after initialisation */
    }
    return st;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    READY(fmi2Error)
    fmi2Status st = inner.SetFMUstate(c, state);
    record *r = instance(c);
    if (r && (st == fmi2OK || st == fmi2Warning)) r->initialized = !is_early(state);
    return st;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    READY(fmi2Error)
    void *key = state ? *state : NULL;
    fmi2Status st = inner.FreeFMUstate(c, state);
    if (key) drop(&early_states, key);
    return st;
}

/* ---- values: refused as the native twins refuse them ---------------------------- */

/* Why a write to a variable of kind k cannot be made now (NULL: it can); the native
 * runtime's texts (agv_fmu.c, not_settable). */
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
        return "a local variable, not settable";
    }
}

/* fmi2OK if the call may be forwarded: an instance, the arrays given, every value
 * reference one of a variable of the type (table vars, n entries) and, for a write
 * (set = 1), settable now; else fmi2Error with one logged line (nothing forwarded). */
static fmi2Status check(fmi2Component c, const char *fn, const char *type, const fmi2ValueReference vr[],
                        size_t nvr, const void *value, const guard_var *vars, size_t n, int set) {
    record *r = instance(c);
    const char *why = NULL;
    char text[512];
    size_t k;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !value) {
        snprintf(text, sizeof text, "%s: NULL argument", fn);
    } else {
        for (k = 0; k < nvr; k++) {
            if (vr[k] >= n || vars[vr[k]].kind == GUARD_NONE) {
                if (n == 0 && (type[0] == 'B' || type[0] == 'S'))
                    snprintf(text, sizeof text, "%s: this FMU has no variables of that type", fn);
                else
                    snprintf(text, sizeof text, "%s: no %s variable with value reference %u", fn, type, vr[k]);
                break;
            }
            /* an instance without a record (none should be) counts as not yet initialised */
            if (set && (why = not_settable(vars[vr[k]].kind, r && r->initialized)) != NULL) {
                snprintf(text, sizeof text, "%s: %s is %s", fn, vars[vr[k]].name, why);
                break;
            }
        }
        if (k == nvr) return fmi2OK;
    }
    /* the host formats the message printf-style: pass it as an argument, never as format */
    if (r && r->logger) r->logger(r->env, r->name, fmi2Error, "logStatusError", "%s", text);
    return fmi2Error;
}

#define GUARD_COUNT(a) (sizeof(a) / sizeof((a)[0]) - 1) /* each table ends with {NULL, GUARD_NONE} */
#define GUARD_VALUES(T, CT)                                                                       \
    fmi2Status fmi2Set##T(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,             \
                          const CT value[]) {                                                     \
        READY(fmi2Error)                                                                          \
        if (check(c, "fmi2Set" #T, #T, vr, nvr, value, GUARD_VARS_##T, GUARD_COUNT(GUARD_VARS_##T), 1)) \
            return fmi2Error;                                                                     \
        return nvr ? inner.Set##T(c, vr, nvr, value) : fmi2OK;                                    \
    }                                                                                             \
    fmi2Status fmi2Get##T(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CT value[]) { \
        READY(fmi2Error)                                                                          \
        if (check(c, "fmi2Get" #T, #T, vr, nvr, value, GUARD_VARS_##T, GUARD_COUNT(GUARD_VARS_##T), 0)) \
            return fmi2Error;                                                                     \
        return nvr ? inner.Get##T(c, vr, nvr, value) : fmi2OK;                                    \
    }
GUARD_VALUES(Real, fmi2Real)
GUARD_VALUES(Integer, fmi2Integer)
GUARD_VALUES(Boolean, fmi2Boolean)
GUARD_VALUES(String, fmi2String)

/* ---- serialised states: the phase travels with pythonfmu's bytes -------------------- */

/* appended to pythonfmu's bytes, then one byte: 'I' (taken before initialisation ended) or
 * 'S' (after) */
#define GUARD_TRAILER "\nagv-cosim guard phase "
#define GUARD_TRAILER_SIZE (sizeof GUARD_TRAILER - 1 + 1)

static int is_early(fmi2FMUstate s) {
    int early;
    take();
    early = find(early_states, s) != NULL;
    give();
    return early;
}

static void remember_early(fmi2Component c, fmi2FMUstate s) {
    record *e;
    if (!s || is_early(s) || !(e = (record *)calloc(1, sizeof *e))) return;
    e->key = s;
    e->owner = c;
    add(&early_states, e);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    READY(fmi2Error)
    fmi2Status st = inner.SerializedFMUstateSize(c, s, size);
    if ((st == fmi2OK || st == fmi2Warning) && size) *size += GUARD_TRAILER_SIZE;
    return st;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) {
    READY(fmi2Error)
    fmi2Status st;
    record *r = instance(c);
    if (!b || size < GUARD_TRAILER_SIZE) {
        if (r && r->logger)
            r->logger(r->env, r->name, fmi2Error, "logStatusError", "%s",
                      "fmi2SerializeFMUstate: NULL argument or a buffer smaller than fmi2SerializedFMUstateSize");
        return fmi2Error;
    }
    st = inner.SerializeFMUstate(c, s, b, size - GUARD_TRAILER_SIZE);
    if (st == fmi2OK || st == fmi2Warning) {
        memcpy(b + size - GUARD_TRAILER_SIZE, GUARD_TRAILER, sizeof GUARD_TRAILER - 1);
        b[size - 1] = is_early(s) ? 'I' : 'S';
    }
    return st;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s) {
    READY(fmi2Error)
    fmi2Status st;
    int early = 0;
    if (b && size >= GUARD_TRAILER_SIZE &&
        memcmp(b + size - GUARD_TRAILER_SIZE, GUARD_TRAILER, sizeof GUARD_TRAILER - 1) == 0 &&
        (b[size - 1] == 'I' || b[size - 1] == 'S')) {
        early = b[size - 1] == 'I';
        size -= GUARD_TRAILER_SIZE;
    }
    st = inner.DeSerializeFMUstate(c, b, size, s);
    if ((st == fmi2OK || st == fmi2Warning) && s && *s) {
        if (early)
            remember_early(c, *s);
        else if (is_early(*s))
            drop(&early_states, *s); /* a given state overwritten with a later one */
    }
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
