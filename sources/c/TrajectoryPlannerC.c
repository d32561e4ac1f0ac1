/* TrajectoryPlannerC: the reference curves (37)-(42) sampled at the arc length s(t) of the
 * speed profile v_refd = V_amp*|sin(omega_v t)| (sections 4 and 6), the native twin of
 * TrajectoryPlanner.fmu (sources/trajectory_planner.py): the same interface (fmu_vars.h is
 * generated from that FMU's model description) and the same arithmetic as agv_laws.curves
 * (circle, ellipse, lemniscate, arc_length_closed_form, ArcLengthCurve, unwrap), operation
 * for operation and in Python's left-to-right order:
 *
 *   - at initialisation the curve's arc length is integrated per 1/128 of the parameter
 *     range by 5-point Gauss-Legendre (cum), and the parameter at arc length r is found per
 *     segment at 8 Chebyshev points by Newton's method and interpolated by a degree-7
 *     polynomial in monomial form (ArcLengthCurve._segment_inverse);
 *   - each step: s(t) in closed form, tau(s) by one bisection and one Horner sum, the
 *     point, tangent angle (unwrapped to be continuous), velocity and curvature from the
 *     analytic first and second derivatives (ArcLengthCurve.sample).
 *
 * For the guidance outputs, also agv_laws.guidance.GuidanceSensor with
 * agv_laws.curves.PathProjection: the closest point of the curve to the sensed point of the
 * pose inputs, found globally (1024 samples, bracketed Newton, deterministic
 * ties) at the first step and then followed by a safeguarded local Newton from the
 * quadratic extrapolation of the last parameters, re-searched globally where the local
 * minimum disappears; its signed distance e_gui and arc length s_gui (the forward
 * polynomials ArcLengthCurve._segment_forward / arc_length). A step whose pose equals the
 * previous one (==) reuses the previous closest point, as GuidanceSensor does (which
 * also treats an input never set again as unchanged when it is NaN; this one re-searches).
 *
 * (About 500 lines, one file on purpose: it is agv_laws.curves and the planner FMU, function
 * for function, and must change with them operation for operation.)
 *
 * Python's sum() of floats (CPython 3.11) adds left to right from 0; CPython 3.12 adds with
 * compensation instead, so the Python planner's Chebyshev coefficients, and only they,
 * may differ in the last bits when it runs in a 3.12 interpreter.
 */
#include <math.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "agv_pymath.h"

#define PI 3.141592653589793 /* math.pi */
#define TWO_PI (2.0 * PI)    /* agv_laws.curves.TWO_PI */
#define SEGMENTS 128         /* ArcLengthCurve(segments=128) */
#define NODES 8              /* ArcLengthCurve(nodes=8): degree-7 polynomials */

enum { CIRCLE = 1, ELLIPSE = 2, LEMNISCATE = 3 }; /* agv_laws.params.CURVES */

typedef struct {
    int curve;
    double a, b;   /* [m] circle radius a; ellipse semi-axes a, b; lemniscate k = sqrt(2)*a_lem */
    double knots[SEGMENTS + 1]; /* [rad] */
    double cum[SEGMENTS + 1];   /* [m] arc length at each knot */
    double perimeter;           /* [m] */
    double mid[SEGMENTS], scale[SEGMENTS]; /* [m], [1/m] */
    double coeffs[SEGMENTS][NODES];        /* monomial coefficients, lowest power first */
    /* the arc length of a parameter: ArcLengthCurve._forward */
    double fmid[SEGMENTS], fscale[SEGMENTS]; /* [rad], [1/rad] */
    double fcoeffs[SEGMENTS][NODES];
    /* PathProjection */
    int has_tau;
    double tau, d1, d2;          /* [rad] closest point (unwrapped), its last two changes */
    int has_pose;
    double pose[3];              /* the pose inputs of the last search */
    double e_gui, s_gui;         /* [m] its results */
    double phi_gui, x_la, y_la;  /* [rad] tangent there, [m] the look-ahead point */
} State;

/* ---- the curves: derivative and frame (point, first and second derivative) -------- */

static void deriv(const State *p, double t, double *dx, double *dy) {
    if (p->curve == LEMNISCATE) { /* (41)-(42) with k = sqrt(2)*a */
        double k = p->a, s = sin(t), s2 = s * s;
        double d2 = agv_pow(1.0 + s2, 2.0); /* (1.0 + s2) ** 2 */
        *dx = -k * s * (3.0 - s2) / d2;
        *dy = k * (1.0 - 3.0 * s2) / d2;
    } else { /* circle (37)-(38): b = a; ellipse (39)-(40) */
        *dx = -p->a * sin(t);
        *dy = p->b * cos(t);
    }
}

static void frame(const State *p, double t, double f[6]) {
    double s = sin(t), c = cos(t);
    if (p->curve == LEMNISCATE) {
        double k = p->a, s2 = s * s, d = 1.0 + s2, d2 = d * d;
        double kc3 = k * c / (d2 * d);
        f[0] = k * c / d;
        f[1] = k * c * s / d;
        f[2] = -k * s * (3.0 - s2) / d2;
        f[3] = k * (1.0 - 3.0 * s2) / d2;
        f[4] = -kc3 * (3.0 - 12.0 * s2 + s2 * s2);
        f[5] = kc3 * (6.0 * s2 - 10.0) * s;
    } else {
        double a = p->a, b = p->b;
        f[0] = a * c;
        f[1] = b * s;
        f[2] = -a * s;
        f[3] = b * c;
        f[4] = -a * c;
        f[5] = -b * s;
    }
}

static double speed(const State *p, double t) { /* [m/rad] |c'(t)| */
    double dx, dy;
    deriv(p, t, &dx, &dy);
    return agv_hypot(dx, dy);
}

/* _gauss_legendre_length: arc length [m] from t0 to t1, nodes in the order of _GL */
static double length(const State *p, double t0, double t1) {
    static const double x[5] = {0.0, -0.5384693101056831, 0.5384693101056831, -0.9061798459386640,
                                0.9061798459386640};
    static const double w[5] = {0.5688888888888889, 0.4786286704993665, 0.4786286704993665,
                                0.2369268850561891, 0.2369268850561891};
    double mid = 0.5 * (t0 + t1), half = 0.5 * (t1 - t0), v[5];
    int j;
    for (j = 0; j < 5; j++) v[j] = speed(p, mid + half * x[j]);
    return half * (w[0] * v[0] + w[1] * v[1] + w[2] * v[2] + w[3] * v[3] + w[4] * v[4]);
}

/* ---- arc length -> parameter ------------------------------------------------- */

/* ArcLengthCurve._segment: bisect.bisect_right(cum, r) - 1, clamped to a segment */
static int segment(const State *p, double r) {
    int lo = 0, hi = SEGMENTS + 1;
    while (lo < hi) {
        int m = (lo + hi) / 2;
        if (r < p->cum[m])
            hi = m;
        else
            lo = m + 1;
    }
    lo -= 1;
    return lo < 0 ? 0 : lo > SEGMENTS - 1 ? SEGMENTS - 1 : lo;
}

/* Python's max(a, b) and min(a, b): the first argument unless the second is larger / smaller */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

/* ArcLengthCurve.tau_newton: the parameter [rad] at arc length s [m] by Newton's method */
static double tau_newton(const State *p, double s) {
    double laps = floor(s / p->perimeter);
    double r = s - laps * p->perimeter;
    int i = segment(p, r), it;
    double t0 = p->knots[i], t1 = p->knots[i + 1], c_i = p->cum[i];
    double t = py_min(py_max(t0 + (r - c_i) / py_max(speed(p, t0), 1e-300), t0), t1);
    for (it = 0; it < 50; it++) {
        double step = (c_i + length(p, t0, t) - r) / speed(p, t);
        t -= step;
        if (fabs(step) <= 1e-15) break;
    }
    return laps * TWO_PI + t;
}

/* The monomial coefficients (lowest power first) of the degree NODES-1 polynomial in u that
 * interpolates values[j] at the Chebyshev points u = cos(angles[j]) (the cheb sums and
 * _chebyshev_to_monomial) */
static void chebyshev_fit(const double values[NODES], const double angles[NODES], double mono[NODES]) {
    double cheb[NODES], T[NODES][NODES];
    int j, k;
    for (k = 0; k < NODES; k++) {
        double sum = 0.0; /* sum() of CPython 3.11: left to right */
        for (j = 0; j < NODES; j++) sum += values[j] * cos(k * angles[j]);
        cheb[k] = (k ? 2.0 : 1.0) / NODES * sum;
    }
    /* T_0 = 1, T_1 = u, T_k = 2u T_(k-1) - T_(k-2): T[k][0..k], exact small integers */
    for (k = 0; k < NODES; k++)
        for (j = 0; j < NODES; j++) T[k][j] = 0.0;
    T[0][0] = 1.0;
    T[1][1] = 1.0;
    for (k = 2; k < NODES; k++)
        for (j = 0; j <= k; j++) T[k][j] = 2.0 * (j ? T[k - 1][j - 1] : 0.0) - (j <= k - 2 ? T[k - 2][j] : 0.0);
    for (j = 0; j < NODES; j++) mono[j] = 0.0;
    for (k = 0; k < NODES; k++)
        for (j = 0; j <= k; j++) mono[j] += cheb[k] * T[k][j];
}

/* ArcLengthCurve._segment_inverse for segment i: tau(r) at Chebyshev points of [cum_i, cum_i+1] */
static void segment_inverse(State *p, int i) {
    double a = p->cum[i], b = p->cum[i + 1];
    double mid = 0.5 * (a + b), half = 0.5 * (b - a);
    double angles[NODES], values[NODES];
    int j;
    for (j = 0; j < NODES; j++) {
        angles[j] = PI * (j + 0.5) / NODES;
        values[j] = tau_newton(p, mid + half * cos(angles[j]));
    }
    chebyshev_fit(values, angles, p->coeffs[i]);
    p->mid[i] = mid;
    p->scale[i] = 1.0 / half;
}

/* ArcLengthCurve.tau_at: the parameter [rad] at arc length s [m] */
static double tau_at(const State *p, double s) {
    double laps = floor(s / p->perimeter);
    double r = s - laps * p->perimeter;
    int i = segment(p, r), k;
    double u = (r - p->mid[i]) * p->scale[i], t = 0.0;
    for (k = NODES - 1; k >= 0; k--) t = t * u + p->coeffs[i][k];
    return laps * TWO_PI + t;
}

/* ArcLengthCurve.sample: x, y [m], phi [rad], dx, dy [m/s], kappa [1/m] at arc length s
 * [m] moving at speed v [m/s] */
static void sample(const State *p, double s, double v, double out[6]) {
    double f[6], sp;
    frame(p, tau_at(p, s), f);
    sp = agv_hypot(f[2], f[3]);
    out[0] = f[0];
    out[1] = f[1];
    out[2] = atan2(f[3], f[2]);
    out[3] = v * f[2] / sp;
    out[4] = v * f[3] / sp;
    out[5] = (f[2] * f[5] - f[3] * f[4]) / (sp * sp * sp);
}

/* ---- guidance: the closest point of the curve to the sensed point ----------------- */

#define FOOT_TOL 1e-8       /* [rad] a Newton step this small ends the local search */
#define FOOT_MAX_STEP 0.05  /* [rad] largest step of the local search */
#define FOOT_MAX_ITER 50
#define GLOBAL_SAMPLES 1024 /* parameter samples of the global search */
#define TIE 1e-12           /* [m] distances this close are a tie */
#define TIE_TAU 1e-9        /* [rad] parameter distances this close are a tie too */

/* ArcLengthCurve._segment_forward for segment i: s(t) - cum_i at Chebyshev points */
static void segment_forward(State *p, int i) {
    double a = p->knots[i], b = p->knots[i + 1];
    double mid = 0.5 * (a + b), half = 0.5 * (b - a);
    double angles[NODES], values[NODES];
    int j;
    for (j = 0; j < NODES; j++) {
        angles[j] = PI * (j + 0.5) / NODES;
        values[j] = length(p, a, mid + half * cos(angles[j]));
    }
    chebyshev_fit(values, angles, p->fcoeffs[i]);
    p->fmid[i] = mid;
    p->fscale[i] = 1.0 / half;
}

/* ArcLengthCurve.arc_length: arc length [m] from parameter 0 to t [rad], any real t */
static double arc_length_of(const State *p, double t) {
    double laps = floor(t / TWO_PI);
    double r = t - laps * TWO_PI;
    double x = r * (SEGMENTS / TWO_PI); /* _per_rad = segments / TWO_PI */
    int i = x >= SEGMENTS - 1 ? SEGMENTS - 1 : x > 0.0 ? (int)x : 0; /* min(int(x), 127) */
    const double *c = p->fcoeffs[i];
    double u = (r - p->fmid[i]) * p->fscale[i];
    double s = ((((((c[7] * u + c[6]) * u + c[5]) * u + c[4]) * u + c[3]) * u + c[2]) * u + c[1]) * u + c[0];
    return laps * p->perimeter + p->cum[i] + s;
}

/* Python's float x % y for y > 0: fmod, then the sign of y */
static double py_mod(double x, double y) {
    double m = fmod(x, y);
    if (m != 0.0) {
        if ((y < 0.0) != (m < 0.0)) m += y;
    } else {
        m = copysign(0.0, y);
    }
    return m;
}

static double py_square(double x) { return agv_pow(fabs(x), 2.0); } /* x ** 2 in CPython */

/* signed_distance: n . (c - h) [m], n the left unit normal of the direction of travel */
static double signed_distance(const double f[6], double hx, double hy) {
    return (f[2] * (f[1] - hy) - f[3] * (f[0] - hx)) / agv_hypot(f[2], f[3]);
}

static double foot_f(const State *p, double hx, double hy, double t) { /* curves._f */
    double f[6];
    frame(p, t, f);
    return f[2] * (f[0] - hx) + f[3] * (f[1] - hy);
}

/* curves._foot_bracketed: zero of f in [lo, hi] from tau, Newton inside the bracket, else
 * bisection */
static double foot_bracketed(const State *p, double hx, double hy, double lo, double hi, double tau) {
    const double tol = 1e-14;
    int it;
    for (it = 0; it < 200; it++) {
        double f6[6], rx, ry, f, df, next;
        frame(p, tau, f6);
        rx = f6[0] - hx;
        ry = f6[1] - hy;
        f = f6[2] * rx + f6[3] * ry;
        if (f < 0.0)
            lo = tau;
        else if (f > 0.0)
            hi = tau;
        else
            return tau;
        df = f6[2] * f6[2] + f6[3] * f6[3] + f6[4] * rx + f6[5] * ry;
        next = df > 0.0 ? tau - f / df : 0.5 * (lo + hi);
        if (!(lo < next && next < hi)) next = 0.5 * (lo + hi);
        if (fabs(next - tau) <= tol || hi - lo <= tol) return next;
        tau = next;
    }
    return tau;
}

/* curves._before: the global search's order of (distance, parameter distance from prefer,
 * parameter) */
static int before(const double key[3], const double best[3]) {
    if (key[0] < best[0] - TIE) return 1;
    if (key[0] > best[0] + TIE) return 0;
    if (key[1] < best[1] - TIE_TAU) return 1;
    if (key[1] > best[1] + TIE_TAU) return 0;
    return key[2] < best[2];
}

/* curves.closest_global: parameter [rad] of the closest point to h, the value equal modulo
 * 2 pi nearest prefer */
static double closest_global(const State *p, double hx, double hy, double prefer) {
    double step = TWO_PI / GLOBAL_SAMPLES, best[3] = {0.0, 0.0, 0.0};
    int j, have = 0;
    {
        double dist2[GLOBAL_SAMPLES];
        for (j = 0; j < GLOBAL_SAMPLES; j++) {
            double f[6];
            frame(p, j * step, f);
            dist2[j] = py_square(f[0] - hx) + py_square(f[1] - hy);
        }
        for (j = 0; j < GLOBAL_SAMPLES; j++) {
            double here = dist2[j], lo, hi, t0, t, key[3], f[6];
            double prev = dist2[j == 0 ? GLOBAL_SAMPLES - 1 : j - 1]; /* d2[j - 1], wrapping */
            if (!(here <= prev && here < dist2[(j + 1) % GLOBAL_SAMPLES])) continue;
            lo = (j - 1) * step;
            hi = (j + 1) * step;
            t0 = j * step;
            t = foot_f(p, hx, hy, lo) <= 0.0 && 0.0 <= foot_f(p, hx, hy, hi)
                    ? foot_bracketed(p, hx, hy, lo, hi, t0) : t0;
            t = py_mod(t, TWO_PI);
            frame(p, t, f);
            key[0] = agv_hypot(f[0] - hx, f[1] - hy);
            key[1] = fabs(agv_remainder(t - prefer, TWO_PI));
            key[2] = t;
            if (!have || before(key, best)) {
                best[0] = key[0];
                best[1] = key[1];
                best[2] = key[2];
                have = 1;
            }
        }
    }
    if (!have) best[2] = py_mod(prefer, TWO_PI); /* every sample equally far */
    return prefer + agv_remainder(best[2] - prefer, TWO_PI); /* unwrap(prefer, best) */
}

/* PathProjection.update: the closest point to (hx, hy); returns its parameter, sets *e to
 * its signed distance */
static double project(State *p, double hx, double hy, double prefer, double *e) {
    double f[6], next;
    if (p->has_tau) {
        double tau = p->tau, d1 = p->d1;
        int it;
        next = tau + (d1 + (d1 - p->d2));
        for (it = 0; it < FOOT_MAX_ITER; it++) {
            double rx, ry, df, step;
            frame(p, next, f);
            rx = f[0] - hx;
            ry = f[1] - hy;
            df = f[2] * f[2] + f[3] * f[3] + f[4] * rx + f[5] * ry;
            if (!(df > 0.0)) break;
            step = (f[2] * rx + f[3] * ry) / df;
            if (step > FOOT_MAX_STEP)
                step = FOOT_MAX_STEP;
            else if (step < -FOOT_MAX_STEP)
                step = -FOOT_MAX_STEP;
            next -= step;
            if (-FOOT_TOL <= step && step <= FOOT_TOL) {
                p->d2 = d1;
                p->d1 = next - tau;
                p->tau = next;
                *e = (f[2] * (f[1] - hy) - f[3] * (f[0] - hx)) / agv_hypot(f[2], f[3]);
                return next;
            }
        }
        prefer = tau;
    }
    next = closest_global(p, hx, hy, prefer);
    p->d1 = p->d2 = 0.0;
    p->tau = next;
    p->has_tau = 1;
    frame(p, next, f);
    *e = signed_distance(f, hx, hy);
    return next;
}

/* arc_length_closed_form: s(t) = integral_0^t V_amp |sin(omega_v tau)| dtau [m], t >= 0 */
static double arc_length(double t, double V_amp, double omega_v) {
    double n = floor(omega_v * t / PI);
    return V_amp / omega_v * (2.0 * n + 1.0 - cos(omega_v * t - n * PI));
}

/* TrajectoryPlanner._publish: the outputs at time t [s] since the start, and the guidance
 * outputs e_gui, s_gui, phi_gui, x_la, y_la of the last reading (and e_along = s - s_gui) */
static void publish(agv_instance *c, double t, const double g[5]) {
    const State *p = (const State *)c->model;
    double *r = c->r;
    double V_amp = r[VR_V_amp], omega_v = r[VR_omega_v];
    double v = V_amp * fabs(sin(omega_v * t)); /* [m/s] v_refd, section 6 */
    double s = arc_length(t, V_amp, omega_v);
    double q[6];
    sample(p, s, v, q);
    r[VR_x_d] = q[0];
    r[VR_y_d] = q[1];
    r[VR_phi_d] = r[VR_phi_d] + agv_remainder(q[2] - r[VR_phi_d], TWO_PI); /* unwrap */
    r[VR_dx_d] = q[3];
    r[VR_dy_d] = q[4];
    r[VR_v_refd] = v;
    r[VR_s] = s;
    r[VR_kappa_d] = q[5];
    r[VR_w_d] = v * q[5];
    r[VR_e_gui] = g[0];
    r[VR_s_gui] = g[1];
    r[VR_phi_gui] = g[2];
    r[VR_x_la] = g[3];
    r[VR_y_la] = g[4];
    r[VR_e_along] = s - g[1]; /* the along-track error: lag behind hd(t) along the path */
}

/* GuidanceSensor.read (agv_laws/guidance.py): the controlled point (22) of the pose inputs [m] */
static void sensed_point(const agv_instance *c, double *hx, double *hy) {
    double phi = c->r[VR_phi_h], a = c->r[VR_a];
    *hx = c->r[VR_x_h] + a * cos(phi);
    *hy = c->r[VR_y_h] + a * sin(phi);
}

/* the curve's constants of State (curve, a, b) from the parameters */
static void curve_constants(const agv_instance *c, State *p) {
    const double *r = c->r;
    int curve = c->i[VR_curve];
    p->curve = curve;
    if (curve == CIRCLE) {
        p->a = p->b = r[VR_a_cir];
    } else if (curve == ELLIPSE) {
        p->a = r[VR_a_eli];
        p->b = r[VR_b_eli];
    } else {
        p->a = sqrt(2.0) * r[VR_a_lem];
        p->b = 0.0; /* unused */
    }
}

static int initialize(agv_instance *c) {
    State *p = (State *)c->model;
    int k;
    double q[6]; /* the parameters' ranges: AGV_CHECKS, checked first */
    curve_constants(c, p);
    for (k = 0; k <= SEGMENTS; k++) p->knots[k] = TWO_PI * k / SEGMENTS;
    p->cum[0] = 0.0;
    for (k = 0; k < SEGMENTS; k++) p->cum[k + 1] = p->cum[k] + length(p, p->knots[k], p->knots[k + 1]);
    p->perimeter = p->cum[SEGMENTS];
    for (k = 0; k < SEGMENTS; k++) segment_inverse(p, k);
    sample(p, 0.0, 0.0, q);
    c->r[VR_phi_d] = q[2];
    for (k = 0; k < SEGMENTS; k++) segment_forward(p, k);
    p->has_tau = 0;
    p->has_pose = 0;
    /* before the first step no pose has been read (trajectory_planner.py): all 0 */
    {
        static const double none[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
        publish(c, 0.0, none);
    }
    return 0;
}

static int step(agv_instance *c, double t, double h) {
    double tt = t + h - c->start_time;
    State *p = (State *)c->model;
    const double *r = c->r;
    if (!p->has_pose || r[VR_x_h] != p->pose[0] || r[VR_y_h] != p->pose[1] || r[VR_phi_h] != p->pose[2]) {
        /* the closest point depends on the pose only */
        double hx, hy, prefer, tau;
        p->has_pose = 1;
        p->pose[0] = r[VR_x_h];
        p->pose[1] = r[VR_y_h];
        p->pose[2] = r[VR_phi_h];
        sensed_point(c, &hx, &hy);
        /* a global search (the first step) prefers the desired point's parameter on ties and laps */
        prefer = p->has_tau ? 0.0 : tau_at(p, arc_length(tt, r[VR_V_amp], r[VR_omega_v]));
        tau = project(p, hx, hy, prefer, &p->e_gui);
        p->s_gui = arc_length_of(p, tau);
        { /* GuidanceSensor.read: the tangent there and the look-ahead point */
            double f[6], q[6];
            frame(p, tau, f);
            p->phi_gui = atan2(f[3], f[2]);
            sample(p, p->s_gui + r[VR_L_ahead], 0.0, q);
            p->x_la = q[0];
            p->y_la = q[1];
        }
    }
    {
        const double g[5] = {p->e_gui, p->s_gui, p->phi_gui, p->x_la, p->y_la};
        publish(c, tt, g);
    }
    return 0;
}

/* a restored state (the parameters' ranges: AGV_CHECKS, checked first): the curve's constants equal to what they give; the
 * tables of initialize finite (knots exactly theirs, cum from 0 increasing to the perimeter,
 * scales > 0); the flags 0 or 1. The search memory (tau, d1, d2, pose, the guidance results)
 * follows the inputs: any double (segment() and arc_length_of() clamp every index). */
static int restored(agv_instance *c) {
    const State *p = (const State *)c->model;
    State ref;
    char b1[AGV_REPR_SIZE], b2[AGV_REPR_SIZE];
    int k, j;
    curve_constants(c, &ref);
    if (p->curve != ref.curve)
        return agv_fail(c, "field curve is %d, the parameter curve is %d", p->curve, ref.curve);
    if (!(p->a == ref.a) || !(p->b == ref.b))
        return agv_fail(c, "fields a, b are %s, %s; the parameters give %s, %s", agv_repr(p->a, b1),
                        agv_repr(p->b, b2), agv_repr(ref.a, b1), agv_repr(ref.b, b2));
    for (k = 0; k <= SEGMENTS; k++) {
        if (!(p->knots[k] == TWO_PI * k / SEGMENTS))
            return agv_fail(c, "field knots[%d] is %s (must be 2 pi %d/%d)", k, agv_repr(p->knots[k], b1), k,
                            SEGMENTS);
        if (!(isfinite(p->cum[k]) && (k == 0 ? p->cum[0] == 0.0 : p->cum[k] > p->cum[k - 1])))
            return agv_fail(c, "field cum[%d] is %s (must be finite, 0 at 0 and increasing)", k,
                            agv_repr(p->cum[k], b1));
    }
    if (!(p->perimeter == p->cum[SEGMENTS]))
        return agv_fail(c, "field perimeter is %s, cum[%d] is %s", agv_repr(p->perimeter, b1), SEGMENTS,
                        agv_repr(p->cum[SEGMENTS], b2));
    for (k = 0; k < SEGMENTS; k++) {
        if (!(isfinite(p->mid[k]) && isfinite(p->scale[k]) && p->scale[k] > 0.0))
            return agv_fail(c, "field mid[%d] or scale[%d] is not finite (scale > 0)", k, k);
        if (!(isfinite(p->fmid[k]) && isfinite(p->fscale[k]) && p->fscale[k] > 0.0))
            return agv_fail(c, "field fmid[%d] or fscale[%d] is not finite (fscale > 0)", k, k);
        for (j = 0; j < NODES; j++)
            if (!(isfinite(p->coeffs[k][j]) && isfinite(p->fcoeffs[k][j])))
                return agv_fail(c, "field coeffs[%d][%d] or fcoeffs[%d][%d] is not finite", k, j, k, j);
    }
    if (p->has_tau != 0 && p->has_tau != 1)
        return agv_fail(c, "field has_tau is %d (must be 0 or 1)", p->has_tau);
    if (p->has_pose != 0 && p->has_pose != 1)
        return agv_fail(c, "field has_pose is %d (must be 0 or 1)", p->has_pose);
    return 0;
}

AGV_MODEL(State, initialize, step, restored)
