/* pythonfmu_guard_core.h: what the two guards share (pythonfmu_guard.c for FMI 2.0,
 * pythonfmu3_guard.c for FMI 3.0), as sources/c/agv_fmu.c serves agv_fmi2.c and agv_fmi3.c.
 *
 * Included once by each guard, after _GNU_SOURCE (dladdr; before any header), its FMI header
 * and these definitions:
 *   GUARD_STATUS, GUARD_OK, GUARD_WARNING, GUARD_ERROR   the version's status type and values
 *   GUARD_LOGGER, GUARD_ENV       the logger callback's type and its environment's
 *   GUARD_VR                      the value reference type
 *   GUARD_LOCAL_TEXT              why a local (FMI 3.0: or the independent variable) is refused
 *   GUARD_NO_VARIABLES(type)      1 if a type with no variables is reported as "this FMU has no
 *                                 variables of that type" (else as a missing value reference)
 * and it defines `static void say(record *r, const char *text)` (the version's log call).
 * It holds: the variables' kinds and the generated table (guard_table.h); the lock; locating,
 * pinning and opening the renamed inner binary (guard_open); the instance registry and the
 * states taken before initialisation ended (their phase); the phase trailer of serialised
 * states; and the fixed-parameter refusal (not_settable, check).
 *
 * The dl functions are bound to their original symbol versions (glibc 2.34 gave them new
 * ones in libc), so a guard needs no newer glibc than pythonfmu's binary does.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

#define OK(st) ((st) == GUARD_OK || (st) == GUARD_WARNING)

static int loaded; /* 1: every function bound; -1: loading failed */
static char load_error[1024];
static volatile char lock; /* a spin lock: the lists below (no pthread: no newer glibc) */

static void take(void) { while (__atomic_test_and_set(&lock, __ATOMIC_ACQUIRE)) {} }
static void give(void) { __atomic_clear(&lock, __ATOMIC_RELEASE); }

/* The inner binary GUARD_BINARY from this library's directory, opened RTLD_LOCAL, this
 * library pinned (RTLD_NODELETE: a host that closes and reopens it, as Ecos does between two
 * instances of one FMU, keeps the records of its instances); NULL with load_error set.
 * ``what`` names the inner binary in the error. */
static void *guard_open(const char *what) {
    Dl_info me;
    char path[4096];
    const char *slash;
    void *h = NULL;
    if (!dladdr((const void *)&loaded, &me) || !me.dli_fname || !(slash = strrchr(me.dli_fname, '/'))) {
        snprintf(load_error, sizeof load_error, "cannot locate %s", GUARD_BINARY);
    } else if ((size_t)snprintf(path, sizeof path, "%.*s/%s", (int)(slash - me.dli_fname),
                                me.dli_fname, GUARD_BINARY) >= sizeof path) {
        snprintf(load_error, sizeof load_error, "path of %s too long", GUARD_BINARY);
    } else if (!dlopen(me.dli_fname, RTLD_LAZY | RTLD_NOLOAD | RTLD_NODELETE)) {
        snprintf(load_error, sizeof load_error, "cannot pin %s: %s", me.dli_fname, dlerror());
    } else if (!(h = dlopen(path, RTLD_NOW | RTLD_LOCAL))) {
        snprintf(load_error, sizeof load_error, "cannot load %s: %s", what, dlerror());
    }
    return h;
}

/* ---- instances and states -------------------------------------------------- */

typedef struct record {
    struct record *next;
    void *key;          /* the instance (instances) or the FMU state (states) */
    void *owner;        /* states: the instance that saved it */
    int initialized;    /* 1 after ExitInitializationMode (until Reset) */
    GUARD_LOGGER logger;
    GUARD_ENV env;
    char *name;         /* the instance name (FMI 2.0's logger takes it), or NULL */
} record;

static void say(record *r, const char *text);

/* every function but instantiation and the version queries is called with an instance, so
 * after a successful load; without one it answers an error instead of calling through NULL */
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

static int is_early(void *s) {
    int early;
    take();
    early = find(early_states, s) != NULL;
    give();
    return early;
}

static void remember_early(void *c, void *s) {
    record *e;
    if (!s || is_early(s) || !(e = (record *)calloc(1, sizeof *e))) return;
    e->key = s;
    e->owner = c;
    add(&early_states, e);
}

/* FreeInstance: the instance's record and its states that were never freed (their
 * addresses may come back) */
static void forget(void *c) {
    record **p, *gone = NULL;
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
}

/* After ExitInitializationMode (1) or Reset (0) answered st */
static void set_phase(void *c, GUARD_STATUS st, int initialized) {
    record *r = instance(c);
    if (r && OK(st)) r->initialized = initialized;
}

/* After GetFMUState answered st with *state: a state taken before initialisation ended is
 * remembered as such; a given state overwritten after it is not any more */
static void got_state(void *c, GUARD_STATUS st, void **state) {
    record *r = instance(c);
    if (r && OK(st) && state && *state) {
        if (!r->initialized)
            remember_early(c, *state);
        else if (is_early(*state))
            drop(&early_states, *state);
    }
}

/* After SetFMUState answered st: the instance is in the phase of the state restored */
static void set_state(void *c, GUARD_STATUS st, void *state) {
    record *r = instance(c);
    if (r && OK(st)) r->initialized = !is_early(state);
}

/* ---- serialised states: the phase travels with the inner binary's bytes --------- */

/* appended to the inner binary's bytes, then one byte: 'I' (taken before initialisation
 * ended) or 'S' (after) */
#define GUARD_TRAILER "\nagv-cosim guard phase "
#define GUARD_TRAILER_SIZE (sizeof GUARD_TRAILER - 1 + 1)

/* the trailer of state s into the last GUARD_TRAILER_SIZE bytes of b[size] */
static void seal(void *s, void *b, size_t size) {
    char *bytes = (char *)b;
    memcpy(bytes + size - GUARD_TRAILER_SIZE, GUARD_TRAILER, sizeof GUARD_TRAILER - 1);
    bytes[size - 1] = is_early(s) ? 'I' : 'S';
}

/* 1 if b[*size] ends with the trailer of a state taken before initialisation ended; a
 * trailer found is cut off *size (bytes without one are a state after initialisation) */
static int unseal(const void *b, size_t *size) {
    const char *bytes = (const char *)b;
    int early = 0;
    if (bytes && *size >= GUARD_TRAILER_SIZE &&
        memcmp(bytes + *size - GUARD_TRAILER_SIZE, GUARD_TRAILER, sizeof GUARD_TRAILER - 1) == 0 &&
        (bytes[*size - 1] == 'I' || bytes[*size - 1] == 'S')) {
        early = bytes[*size - 1] == 'I';
        *size -= GUARD_TRAILER_SIZE;
    }
    return early;
}

/* After DeserializeFMUState answered st with *s, from bytes of phase early */
static void deserialized(void *c, GUARD_STATUS st, void **s, int early) {
    if (OK(st) && s && *s) {
        if (early)
            remember_early(c, *s);
        else if (is_early(*s))
            drop(&early_states, *s); /* a given state overwritten with a later one */
    }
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
        return GUARD_LOCAL_TEXT;
    }
}

/* GUARD_OK if the call may be forwarded: an instance, the arrays given, as many values as
 * value references (FMI 2.0 passes nvr), every value reference one of a variable of the
 * type (table vars, n entries) and, for a write (set = 1), settable now; else GUARD_ERROR
 * with one logged line (nothing forwarded). */
static GUARD_STATUS check(void *c, const char *fn, const char *type, const GUARD_VR vr[], size_t nvr,
                          const void *value, size_t nValues, const guard_var *vars, size_t n, int set) {
    record *r = instance(c);
    const char *why = NULL;
    char text[512];
    size_t k;
    if (!c) return GUARD_ERROR;
    if (nvr == 0) return GUARD_OK;
    if (!vr || !value) {
        snprintf(text, sizeof text, "%s: NULL argument", fn);
    } else if (nValues != nvr) {
        snprintf(text, sizeof text, "%s: %zu values for %zu value references (no arrays here)",
                 fn, nValues, nvr);
    } else {
        for (k = 0; k < nvr; k++) {
            if (vr[k] >= n || vars[vr[k]].kind == GUARD_NONE) {
                if (n == 0 && GUARD_NO_VARIABLES(type))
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
        if (k == nvr) return GUARD_OK;
    }
    say(r, text);
    return GUARD_ERROR;
}

#define GUARD_COUNT(a) (sizeof(a) / sizeof((a)[0]) - 1) /* each table ends with {NULL, GUARD_NONE} */
