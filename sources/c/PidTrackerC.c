/* PidTrackerC: the PID trajectory tracker (43), the paper's comparison arm, the native twin of
 * PidTracker.fmu (sources/pid_tracker.py): the same interface (fmu_vars.h is generated from
 * that FMU's model description) and the same arithmetic as agv_laws.control
 * (controlled_point, tracking_errors, PidTracker.step), operation for operation:
 *
 *     h = (x_h + a*cos(phi_h), y_h + a*sin(phi_h))               controlled point (22)
 *     e_x = x_d - h_x;  e_y = y_d - h_y;  e = hypot(e_x, e_y)
 *     e_lat = -sin(phi_d)*e_x + cos(phi_d)*e_y;  V = 0.5*(e_x^2 + e_y^2)     (34)
 *     e = e_lat, or the input e_gui (the guidance error) when error_signal = 2
 *     I += e*h;  D = 0 on the first step, else (e - e_prev)/h
 *     w = Kp*e + Ki*I + Kd*D;  u = v_refd                                     (43)
 *
 * error_signal selects the error, as in the Python twin: 1 = e_lat (computed here), 2 = the
 * e_gui input.
 */
#include <math.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "agv_pymath.h"

typedef struct {
    double integral; /* [m s] integral of the error signal */
    double previous; /* [m] error signal of the previous step */
    int has_previous;
    int guidance;    /* error_signal == 2: the PID acts on e_gui */
} State;

static int initialize(agv_instance *c) {
    State *st = (State *)c->model; /* the parameters' ranges: AGV_CHECKS, checked first */
    st->guidance = c->i[VR_error_signal] == 2;
    st->integral = 0.0;
    st->has_previous = 0;
    return 0;
}

static int step(agv_instance *c, double t, double h) {
    State *st = (State *)c->model;
    double *r = c->r;
    double a = r[VR_a], phi_h = r[VR_phi_h], phi_d = r[VR_phi_d];
    double hx = r[VR_x_h] + a * cos(phi_h), hy = r[VR_y_h] + a * sin(phi_h); /* [m] (22) */
    double ex = r[VR_x_d] - hx, ey = r[VR_y_d] - hy;
    double e_lat = -sin(phi_d) * ex + cos(phi_d) * ey; /* [m] */
    double deriv;                                      /* [m/s] */
    (void)t;
    r[VR_e] = agv_hypot(ex, ey);
    r[VR_e_x] = ex;
    r[VR_e_y] = ey;
    r[VR_e_lat] = e_lat;
    r[VR_V] = 0.5 * (ex * ex + ey * ey); /* [m^2] (34) */
    double err = e_lat; /* [m] the error signal of (43) */
    if (st->guidance) err = r[VR_e_gui];
    st->integral += err * h;
    deriv = st->has_previous ? (err - st->previous) / h : 0.0;
    st->previous = err;
    st->has_previous = 1;
    r[VR_w] = r[VR_Kp] * err + r[VR_Ki] * st->integral + r[VR_Kd] * deriv; /* [rad/s] (43) */
    r[VR_u] = r[VR_v_refd];                                                  /* [m/s] */
    return 0;
}

/* a restored state (the parameters' ranges: AGV_CHECKS, checked first): the flags (0 or 1; guidance as error_signal says); the
 * integral and the previous error follow the inputs (any double) */
static int restored(agv_instance *c) {
    const State *st = (const State *)c->model;
    if (st->has_previous != 0 && st->has_previous != 1)
        return agv_fail(c, "field has_previous is %d (must be 0 or 1)", st->has_previous);
    if (st->guidance != (c->i[VR_error_signal] == 2))
        return agv_fail(c, "field guidance is %d, error_signal = %d says %d", st->guidance,
                        c->i[VR_error_signal], c->i[VR_error_signal] == 2);
    return 0;
}

AGV_MODEL(State, initialize, step, restored)
