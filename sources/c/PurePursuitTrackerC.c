/* PurePursuitTrackerC: pure pursuit (Coulter 1992), the native twin of PurePursuitTracker.fmu
 * (sources/pure_pursuit_tracker.py): the same interface (fmu_vars.h is generated from that
 * FMU's model description) and the same arithmetic as agv_laws.geometric.pure_pursuit and
 * point_errors, operation for operation:
 *
 *     c, s = cos(phi_h), sin(phi_h);  dx = x_la - x_h;  dy = y_la - y_h
 *     xv = c*dx + s*dy;  yv = -s*dx + c*dy;  l2 = xv*xv + yv*yv
 *     kappa = 2*yv/l2 (0 if l2 = 0);  u = v_refd;  w = u*kappa
 *     e_x = x_d - (x_h + a*c);  e_y = y_d - (y_h + a*s);  e, e_lat, V as LpcTrackerC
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
    double a = r[VR_a], phi_d = r[VR_phi_d], v = r[VR_v_refd];
    double co = cos(r[VR_phi_h]), si = sin(r[VR_phi_h]);
    double dx = r[VR_x_la] - r[VR_x_h], dy = r[VR_y_la] - r[VR_y_h]; /* [m] */
    double xv = co * dx + si * dy; /* [m] ahead */
    double yv = -si * dx + co * dy; /* [m] to the left */
    double l2 = xv * xv + yv * yv;
    double kappa = l2 > 0.0 ? 2.0 * yv / l2 : 0.0; /* [1/m] */
    double ex = r[VR_x_d] - (r[VR_x_h] + a * co); /* [m] */
    double ey = r[VR_y_d] - (r[VR_y_h] + a * si);
    (void)t;
    (void)h;
    r[VR_u] = v;
    r[VR_w] = v * kappa;
    r[VR_e] = agv_hypot(ex, ey);
    r[VR_e_x] = ex;
    r[VR_e_y] = ey;
    r[VR_e_lat] = -sin(phi_d) * ex + cos(phi_d) * ey;
    r[VR_V] = 0.5 * (ex * ex + ey * ey);
    r[VR_kappa] = kappa;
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
