/* InverseKinematicsC: the wheel-speed references (14) of the differential drive unit, the
 * native twin of InverseKinematics.fmu (sources/inverse_kinematics.py): the same interface
 * (fmu_vars.h is generated from that FMU's model description) and the same law as
 * agv_laws.control.inverse_kinematics, operation for operation:
 *
 *     half = 0.5*L_h*w;  v_L_ref = u - half;  v_R_ref = u + half      (14)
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
    double half = 0.5 * r[VR_L_h] * r[VR_w]; /* [m/s] */
    (void)t;
    (void)h;
    r[VR_v_L_ref] = r[VR_u] - half; /* [m/s] (14) */
    r[VR_v_R_ref] = r[VR_u] + half;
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
