/* LpcTricycleTrackerC: the tricycle form of the Lyapunov tracker (27)-(32) with the steering
 * loop that realises its steering angle through the drive unit's yaw rate, the native twin
 * of LpcTricycleTracker.fmu (sources/lpc_tricycle_tracker.py): the same interface
 * (fmu_vars.h is generated from that FMU's model description) and the same arithmetic as
 * agv_laws.tricycle.tricycle_step, operation for operation:
 *
 *     c, s = cos(phi_b), sin(phi_b)
 *     e_x = x_d - (x_b + a*c);  e_y = y_d - (y_b + a*s)       body point p, (27)-(29)
 *     vx = dx_d + K*e_x;  vy = dy_d + K*e_y
 *     u1 = c*vx + s*vy;  u2 = (-s*vx + c*vy)*L_b/a                                (30)
 *     u = sqrt(u1^2 + u2^2) (speed_form 1) or sqrt((u1^2 + u2^2)/2) (2)           (31)
 *     gamma_ref = gamma + remainder(atan2(u2, u1) - gamma, 2 pi), gamma at rest,
 *                 saturated to [gamma_min, gamma_max]                              (32)
 *     w = u/L_b*sin(gamma) + K_gamma*(gamma_ref - gamma)         steering loop
 *     e = hypot(e_x, e_y);  e_lat = -sin(phi_d)*e_x + cos(phi_d)*e_y;  V = 0.5*(e_x^2 + e_y^2)
 */
#include <math.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "agv_pymath.h"

#define TWO_PI (2.0 * 3.141592653589793) /* agv_laws.tricycle.TWO_PI */

typedef struct {
    int unused;
} State;

/* the check across parameters (each one's range: AGV_CHECKS, checked by the runtime first) */
static int initialize(agv_instance *c) {
    const double *r = c->r;
    double lo = r[VR_gamma_min], hi = r[VR_gamma_max]; /* [rad] */
    char b1[AGV_REPR_SIZE], b2[AGV_REPR_SIZE];
    if (isnan(lo) || isnan(hi) || lo > hi)
        return agv_fail(c, "gamma_min <= gamma_max required (rad, +-1.7976931348623157e+308 or "
                           "+-inf = no limit), got %s > %s",
                        agv_repr(lo, b1), agv_repr(hi, b2));
    return 0;
}

static int step(agv_instance *c, double t, double h) {
    double *r = c->r;
    double K = r[VR_K], a = r[VR_a], L_b = r[VR_L_b], gamma = r[VR_gamma], phi_d = r[VR_phi_d];
    double co = cos(r[VR_phi_b]), si = sin(r[VR_phi_b]);
    double ex = r[VR_x_d] - (r[VR_x_b] + a * co); /* [m] */
    double ey = r[VR_y_d] - (r[VR_y_b] + a * si);
    double vx = r[VR_dx_d] + K * ex; /* [m/s] */
    double vy = r[VR_dy_d] + K * ey;
    double u1 = co * vx + si * vy;            /* [m/s] (30) */
    double u2 = (-si * vx + co * vy) * L_b / a;
    double q = u1 * u1 + u2 * u2;
    double u = c->i[VR_speed_form] == 1 ? sqrt(q) : sqrt(0.5 * q); /* [m/s] (31) */
    double g = u1 == 0.0 && u2 == 0.0 ? gamma
                                      : gamma + agv_remainder(atan2(u2, u1) - gamma, TWO_PI); /* (32) */
    (void)t;
    (void)h;
    double hi = agv_limit(r[VR_gamma_max]), lo = agv_limit(r[VR_gamma_min]); /* +-DBL_MAX = none */
    if (g > hi)
        g = hi;
    else if (g < lo)
        g = lo;
    r[VR_u] = u;
    r[VR_w] = u / L_b * sin(gamma) + r[VR_K_gamma] * (g - gamma); /* [rad/s] */
    r[VR_e] = agv_hypot(ex, ey);
    r[VR_e_x] = ex;
    r[VR_e_y] = ey;
    r[VR_e_lat] = -sin(phi_d) * ex + cos(phi_d) * ey;
    r[VR_V] = 0.5 * (ex * ex + ey * ey); /* [m^2] (34) */
    r[VR_gamma_ref] = g;
    r[VR_u1] = u1;
    r[VR_u2] = u2;
    return 0;
}

/* a restored state: the parameters as initialize checks them (it only checks; their ranges:
 * AGV_CHECKS, checked by the runtime first), and State unused (zero) */
static int restored(agv_instance *c) {
    const State *st = (const State *)c->model;
    if (st->unused != 0) return agv_fail(c, "field unused is %d (must be 0)", st->unused);
    return initialize(c);
}

AGV_MODEL(State, initialize, step, restored)
