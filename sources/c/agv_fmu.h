/* agv_fmu: the common runtime of this project's native co-simulation FMUs, FMI 2.0 and 3.0.
 *
 * The runtime is one version-neutral core (agv_fmu.c: the instance, the values through the
 * value-reference table, the range checks, the FMU state and its bytes, logging) and the
 * entry points of each FMI version on it: agv_fmi2.c (every FMI 2.0 function) or agv_fmi3.c
 * (every FMI 3.0 function: co-simulation, and Model Exchange for a model with continuous
 * states, AGV_MODEL_CONTINUOUS below); a binary links the core with one of them. The
 * entry points hold the version's state machine and refuse what the FMUs do not support.
 * A model file supplies only its law, the same file for both versions:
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
 * returns -1); after initialize or step the instance is then in the error state. (The FMI 2.0
 * names here stand for both versions: fmi3ExitInitializationMode, fmi3DoStep, fmi3Error,
 * fmi3SetFMUState, fmi3DeserializeFMUState, fmi3Reset in an FMI 3.0 binary.)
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

#ifndef AGV_N_VARS
#error "include the generated fmu_vars.h before agv_fmu.h"
#endif

#if defined(__GNUC__) && !defined(_WIN32)
#define AGV_INTERNAL __attribute__((visibility("hidden")))
#else
#define AGV_INTERNAL
#endif

enum { AGV_REAL = 0, AGV_INTEGER = 1 };
/* AGV_INDEPENDENT: FMI 3.0's independent variable time (fmu_vars.h of an FMI 3.0 binary: its
 * value reference is AGV_VR_TIME), the end of the last step, read-only */
enum { AGV_UNUSED = 0, AGV_PARAMETER, AGV_INPUT, AGV_OUTPUT, AGV_LOCAL, AGV_CALCULATED, AGV_INDEPENDENT };

/* the statuses the core returns: fmi2Status's and fmi3Status's numbers (fmi2OK = fmi3OK = 0,
 * fmi2Error = fmi3Error = 3; agv_fmi2.c and agv_fmi3.c check it at compile time) */
enum { AGV_OK = 0, AGV_FAILED = 3 };

typedef struct {
    const char *name;  /* NULL: no variable has this value reference */
    int type;          /* AGV_REAL or AGV_INTEGER */
    int causality;     /* AGV_PARAMETER (fixed), AGV_INPUT, AGV_OUTPUT (initial exact), AGV_LOCAL,
                          AGV_CALCULATED (an output with initial calculated), AGV_INDEPENDENT */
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

/* the phase of an instance; AGV_STEPPING: co-simulation's step mode; AGV_EVENT_MODE and
 * AGV_CONTINUOUS_TIME: Model Exchange's (FMI 3.0), after AGV_ERROR so that the others keep
 * their numbers in the state bytes */
typedef enum {
    AGV_INSTANTIATED, AGV_INITIALIZATION, AGV_STEPPING, AGV_TERMINATED, AGV_ERROR, AGV_EVENT_MODE,
    AGV_CONTINUOUS_TIME
} agv_state;

struct agv_instance;
/* how an instance logs: the version's entry points call the host's callback with the
 * message (one line, already formatted), the status (AGV_OK, AGV_FAILED) and the category */
typedef void (*agv_emit)(const struct agv_instance *c, int status, const char *category, const char *message);

typedef struct agv_instance {
    double r[AGV_N_VARS]; /* Real values by value reference */
    int i[AGV_N_VARS];    /* Integer values by value reference */
    void *model;          /* the model's State, zeroed at instantiation and reset */
    double start_time;    /* [s] of fmi2SetupExperiment, fmi3EnterInitializationMode (else 0) */
    agv_state state;
    int logging;
    char *name;
    agv_emit emit;        /* the version's logger (agv_fmi2.c, agv_fmi3.c) */
    void *host;           /* what emit needs of the host (its callbacks), owned by the instance */
    int model_exchange;   /* a Model Exchange instance (FMI 3.0), else co-simulation */
} agv_instance;

/* Model Exchange (FMI 3.0): a model whose interface declares continuous states (AGV_N_STATES
 * of fmu_vars.h, generated from the model description: the states AGV_STATES and their
 * derivatives AGV_DERIVATIVES, in its order) gives the runtime its state vector in that
 * order, through these hooks, called only after initialize succeeded:
 *
 *     static void get_states(const agv_instance *c, double x[])   the states
 *     static void set_states(agv_instance *c, const double x[])   new states: the model's
 *                                                 State and every output that follows from them
 *     static void derivatives(agv_instance *c, double dx[])       d x / dt at the states and
 *                                                 the inputs (the right-hand side the model's
 *                                                 step integrates: one function for both)
 *     static void indicators(agv_instance *c, double z[])   the n_indicators event indicators
 *                                                 at the states and the inputs (AGV_EVENT_INDICATORS
 *                                                 of fmu_vars.h, in its order; an event is a
 *                                                 change of sign)
 *     static int event(agv_instance *c, int *changed)   Event Mode (fmi3UpdateDiscreteStates:
 *                                                 the initial event iteration, a state or
 *                                                 input event): the discrete update, *changed
 *                                                 set to 1 if it changed the states (else 0);
 *                                                 0, or agv_fail(...) refusing the parameters
 *     AGV_MODEL_CONTINUOUS(State, initialize, step, restored, 8, get_states, set_states,
 *                          derivatives, 2, indicators, event)
 *
 * The state vector and any discrete state (a mode) must be in the model's State (the FMU
 * state then restores them) or in its values. A model without continuous states (AGV_MODEL)
 * gives no Model Exchange instance. */
typedef struct {
    size_t n_states;
    void (*get_states)(const agv_instance *c, double x[]);
    void (*set_states)(agv_instance *c, const double x[]);
    void (*derivatives)(agv_instance *c, double dx[]);
    size_t n_indicators;
    void (*indicators)(agv_instance *c, double z[]);
    int (*event)(agv_instance *c, int *changed);
} agv_continuous;

typedef struct {
    size_t state_size;
    int (*initialize)(agv_instance *c);
    int (*step)(agv_instance *c, double t, double h);
    int (*restored)(agv_instance *c);
    const agv_continuous *continuous; /* NULL: co-simulation only */
} agv_model;

#ifndef AGV_N_STATES
#define AGV_N_STATES 0
#endif
#ifndef AGV_N_EVENT_INDICATORS
#define AGV_N_EVENT_INDICATORS 0
#endif

/* a model without continuous states: its model description declares none */
#define AGV_MODEL(State, initialize, step, restored)                                               \
    typedef char agv_model_declares_no_states[AGV_N_STATES == 0 ? 1 : -1];                          \
    AGV_INTERNAL const agv_model agv_this_model = {sizeof(State), initialize, step, restored, NULL};

/* a model with n continuous states and n_indicators event indicators: those its FMI 3.0 model
 * description declares (an FMI 2.0 one declares none: the hooks are then unused) */
#define AGV_MODEL_CONTINUOUS(State, initialize, step, restored, n, get_states, set_states, derivatives, \
                             n_indicators, indicators, event)                                         \
    typedef char agv_model_declares_its_states[AGV_N_STATES == 0 || AGV_N_STATES == (n) ? 1 : -1];    \
    typedef char agv_model_declares_its_event_indicators[                                             \
        AGV_N_STATES == 0 || AGV_N_EVENT_INDICATORS == (n_indicators) ? 1 : -1];                      \
    static const agv_continuous agv_this_continuous = {n, get_states, set_states, derivatives,        \
                                                       n_indicators, indicators, event};              \
    AGV_INTERNAL const agv_model agv_this_model = {sizeof(State), initialize, step, restored,          \
                                                   &agv_this_continuous};

AGV_INTERNAL extern const agv_model agv_this_model;

/* Log a one-line fmi2Error/fmi3Error message (printf format) and return -1. */
AGV_INTERNAL int agv_fail(agv_instance *c, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* ---- the core, for the entry points (agv_fmu.c) ----------------------------------------
 * Each returns AGV_OK or AGV_FAILED (after one logged line naming fn, the version's function);
 * the entry points check the version's state machine before they call it. */

/* the version's names of AGV_REAL and AGV_INTEGER ("Real", "Integer"; "Float64", "Int32"),
 * defined by the entry points */
AGV_INTERNAL extern const char *const agv_type_name[2];

/* Log a one-line error (category logStatusError) and return AGV_FAILED. */
AGV_INTERNAL int agv_error(agv_instance *c, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* A new instance at its start values with a copy of the host_size bytes at host (NULL if out
 * of memory); agv_free frees it. */
AGV_INTERNAL agv_instance *agv_new(const char *name, int logging, agv_emit emit, const void *host,
                                   size_t host_size);
AGV_INTERNAL void agv_free(agv_instance *c);
/* the start values, a zero State, start time 0, phase AGV_INSTANTIATED */
AGV_INTERNAL void agv_reset(agv_instance *c);
/* the start of the experiment: a finite start time (also time's value in FMI 3.0) */
AGV_INTERNAL int agv_start(agv_instance *c, const char *fn, double start_time);
/* the end of initialisation: the parameters' ranges, the model's initialize, AGV_STEPPING
 * (AGV_ERROR if either refuses) */
AGV_INTERNAL int agv_initialize(agv_instance *c);
/* one step of the model from t to t + h (AGV_ERROR if it fails; in FMI 3.0 time becomes t + h) */
AGV_INTERNAL int agv_step(agv_instance *c, double t, double h);
AGV_INTERNAL int agv_get_real(agv_instance *c, const char *fn, const unsigned int vr[], size_t nvr, double value[]);
AGV_INTERNAL int agv_set_real(agv_instance *c, const char *fn, const unsigned int vr[], size_t nvr,
                              const double value[]);
AGV_INTERNAL int agv_get_integer(agv_instance *c, const char *fn, const unsigned int vr[], size_t nvr, int value[]);
AGV_INTERNAL int agv_set_integer(agv_instance *c, const char *fn, const unsigned int vr[], size_t nvr,
                                 const int value[]);
/* AGV_OK for no values, else the refusal of a type the FMU has no variable of */
AGV_INTERNAL int agv_no_such(agv_instance *c, const char *fn, size_t nvr);
/* "<fn> is not supported" */
AGV_INTERNAL int agv_unsupported(agv_instance *c, const char *fn);
/* FMU state: the whole state (agv_fmu.c), restored only after every field is checked */
AGV_INTERNAL int agv_get_state(agv_instance *c, const char *fn, void **state);
AGV_INTERNAL int agv_set_state(agv_instance *c, const char *fn, const void *state);
AGV_INTERNAL void agv_free_state(void **state);
AGV_INTERNAL int agv_state_size(agv_instance *c, const char *fn, const void *state, size_t *n);
AGV_INTERNAL int agv_serialize(agv_instance *c, const char *fn, const void *state, unsigned char b[], size_t n);
AGV_INTERNAL int agv_deserialize(agv_instance *c, const char *fn, const unsigned char b[], size_t n, void **state);

#endif
