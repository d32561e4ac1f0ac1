/* PiSpeedControllerC: the discrete PI wheel-speed controller (15)-(17), the native twin of
 * PiSpeedController.fmu (sources/pi_speed_controller.py): the same interface (fmu_vars.h
 * is generated from that FMU's model description) and the same law as
 * agv_laws.control.PiController, operation for operation:
 *
 *     err = v_ref - v;  I' = I + err*h;  M = Kp*err + Ki*I'                      (16)
 *     if M > M_max:  M = M_max,  keep I' only if err < 0   (conditional integration)
 *     if M < -M_max: M = -M_max, keep I' only if err > 0
 *     otherwise keep I'
 */
#include <math.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "agv_pymath.h"

typedef struct {
    double integral; /* [m] integral of the wheel-speed error */
} State;

/* the parameters' ranges (Kp, Ki finite, M_max > 0 or inf): AGV_CHECKS, checked first */
static int initialize(agv_instance *c) {
    ((State *)c->model)->integral = 0.0;
    return 0;
}

/* a restored state: the parameters' ranges (AGV_CHECKS) are all; the integral follows the
 * inputs (any double) */
static int restored(agv_instance *c) {
    (void)c;
    return 0;
}

static int step(agv_instance *c, double t, double h) {
    State *st = (State *)c->model;
    double *r = c->r;
    double M_max = agv_limit(r[VR_M_max]); /* DBL_MAX = none, as inf */
    double err = r[VR_v_ref] - r[VR_v];      /* [m/s] */
    double integral = st->integral + err * h; /* [m] */
    double M = r[VR_Kp] * err + r[VR_Ki] * integral; /* [N m] (16) */
    (void)t;
    if (M > M_max) {
        M = M_max;
        if (err < 0.0) st->integral = integral;
    } else if (M < -M_max) {
        M = -M_max;
        if (err > 0.0) st->integral = integral;
    } else {
        st->integral = integral;
    }
    r[VR_M] = M;
    return 0;
}

AGV_MODEL(State, initialize, step, restored)
