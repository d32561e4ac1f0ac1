/* Stepping kernel of the co-simulation master (orchestrator/cosim/kernel.py loads it).
 *
 * The same loop as orchestrator.cosim.master._loop, for a run of base steps n0 <= n < n1,
 * calling the FMUs' own fmi2SetReal / fmi2DoStep / fmi2GetReal through their
 * function pointers (as fmpy resolved them from each FMU's binary). It removes the
 * interpreter and ctypes from the path between FMI calls; it changes nothing else:
 * the same calls in the same order with the same arguments, the same time values
 * (double)n*h, the same outputs array y, the same recorded rows and the same
 * per-step stop checks. It returns after each step that needs Python: a bad
 * status, a divergence or monitor trip, a stop request, or the end of the range.
 *
 * It is loaded with ctypes.PyDLL, i.e. called with the GIL held; the Python FMUs
 * re-enter the interpreter through PyGILState_Ensure, which is then cheap.
 *
 * A component with fmi = 3 is an FMI 3.0 FMU: set, step and get are its fmi3SetFloat64,
 * fmi3DoStep and fmi3GetFloat64 (the number of values is the number of value references; a
 * step that sets terminateSimulation, earlyReturn or eventHandlingNeeded, none of which the
 * master asks for, counts as fmi3Error, as in orchestrator.cosim.fmi.fmi3_calls).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <string.h>
#include <time.h>

#include "agv_coupling.h" /* the step-visibility rule, shared with agv_system_host.c */

typedef int (*agv_set_fn)(void *c, const unsigned int *vr, size_t nvr, const double *v);
typedef int (*agv_get_fn)(void *c, const unsigned int *vr, size_t nvr, double *v);
typedef int (*agv_step_fn)(void *c, double t, double h, int no_set_prior);
/* FMI 3.0 (fmi3Functions.h): fmi3SetFloat64, fmi3GetFloat64, fmi3DoStep */
typedef int (*agv_set3_fn)(void *c, const unsigned int *vr, size_t nvr, const double *v, size_t nv);
typedef int (*agv_get3_fn)(void *c, const unsigned int *vr, size_t nvr, double *v, size_t nv);
typedef int (*agv_step3_fn)(void *c, double t, double h, bool no_set_prior, bool *event,
                            bool *terminate, bool *early, double *last);

/* One component, in call order; the layout mirrors KernelComponent in kernel.py. */
typedef struct {
    void *comp;               /* fmi2Component */
    agv_set_fn set;
    agv_step_fn step;
    agv_get_fn get;
    const unsigned int *in_vr;
    long nin;
    const double *in_ptr;     /* where fmi2SetReal reads: into y/y_prev, or in_buf */
    const long *gather;       /* NULL, or nin indices into the source array */
    double *in_buf;
    const unsigned int *out_vr;
    long nout;
    double *out_ptr;          /* this component's slice of y */
    double h_i;               /* [s] its step size, every * h */
    long every;
    long fmi;                 /* 2, or 3: set, step, get are the FMI 3.0 functions */
} agv_component;

static int set_of(const agv_component *c)
{
    if (c->fmi == 3)
        return ((agv_set3_fn)c->set)(c->comp, c->in_vr, (size_t)c->nin, c->in_ptr, (size_t)c->nin);
    return c->set(c->comp, c->in_vr, (size_t)c->nin, c->in_ptr);
}

static int step_of(const agv_component *c, double t)
{
    if (c->fmi == 3) {
        bool event = false, terminate = false, early = false;
        double last = 0.0;
        int st = ((agv_step3_fn)c->step)(c->comp, t, c->h_i, true, &event, &terminate,
                                                  &early, &last);
        return st <= 1 && (event || terminate || early) ? 3 : st;
    }
    return c->step(c->comp, t, c->h_i, 1);
}

static int get_of(const agv_component *c)
{
    if (c->fmi == 3)
        return ((agv_get3_fn)c->get)(c->comp, c->out_vr, (size_t)c->nout, c->out_ptr, (size_t)c->nout);
    return c->get(c->comp, c->out_vr, (size_t)c->nout, c->out_ptr);
}

enum {
    AGV_END = 0,      /* reached n1 */
    AGV_SET = 1,      /* fmi2SetReal returned > fmi2Warning */
    AGV_STEP = 2,     /* fmi2DoStep ... */
    AGV_GET = 3,      /* fmi2GetReal ... */
    AGV_BOUND = 4,    /* sum of squares of y not < bound2 (NaN included) */
    AGV_MONITOR = 5,  /* fabs(y[mon]) not <= e_max */
    AGV_STOP = 6      /* *stop became non-zero */
};

/* Run base steps n0 .. n1-1. ``rows`` (or NULL) receives one row per completed step,
 * y in columns 1..ny (column 0, time, is filled by the Recording), ``ncols`` apart.
 * ``mark`` = {component index + 1 being called (0 = none), step n} for the watchdog.
 * ``event`` = {what (AGV_*), component index, status}. ``spent`` (or NULL) accumulates
 * the wall time [s] of each component's calls (bench's per-FMU shares). Returns the
 * steps completed. */
static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

long agv_run(agv_component *cs, long nc, double *y, double *y_prev, long ny, int jacobi,
             double h, long n0, long n1, double *rows, long ncols, double bound2, long mon,
             double e_max, const volatile int *stop, volatile long *mark, long *event,
             double *spent)
{
    event[0] = AGV_END;
    event[1] = -1;
    event[2] = 0;
    for (long n = n0; n < n1; n++) {
        const double t = (double)n * h;
        mark[1] = n;
        if (jacobi)
            memcpy(y_prev, y, (size_t)ny * sizeof(double));
        for (long k = 0; k < nc; k++) {
            agv_component *c = &cs[k];
            const int steps = agv_steps_at(n, c->every);
            const int gets = agv_gets_at(n, c->every, jacobi);
            if (!steps && !gets)
                continue;
            mark[0] = k + 1;
            const double c0 = spent ? now() : 0.0;
            if (steps) {
                if (c->nin) {
                    if (c->gather) {
                        const double *src = agv_input_source(jacobi, y, y_prev);
                        for (long j = 0; j < c->nin; j++)
                            c->in_buf[j] = src[c->gather[j]];
                    }
                    int st = set_of(c);
                    if (st > 1) {
                        event[0] = AGV_SET; event[1] = k; event[2] = st;
                        return n - n0;
                    }
                }
                int st = step_of(c, t);
                if (st > 1) {
                    event[0] = AGV_STEP; event[1] = k; event[2] = st;
                    return n - n0;
                }
            }
            if (gets && c->nout) {
                int st = get_of(c);
                if (st > 1) {
                    event[0] = AGV_GET; event[1] = k; event[2] = st;
                    return n - n0;
                }
            }
            if (spent)
                spent[k] += now() - c0;
        }
        mark[0] = 0;
        if (rows)
            memcpy(rows + (n - n0) * ncols + 1, y, (size_t)ny * sizeof(double));
        double sq = 0.0;
        for (long j = 0; j < ny; j++)
            sq += y[j] * y[j];
        if (!(sq < bound2)) {
            event[0] = AGV_BOUND;
            return n - n0 + 1;
        }
        if (mon >= 0 && !(fabs(y[mon]) <= e_max)) {
            event[0] = AGV_MONITOR;
            return n - n0 + 1;
        }
        if (*stop) {
            event[0] = AGV_STOP;
            return n - n0 + 1;
        }
    }
    return n1 - n0;
}

/* The FMI floor in C: the same calls on the same components with nothing around
 * them (no status checks, gathers, recording or stop checks), for n steps. */
void agv_floor(agv_component *cs, long nc, double h, long n)
{
    for (long i = 0; i < n; i++) {
        const double t = (double)i * h;
        for (long k = 0; k < nc; k++) {
            agv_component *c = &cs[k];
            if (c->nin)
                set_of(c);
            step_of(c, t);
            if (c->nout)
                get_of(c);
        }
    }
}

/* sizeof(agv_component) and the offset of each field, for kernel.py to check its mirror. */
long agv_layout(long *offsets)
{
    offsets[0] = (long)offsetof(agv_component, comp);
    offsets[1] = (long)offsetof(agv_component, set);
    offsets[2] = (long)offsetof(agv_component, step);
    offsets[3] = (long)offsetof(agv_component, get);
    offsets[4] = (long)offsetof(agv_component, in_vr);
    offsets[5] = (long)offsetof(agv_component, nin);
    offsets[6] = (long)offsetof(agv_component, in_ptr);
    offsets[7] = (long)offsetof(agv_component, gather);
    offsets[8] = (long)offsetof(agv_component, in_buf);
    offsets[9] = (long)offsetof(agv_component, out_vr);
    offsets[10] = (long)offsetof(agv_component, nout);
    offsets[11] = (long)offsetof(agv_component, out_ptr);
    offsets[12] = (long)offsetof(agv_component, h_i);
    offsets[13] = (long)offsetof(agv_component, every);
    offsets[14] = (long)offsetof(agv_component, fmi);
    return (long)sizeof(agv_component);
}
