/* agv_fmu: the common runtime of this project's native FMI 2.0 co-simulation FMUs.
 *
 * The runtime (agv_fmu.c) implements every FMI 2.0 function once: the instance, the state
 * machine, logging, fmi2Get/Set{Real,Integer} through the value-reference table, and the
 * refusals of what the FMUs do not support. A model file supplies only its law:
 *
 *     #include "fmu_vars.h"    generated from the Python twin's modelDescription.xml by
 *                              orchestrator/building/model_description.py: AGV_GUID, AGV_N_VARS,
 *                              the value references VR_<name>, the variable table, the
 *                              parameters' range checks AGV_CHECKS
 *     #include "agv_fmu.h"
 *     typedef struct { ... } State;                        per-instance state, zeroed
 *     static int initialize(agv_instance *c) { ... }       fmi2ExitInitializationMode:
 *                                                          the checks across parameters,
 *                                                          set up
 *     static int step(agv_instance *c, double t, double h) { ... }     fmi2DoStep
 *     static int restored(agv_instance *c) { ... }         a restored FMU state: check
 *                                                          every field before any use
 *     AGV_MODEL(State, initialize, step, restored)
 *
 * Each parameter's own range is never checked in a model file: it is the parameter's Var row
 * in the Python twin (sources/agv_laws/interface.py), which reaches fmu_vars.h as a row of
 * AGV_CHECKS; the runtime refuses a value out of range (agv_check below) before it calls
 * initialize, and in a state to restore before it calls restored, with the same text as
 * the Python twin ("<refusal>, got <repr of the value>").
 *
 * The three functions return 0, or agv_fail(...) (which logs one line with fmi2Error and
 * returns -1); after initialize or step the instance is then in the error state.
 *
 * restored is the one place where a model states which values of its fields a state can
 * hold (the bytes of fmi2DeSerializeFMUstate come from outside). The runtime calls it on
 * a scratch instance holding the state to restore, in fmi2DeSerializeFMUstate and
 * fmi2SetFMUstate, for a state after initialisation (fmi2ExitInitializationMode
 * succeeded, not terminated); before that it requires the model's State to be all zero
 * (as set_start_values leaves it; initialize sets it up) and checks its own fields (the
 * phase, the start time) and every parameter's range (AGV_CHECKS). restored must check what
 * initialize checks across parameters and every field of State: an int (flag, count, index, divisor, code)
 * in its range, a double derived from the parameters consistent with them; a double that
 * follows the inputs may be any double (the arithmetic on it is floating-point only and
 * every index taken from one is clamped). A refusal names the field: the runtime logs
 * "<function>: refused, the state's <agv_fail's text>" and answers fmi2Error. Values live in c->r[VR_x] (Real)
 * and c->i[VR_x] (Integer), indexed by value reference, start values set at
 * fmi2Instantiate and fmi2Reset; the model's state is c->model.
 */
#ifndef AGV_FMU_H
#define AGV_FMU_H

#include <stddef.h>

#include "fmi2Functions.h"

#ifndef AGV_N_VARS
#error "include the generated fmu_vars.h before agv_fmu.h"
#endif

#if defined(__GNUC__) && !defined(_WIN32)
#define AGV_INTERNAL __attribute__((visibility("hidden")))
#else
#define AGV_INTERNAL
#endif

enum { AGV_REAL = 0, AGV_INTEGER = 1 };
enum { AGV_UNUSED = 0, AGV_PARAMETER, AGV_INPUT, AGV_OUTPUT, AGV_LOCAL, AGV_CALCULATED };

typedef struct {
    const char *name;  /* NULL: no variable has this value reference */
    int type;          /* AGV_REAL or AGV_INTEGER */
    int causality;     /* AGV_PARAMETER (fixed), AGV_INPUT, AGV_OUTPUT (initial exact), AGV_LOCAL,
                          AGV_CALCULATED (an output with initial calculated) */
    double start;      /* start value (an Integer's too) */
} agv_variable;

/* a parameter's range check (a row of AGV_CHECKS, fmu_vars.h): the value passes if it is not
 * NaN, finite if AGV_FINITE, >= min (> min if AGV_MIN_OPEN) if AGV_MIN, <= max (< max if
 * AGV_MAX_OPEN) if AGV_MAX; refused, the runtime logs "<text>, got <value>" (agv_laws.interface) */
enum { AGV_FINITE = 1, AGV_MIN = 2, AGV_MIN_OPEN = 4, AGV_MAX = 8, AGV_MAX_OPEN = 16 };

typedef struct {
    int vr;           /* value reference of the parameter; the table ends with text NULL */
    int type;         /* AGV_REAL or AGV_INTEGER */
    int flags;        /* AGV_FINITE | AGV_MIN | AGV_MIN_OPEN | AGV_MAX | AGV_MAX_OPEN */
    double min, max;  /* the bounds (an Integer's too) */
    const char *text; /* the refusal: "k_soft must be finite and > 0 m/s" */
} agv_check;

typedef enum { AGV_INSTANTIATED, AGV_INITIALIZATION, AGV_STEPPING, AGV_TERMINATED, AGV_ERROR } agv_state;

typedef struct agv_instance {
    double r[AGV_N_VARS]; /* Real values by value reference */
    int i[AGV_N_VARS];    /* Integer values by value reference */
    void *model;          /* the model's State, zeroed at fmi2Instantiate and fmi2Reset */
    double start_time;    /* [s] of fmi2SetupExperiment (0 if it was not called) */
    agv_state state;
    int logging;
    char *name;
    fmi2CallbackFunctions cb;
} agv_instance;

typedef struct {
    size_t state_size;
    int (*initialize)(agv_instance *c);
    int (*step)(agv_instance *c, double t, double h);
    int (*restored)(agv_instance *c);
} agv_model;

#define AGV_MODEL(State, initialize, step, restored) \
    AGV_INTERNAL const agv_model agv_this_model = {sizeof(State), initialize, step, restored};

AGV_INTERNAL extern const agv_model agv_this_model;

/* Log a one-line fmi2Error message (printf format) and return -1. */
AGV_INTERNAL int agv_fail(agv_instance *c, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 2, 3)))
#endif
    ;

#endif
