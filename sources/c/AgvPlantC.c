/* AgvPlantC: the hybrid tricycle-differential AGV, equations (1)-(11) and Algorithm 1's
 * steering limit (9), the native twin of AgvPlant.fmu (sources/agv_plant.py): the same
 * interface (fmu_vars.h is generated from that FMU's model description) and the same
 * arithmetic as agv_laws.plant (constants, fast_plant's stage, output_values, initial_state),
 * operation for operation and in Python's left-to-right order, so the same doubles.
 *
 * State x = [V_h, w_h, x_h, y_h, phi_h, x_b, y_b, phi_b]: longitudinal speed [m/s], yaw
 * rate [rad/s], drive-unit pose [m, m, rad], body (rear-axle) pose [m, m, rad]. Each
 * communication step of length h is integrated by classical RK4 in
 * n = max(1, ceil(h/dt_max - 1e-9)) equal sub-steps with the torques held (a step that
 * needs more than 10^6 is refused, as agv_laws.plant.substeps does).
 *
 * Model Exchange (the FMI 3.0 binary; AGV_MODEL_CONTINUOUS, agv_fmu.h): the states are x, in
 * its order (the outputs V_h, phi_h_dot, x_h, y_h, phi_h, x_b, y_b, phi_b of the model
 * description), the steering stop (9) is the discrete mode at_stop (FREE, AT_MAX, AT_MIN),
 * and the law is agv_laws.plant's, function for function: me_derivatives (motion, the RK4's
 * one STAGE, at the mode's me_speeds, with a limit set the speed states relaxed towards those
 * with the time constant dt_max), me_indicators (z_gamma_max, z_gamma_min), me_push and
 * me_event (fmi3UpdateDiscreteStates).
 */
#include <math.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "agv_pymath.h"

#define G 9.8 /* [m/s^2] gravity as printed in (3), agv_laws.params.G */
#define STOP_TOL 1e-9 /* [rad] agv_laws.plant.STOP_TOL: within this of the steering stop is at it */

enum { FREE = 0, AT_MAX = 1, AT_MIN = -1 }; /* agv_laws.plant's modes at_stop */

typedef struct {
    /* agv_laws.plant.constants: each the leading sub-product of an expression of
     * derivatives(), so that the inlined RK4 rounds exactly as the readable one */
    double half;     /* [m] 0.5*L_h */
    double F_sw, F_vw, R_h, v_eps;
    double k_aero;   /* [kg/m] 0.5*rho_air*S_agv*C_aero, (3) */
    double k_roll;   /* [N] G*m*C_roll, (3) */
    double F_vh, F_sh, two_R_h, L_h, m, I_h, L_b;
    int limited;     /* a finite steering limit (9) */
    double gamma_min, gamma_max;
    int rate_limited; /* a finite steering-rate limit */
    double gamma_rate_max; /* [rad/s] */
    int wheel_limited; /* a finite wheel-speed limit */
    double v_wheel_max; /* [m/s] */
    int constrained;  /* any of the limits: agv_laws.plant.constrained */
    /* Model Exchange's discrete state: FREE, AT_MAX or AT_MIN (agv_laws.plant.me_event); FREE
     * in co-simulation. In the padding before x: the State's size and every co-simulation
     * state byte are those of the State without it */
    int at_stop;
    double x[8];     /* the state */
} State;

/* PlantParams.check: the check across parameters (each parameter's range is its row in
 * sources/agv_plant.py, checked by the runtime first: AGV_CHECKS); the same message. */
static int check(agv_instance *c) {
    const double *r = c->r;
    char b1[AGV_REPR_SIZE], b2[AGV_REPR_SIZE];
    if (isnan(r[VR_gamma_min]) || isnan(r[VR_gamma_max]) || r[VR_gamma_min] > r[VR_gamma_max])
        return agv_fail(c, "gamma_min <= gamma_max required, got %s > %s", agv_repr(r[VR_gamma_min], b1),
                        agv_repr(r[VR_gamma_max], b2));
    return 0;
}

/* output_values(p, x), in OUTPUT_NAMES order */
static void outputs(agv_instance *c) {
    const State *st = (const State *)c->model;
    double *r = c->r;
    double V = st->x[0], w = st->x[1], xh = st->x[2], yh = st->x[3], phi_h = st->x[4];
    double xb = st->x[5], yb = st->x[6], phi_b = st->x[7];
    double half = 0.5 * r[VR_L_h], L_b = r[VR_L_b];
    double gamma = phi_h - phi_b;                        /* (9) */
    double cg = cos(gamma), cb = cos(phi_b), sb = sin(phi_b);
    double Vc = V * cg;
    double xb_dot = Vc * cb, yb_dot = Vc * sb;           /* (7) */
    double phib_dot = V * sin(gamma) / L_b;
    r[VR_v_L] = V - w * half;                            /* (5)-(6) */
    r[VR_v_R] = V + w * half;
    r[VR_V_h] = V;
    r[VR_x_h] = xh;
    r[VR_y_h] = yh;
    r[VR_phi_h] = phi_h;
    r[VR_phi_h_dot] = w;
    r[VR_x_b] = xb;
    r[VR_y_b] = yb;
    r[VR_phi_b] = phi_b;
    r[VR_gamma] = gamma;
    r[VR_a_lat] = V * w;                                 /* [m/s^2] */
    r[VR_res_10] = xb_dot * sb - yb_dot * cb;            /* (10) */
    r[VR_res_11] = xb_dot * sin(phi_b + gamma) - yb_dot * cos(phi_b + gamma) - phib_dot * L_b * cg; /* (11) */
    r[VR_hitch] = agv_hypot(xh - xb - L_b * cb, yh - yb - L_b * sb);
}

/* agv_laws.plant.constants: the State's fields derived from the parameters */
static void constants(const double *r, State *st) {
    st->half = 0.5 * r[VR_L_h];
    st->F_sw = r[VR_F_sw];
    st->F_vw = r[VR_F_vw];
    st->R_h = r[VR_R_h];
    st->v_eps = r[VR_v_eps];
    st->k_aero = 0.5 * r[VR_rho_air] * r[VR_S_agv] * r[VR_C_aero];
    st->k_roll = G * r[VR_m] * r[VR_C_roll];
    st->F_vh = r[VR_F_vh];
    st->F_sh = r[VR_F_sh];
    st->two_R_h = 2.0 * r[VR_R_h];
    st->L_h = r[VR_L_h];
    st->m = r[VR_m];
    st->I_h = r[VR_I_h];
    st->L_b = r[VR_L_b];
    st->gamma_min = agv_limit(r[VR_gamma_min]); /* +-DBL_MAX = none, as +-inf */
    st->gamma_max = agv_limit(r[VR_gamma_max]);
    st->limited = st->gamma_max != INFINITY || st->gamma_min != -INFINITY;
    st->gamma_rate_max = agv_limit(r[VR_gamma_rate_max]);
    st->rate_limited = st->gamma_rate_max != INFINITY;
    st->v_wheel_max = agv_limit(r[VR_v_wheel_max]);
    st->wheel_limited = st->v_wheel_max != INFINITY;
    st->constrained = st->limited || st->rate_limited || st->wheel_limited;
}

static int initialize(agv_instance *c) {
    State *st = (State *)c->model;
    const double *r = c->r;
    double x0 = r[VR_x0], y0 = r[VR_y0], phi0 = r[VR_phi0];
    if (check(c) != 0) return -1;
    constants(r, st);
    /* initial_state: at rest, body aligned behind the drive unit (gamma = 0) */
    st->x[0] = 0.0;
    st->x[1] = 0.0;
    st->x[2] = x0;
    st->x[3] = y0;
    st->x[4] = phi0;
    st->x[5] = x0 - r[VR_L_b] * cos(phi0);
    st->x[6] = y0 - r[VR_L_b] * sin(phi0);
    st->x[7] = phi0;
    st->at_stop = FREE;
    outputs(c);
    return 0;
}

/* The right-hand side of (1)-(8) at (V, w, phi_h, phi_b) for the torques M_L, M_R, as in
 * agv_laws.plant._STAGE (the fast integrator's one stage): dV (2), dw (2), dx_h, dy_h (6), dx_b, dy_b, dphi_b (7). */
#define STAGE(V, w, p, q, a, b, cx, dy, f, e, hb)                                             \
    do {                                                                                       \
        double v_R = V + w * half, v_L = V - w * half;                      /* (5)-(6) */      \
        double Me_R = M_R - F_sw * tanh(v_R / v_eps) - F_vw * v_R / R_h;    /* (1) */          \
        double Me_L = M_L - F_sw * tanh(v_L / v_eps) - F_vw * v_L / R_h;                       \
        double s_V = tanh(V / v_eps);                                                          \
        double g_ = p - q, Vc_;                                             /* (9) */          \
        a = ((Me_R + Me_L) / two_R_h - (k_aero * V * V * s_V + k_roll * s_V)) / m;  /* (2),(3) */ \
        b = ((Me_R - Me_L) * L_h / two_R_h - (F_vh * w + F_sh * tanh(w * half / v_eps))) / I_h; /* (2),(4) */ \
        Vc_ = V * cos(g_);                                                                     \
        cx = V * cos(p);                                                    /* (6) */          \
        dy = V * sin(p);                                                                       \
        f = Vc_ * cos(q);                                                   /* (7) */          \
        e = Vc_ * sin(q);                                                                      \
        hb = V * sin(g_) / L_b;                                                                \
    } while (0)

/* agv_laws.plant.wheel_limited: (V, w) scaled by v_wheel_max / top, in place, when the faster
 * wheel top = max(|V + w L_h/2|, |V - w L_h/2|) exceeds v_wheel_max */
static void wheel_limited(const State *st, double *V, double *w) {
    if (st->wheel_limited) {
        const double a = fabs(*V + *w * st->half), b = fabs(*V - *w * st->half); /* (5)-(6) */
        const double top = a > b ? a : b;
        if (top > st->v_wheel_max) {
            const double scale = st->v_wheel_max / top;
            *V = *V * scale;
            *w = *w * scale;
        }
    }
}

/* agv_laws.plant.effective (the fast form's _EFFECTIVE): the speeds (V, w) the limits let
 * the vehicle move at, at the steering ph - pb, in place: the steering-rate limit on
 * w - phi_b_dot, the steering stop (9), then the wheel-speed limit (V and w scaled so that
 * the faster wheel runs at v_wheel_max). */
static void effective(const State *st, double *V, double *w, double ph, double pb) {
    if (st->limited || st->rate_limited) {
        const double pbd = *V * sin(ph - pb) / st->L_b; /* (7) */
        if (st->rate_limited) {
            if (*w > pbd + st->gamma_rate_max)
                *w = pbd + st->gamma_rate_max;
            else if (*w < pbd - st->gamma_rate_max)
                *w = pbd - st->gamma_rate_max;
        }
        if (pb + (st->gamma_max - STOP_TOL) <= ph && ph <= pb + (st->gamma_max + STOP_TOL)) { /* at the stop */
            if (*w > pbd) *w = pbd;
        } else if (pb + (st->gamma_min - STOP_TOL) <= ph && ph <= pb + (st->gamma_min + STOP_TOL)) {
            if (*w < pbd) *w = pbd;
        }
    }
    wheel_limited(st, V, w);
}

/* the constants STAGE reads, from the State st, and the torques [N m] (held over a step) */
#define STAGE_CONSTANTS(st, c)                                                                            \
    const double half = (st)->half, F_sw = (st)->F_sw, F_vw = (st)->F_vw, R_h = (st)->R_h, v_eps = (st)->v_eps; \
    const double k_aero = (st)->k_aero, k_roll = (st)->k_roll, F_vh = (st)->F_vh, F_sh = (st)->F_sh;     \
    const double two_R_h = (st)->two_R_h, L_h = (st)->L_h, m = (st)->m, I_h = (st)->I_h, L_b = (st)->L_b; \
    const double M_L = (c)->r[VR_M_L], M_R = (c)->r[VR_M_R]

static int step(agv_instance *c, double t, double h) {
    State *st = (State *)c->model;
    STAGE_CONSTANTS(st, c);
    double V = st->x[0], w = st->x[1], xh = st->x[2], yh = st->x[3];
    double ph = st->x[4], xb = st->x[5], yb = st->x[6], pb = st->x[7];
    double dt_max = c->r[VR_dt_max], n_real = h / dt_max, dt, hdt, c6;
    const int lim = st->constrained;
    long n, k;
    (void)t;
    if (!(n_real <= 1e6)) /* agv_laws.plant.substeps: at most MAX_SUBSTEPS = 10**6 */
        return agv_fail(c, "a step of %g s needs %.3g RK4 sub-steps of at most dt_max = %g s; at most "
                           "1e+06 are allowed: use a smaller communication step or a larger dt_max",
                        h, n_real, dt_max);
    n_real = ceil(n_real - 1e-9);
    n = n_real < 1.0 ? 1 : (long)n_real; /* max(1, ceil(h/dt_max - 1e-9)) */
    dt = h / (double)n;
    hdt = 0.5 * dt;
    c6 = dt / 6.0;
    for (k = 0; k < n; k++) {
        double V1, w1, V2, w2, V3, w3, V4, w4, p2, q2, p3, q3, p4, q4;
        double a1, b1, c1, d1, f1, e1, h1, a2, b2, c2, d2, f2, e2, h2;
        double a3, b3, c3, d3, f3, e3, h3, a4, b4, c4, d4, f4, e4, h4;
        V1 = V; /* stage 1: state x */
        w1 = w;
        if (lim) effective(st, &V1, &w1, ph, pb); /* the speeds the stage moves at */
        STAGE(V1, w1, ph, pb, a1, b1, c1, d1, f1, e1, h1);
        V2 = V + hdt * a1; /* stage 2: x + dt/2 k1 */
        w2 = w + hdt * b1;
        p2 = ph + hdt * w1;
        q2 = pb + hdt * h1;
        if (lim) effective(st, &V2, &w2, p2, q2);
        STAGE(V2, w2, p2, q2, a2, b2, c2, d2, f2, e2, h2);
        V3 = V + hdt * a2; /* stage 3: x + dt/2 k2 */
        w3 = w + hdt * b2;
        p3 = ph + hdt * w2;
        q3 = pb + hdt * h2;
        if (lim) effective(st, &V3, &w3, p3, q3);
        STAGE(V3, w3, p3, q3, a3, b3, c3, d3, f3, e3, h3);
        V4 = V + dt * a3; /* stage 4: x + dt k3 */
        w4 = w + dt * b3;
        p4 = ph + dt * w3;
        q4 = pb + dt * h3;
        if (lim) effective(st, &V4, &w4, p4, q4);
        STAGE(V4, w4, p4, q4, a4, b4, c4, d4, f4, e4, h4);
        V = V + c6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        w = w + c6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
        xh = xh + c6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4);
        yh = yh + c6 * (d1 + 2.0 * d2 + 2.0 * d3 + d4);
        ph = ph + c6 * (w1 + 2.0 * w2 + 2.0 * w3 + w4);
        xb = xb + c6 * (f1 + 2.0 * f2 + 2.0 * f3 + f4);
        yb = yb + c6 * (e1 + 2.0 * e2 + 2.0 * e3 + e4);
        pb = pb + c6 * (h1 + 2.0 * h2 + 2.0 * h3 + h4);
        if (st->limited) { /* clamp_steering, Algorithm 1 / (9): the angle limit */
            if (ph > pb + st->gamma_max)
                ph = pb + st->gamma_max;
            else if (ph < pb + st->gamma_min)
                ph = pb + st->gamma_min;
        }
        if (lim) effective(st, &V, &w, ph, pb); /* constrain: the state moves as it may */
    }
    st->x[0] = V;
    st->x[1] = w;
    st->x[2] = xh;
    st->x[3] = yh;
    st->x[4] = ph;
    st->x[5] = xb;
    st->x[6] = yb;
    st->x[7] = pb;
    outputs(c);
    return 0;
}

/* ---- Model Exchange (agv_fmu.h: AGV_MODEL_CONTINUOUS) ---------------------------------- */

static void get_states(const agv_instance *c, double x[]) {
    const State *st = (const State *)c->model;
    int k;
    for (k = 0; k < 8; k++) x[k] = st->x[k];
}

/* the Python twin's me_set_state: the state and its outputs */
static void set_states(agv_instance *c, const double x[]) {
    State *st = (State *)c->model;
    int k;
    for (k = 0; k < 8; k++) st->x[k] = x[k];
    outputs(c);
}

/* agv_laws.plant.motion: the right-hand side (1)-(8) when the vehicle moves at the speeds
 * (V, w) with the headings phi_h, phi_b, in the state's order: the RK4's STAGE, d phi_h / dt
 * = w. The one law of the step and of Model Exchange. */
static void motion(const agv_instance *c, double V, double w, double phi_h, double phi_b, double d[8]) {
    const State *st = (const State *)c->model;
    STAGE_CONSTANTS(st, c);
    STAGE(V, w, phi_h, phi_b, d[0], d[1], d[2], d[3], d[5], d[6], d[7]);
    d[4] = w;
}

/* agv_laws.plant.me_speeds: the speeds (V, w) the vehicle moves at in the mode at_stop, in
 * place: at a stop w = phi_b_dot (7), free the rate bound; then the wheel limit */
static void me_speeds(const State *st, double *V, double *w, double phi_h, double phi_b, int at_stop) {
    if (at_stop != FREE) {
        *w = *V * sin(phi_h - phi_b) / st->L_b; /* (7) */
    } else if (st->rate_limited) {
        const double pbd = *V * sin(phi_h - phi_b) / st->L_b; /* (7) */
        if (*w > pbd + st->gamma_rate_max)
            *w = pbd + st->gamma_rate_max;
        else if (*w < pbd - st->gamma_rate_max)
            *w = pbd - st->gamma_rate_max;
    }
    wheel_limited(st, V, w);
}

/* agv_laws.plant.me_derivatives(p, x, M_L, M_R, tau = dt_max, at_stop): without a limit
 * motion at the state's speeds; with one, motion at the mode's me_speeds and the speed states
 * relaxed towards them (free), or at a stop the yaw rate on its constraint and d phi_h / dt =
 * d phi_b / dt */
static void me_derivatives(const agv_instance *c, const double x[8], int at_stop, double d[8]) {
    const State *st = (const State *)c->model;
    const double tau = c->r[VR_dt_max];
    const double V = x[0], w = x[1], phi_h = x[4], phi_b = x[7];
    double Ve = V, we = w;
    if (!st->constrained) {
        motion(c, V, w, phi_h, phi_b, d);
        return;
    }
    me_speeds(st, &Ve, &we, phi_h, phi_b, at_stop);
    motion(c, Ve, we, phi_h, phi_b, d);
    d[0] = d[0] + (Ve - V) / tau;
    if (at_stop == FREE) {
        d[1] = d[1] + (we - w) / tau;
    } else {
        const double s = sin(phi_h - phi_b) / st->L_b;
        d[1] = d[0] * s + (V * s - w) / tau;
        d[4] = d[7];
    }
}

/* agv_laws.plant.me_push: at the stop at_stop, how hard the free law drives the hitch into it
 * [rad/s2], > 0 while the stop holds */
static double me_push(const agv_instance *c, const double x[8], int at_stop) {
    const State *st = (const State *)c->model;
    const double phi_h = x[4], phi_b = x[7];
    double Ve = x[0], we = x[1], d[8], a;
    me_speeds(st, &Ve, &we, phi_h, phi_b, at_stop);
    motion(c, Ve, we, phi_h, phi_b, d);
    a = d[1] - d[0] * sin(phi_h - phi_b) / st->L_b;
    return at_stop == AT_MAX ? a : -a;
}

/* agv_laws.plant.me_indicators: (z_max, z_min) of the mode at_stop */
static void me_indicators(const agv_instance *c, const double x[8], int at_stop, double z[2]) {
    const State *st = (const State *)c->model;
    const double lo = st->gamma_min, hi = st->gamma_max, gamma = x[4] - x[7];
    z[0] = hi != INFINITY ? hi - gamma : 1.0;
    z[1] = lo != -INFINITY ? gamma - lo : 1.0;
    if (at_stop == AT_MAX)
        z[0] = me_push(c, x, AT_MAX);
    else if (at_stop == AT_MIN)
        z[1] = me_push(c, x, AT_MIN);
}

/* agv_laws.plant.me_event: the discrete update, y from x and the new mode *at_stop; 1 if y
 * differs from x (Python's y != list(x): an element it never assigns is x's own object, equal
 * even if NaN; an assigned one is compared with ==) */
static int me_event(const agv_instance *c, const double x[8], double y[8], int *at_stop) {
    const State *st = (const State *)c->model;
    static const int modes[3] = {AT_MAX, AT_MIN, AT_MAX}; /* gamma_max again last (plant.py) */
    const double stops[3] = {st->gamma_max, st->gamma_min, st->gamma_max};
    int k, assigned = 0, mode = *at_stop;
    for (k = 0; k < 8; k++) y[k] = x[k];
    if (mode != FREE && me_push(c, y, mode) <= 0.0) mode = FREE;
    for (k = 0; k < 3; k++) {
        const int m = modes[k];
        const double stop = stops[k];
        double V, w, phi_h, phi_b, rel, gamma;
        int reached;
        if ((mode != FREE && mode != m) || fabs(stop) == INFINITY) continue;
        V = y[0];
        w = y[1];
        phi_h = y[4];
        phi_b = y[7];
        rel = (w - V * sin(phi_h - phi_b) / st->L_b) * (double)m; /* > 0: outwards */
        gamma = phi_h - phi_b;
        reached = m == AT_MAX ? gamma >= stop - STOP_TOL : gamma <= stop + STOP_TOL;
        if (mode == m || (reached && rel >= 0.0)) {
            y[4] = phi_b + stop;
            y[1] = V * sin(y[4] - phi_b) / st->L_b;
            assigned = 1;
            mode = me_push(c, y, m) > 0.0 ? m : FREE;
        }
    }
    *at_stop = mode;
    return assigned && (y[1] != x[1] || y[4] != x[4]);
}

/* the hooks: the model's state and mode */
static void derivatives(agv_instance *c, double dx[]) {
    const State *st = (const State *)c->model;
    me_derivatives(c, st->x, st->at_stop, dx);
}

static void indicators(agv_instance *c, double z[]) {
    const State *st = (const State *)c->model;
    me_indicators(c, st->x, st->at_stop, z);
}

/* Event Mode: the plant's me_event; the states (and outputs) set if they changed */
static int event(agv_instance *c, int *changed) {
    State *st = (State *)c->model;
    double y[8];
    int at_stop = st->at_stop;
    *changed = me_event(c, st->x, y, &at_stop);
    st->at_stop = at_stop;
    if (*changed) set_states(c, y);
    return 0;
}

/* a restored state: the parameters, every field derived from them equal to what they give
 * (constants), the mode at_stop one of FREE, AT_MAX, AT_MIN, a stop only if that stop is set
 * and in Model Exchange (FREE in co-simulation); the state x follows the inputs (any double) */
static int restored(agv_instance *c) {
    const State *st = (const State *)c->model;
    State ref;
    char b1[AGV_REPR_SIZE], b2[AGV_REPR_SIZE];
    if (check(c) != 0) return -1;
    constants(c->r, &ref);
#define SAME_DOUBLE(f) \
    if (!(st->f == ref.f)) \
        return agv_fail(c, "field " #f " is %s, the parameters give %s", agv_repr(st->f, b1), agv_repr(ref.f, b2));
#define SAME_INT(f) \
    if (st->f != ref.f) return agv_fail(c, "field " #f " is %d, the parameters give %d", st->f, ref.f);
    SAME_DOUBLE(half) SAME_DOUBLE(F_sw) SAME_DOUBLE(F_vw) SAME_DOUBLE(R_h) SAME_DOUBLE(v_eps)
    SAME_DOUBLE(k_aero) SAME_DOUBLE(k_roll) SAME_DOUBLE(F_vh) SAME_DOUBLE(F_sh) SAME_DOUBLE(two_R_h)
    SAME_DOUBLE(L_h) SAME_DOUBLE(m) SAME_DOUBLE(I_h) SAME_DOUBLE(L_b) SAME_DOUBLE(gamma_min)
    SAME_DOUBLE(gamma_max) SAME_DOUBLE(gamma_rate_max) SAME_INT(limited) SAME_INT(rate_limited)
    SAME_DOUBLE(v_wheel_max) SAME_INT(wheel_limited) SAME_INT(constrained)
#undef SAME_DOUBLE
#undef SAME_INT
    if (st->at_stop != FREE && st->at_stop != AT_MAX && st->at_stop != AT_MIN)
        return agv_fail(c, "field at_stop is %d (must be -1, 0 or 1)", st->at_stop);
    if (st->at_stop != FREE && !c->model_exchange)
        return agv_fail(c, "field at_stop is %d in a co-simulation instance (must be 0)", st->at_stop);
    if ((st->at_stop == AT_MAX && st->gamma_max == INFINITY) || (st->at_stop == AT_MIN && st->gamma_min == -INFINITY))
        return agv_fail(c, "field at_stop is %d, a stop that is not set", st->at_stop);
    return 0;
}

AGV_MODEL_CONTINUOUS(State, initialize, step, restored, 8, get_states, set_states, derivatives, 2, indicators, event)
