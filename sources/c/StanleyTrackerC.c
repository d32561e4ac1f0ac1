/* StanleyTrackerC: the Stanley law (Thrun et al. 2006, Hoffmann et al. 2007), the native twin
 * of StanleyTracker.fmu (sources/stanley_tracker.py): the same interface (fmu_vars.h is
 * generated from that FMU's model description) and the same arithmetic as
 * agv_laws.geometric.stanley and point_errors, operation for operation:
 *
 *     psi = remainder(phi_gui - phi_h, 2 pi);  delta = psi + atan(k*e_gui/(k_soft + v_refd))
 *     delta clipped to [-delta_max, delta_max];  u = v_refd;  w = u*tan(delta)/a
 *     e_x = x_d - (x_h + a*c);  e_y = y_d - (y_h + a*s);  e, e_lat, V as LpcTrackerC
 */
#include <math.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "agv_pymath.h"

#define TWO_PI (2.0 * 3.141592653589793) /* 2.0 * math.pi */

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
    double a = r[VR_a], phi_d = r[VR_phi_d], v = r[VR_v_refd], dmax = r[VR_delta_max];
    double psi = agv_remainder(r[VR_phi_gui] - r[VR_phi_h], TWO_PI); /* [rad] */
    double delta = psi + atan(r[VR_k] * r[VR_e_gui] / (r[VR_k_soft] + v));
    double co = cos(r[VR_phi_h]), si = sin(r[VR_phi_h]);
    double ex, ey;
    (void)t;
    (void)h;
    if (delta > dmax)
        delta = dmax;
    else if (delta < -dmax)
        delta = -dmax;
    ex = r[VR_x_d] - (r[VR_x_h] + a * co); /* [m] */
    ey = r[VR_y_d] - (r[VR_y_h] + a * si);
    r[VR_u] = v;
    r[VR_w] = v * tan(delta) / a;
    r[VR_e] = agv_hypot(ex, ey);
    r[VR_e_x] = ex;
    r[VR_e_y] = ey;
    r[VR_e_lat] = -sin(phi_d) * ex + cos(phi_d) * ey;
    r[VR_V] = 0.5 * (ex * ex + ey * ey);
    r[VR_delta] = delta;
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
