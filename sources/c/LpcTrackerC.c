/* LpcTrackerC: the Lyapunov trajectory tracker (22)-(26) with the Lyapunov function (34),
 * the native twin of LpcTracker.fmu (sources/lpc_tracker.py): the same interface
 * (fmu_vars.h is generated from that FMU's model description) and the same arithmetic as
 * agv_laws.control.lpc_step, operation for operation (Python evaluates left to right):
 *
 *     c, s = cos(phi_h), sin(phi_h)
 *     e_x = x_d - (x_h + a*c);  e_y = y_d - (y_h + a*s)      hd - h, h of (22)
 *     vx = dx_d + K*e_x;  vy = dy_d + K*e_y                  hd_dot + K he
 *     u = c*vx + s*vy;  w = (-s*vx + c*vy)/a                 (26), J^-1 in closed form
 *     e = hypot(e_x, e_y);  e_lat = -sin(phi_d)*e_x + cos(phi_d)*e_y;  V = 0.5*(e_x^2 + e_y^2)  (34)
 */
#include <math.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "agv_pymath.h"

typedef struct {
    int unused;
} State;

/* the parameters' ranges: AGV_CHECKS (fmu_vars.h, from the Var rows), checked by the runtime
 * first; nothing to check across them, nothing to set up */
static int initialize(agv_instance *c) {
    (void)c;
    return 0;
}

static int step(agv_instance *c, double t, double h) {
    double *r = c->r;
    double K = r[VR_K], a = r[VR_a], phi_d = r[VR_phi_d];
    double co = cos(r[VR_phi_h]), si = sin(r[VR_phi_h]);
    double ex = r[VR_x_d] - (r[VR_x_h] + a * co); /* [m] */
    double ey = r[VR_y_d] - (r[VR_y_h] + a * si);
    double vx = r[VR_dx_d] + K * ex; /* [m/s] */
    double vy = r[VR_dy_d] + K * ey;
    (void)t;
    (void)h;
    r[VR_u] = co * vx + si * vy;         /* [m/s] (26) */
    r[VR_w] = (-si * vx + co * vy) / a;  /* [rad/s] (26) */
    r[VR_e] = agv_hypot(ex, ey);         /* [m] */
    r[VR_e_x] = ex;
    r[VR_e_y] = ey;
    r[VR_e_lat] = -sin(phi_d) * ex + cos(phi_d) * ey; /* [m] */
    r[VR_V] = 0.5 * (ex * ex + ey * ey); /* [m^2] (34) */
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
