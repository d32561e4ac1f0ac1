/* PoseSensorC: the measured pose, additive Gaussian noise sampled and held, the native twin
 * of PoseSensor.fmu (sources/pose_sensor.py): the same interface (fmu_vars.h is generated
 * from that FMU's model description) and the same arithmetic as agv_laws.sensor and
 * agv_laws.noise, operation for operation:
 *
 *     uniform(seed, n) = ((mix(seed + (n+1) GAMMA) >> 11) + 0.5) 2^-53      SplitMix64
 *     normals(seed, k): Marsaglia's polar method on uniforms k*64 ... k*64+63, ln written
 *                       out (frexp, atanh series): no libm function whose last bit may vary
 *     every N-th step (T_s = N h; 0 = every step): (x, y, phi) + sigma * normals, else hold
 *     plus the Gauss-Markov errors e = a e + sigma_gm sqrt(1 - a^2) n, a = exp(-h_s/tau), on
 *     the normals of stream seed + GM_STREAM (agv_laws.sensor.PoseSensor.correlated)
 */
#include <limits.h>
#include <math.h>
#include <stdint.h>

#include "fmu_vars.h"
#include "agv_fmu.h"
#include "agv_pymath.h"

#define GAMMA UINT64_C(0x9E3779B97F4A7C15)
#define MIX1 UINT64_C(0xBF58476D1CE4E5B9)
#define MIX2 UINT64_C(0x94D049BB133111EB)
#define TWO_M53 1.1102230246251565e-16 /* 2^-53 */
#define LN2 0.6931471805599453
#define SQRT_HALF 0.7071067811865476
#define DRAWS_PER_SAMPLE 64
#define PERIOD_TOL 1e-9
#define GM_STREAM UINT64_C(4294967296) /* 2^32: agv_laws.sensor.GM_STREAM */

typedef struct {
    long long n;     /* communication steps done */
    long long every; /* N; 0 until the first step */
    double held[3];  /* the last sample */
    double gm[3];    /* the Gauss-Markov errors of x, y, phi at the last sample */
} State;

static uint64_t mix(uint64_t z) {
    z = (z ^ (z >> 30)) * MIX1;
    z = (z ^ (z >> 27)) * MIX2;
    return z ^ (z >> 31);
}

static double uniform(uint64_t seed, uint64_t n) {
    return ((double)(mix(seed + (n + 1) * GAMMA) >> 11) + 0.5) * TWO_M53;
}

static double series_term(int k) { return 1.0 / (double)(2 * k + 1); }

static double agv_log(double s) {
    int e, k;
    double m = frexp(s, &e), z, z2, acc;
    if (m < SQRT_HALF) {
        m = m * 2.0;
        e = e - 1;
    }
    z = (m - 1.0) / (m + 1.0);
    z2 = z * z;
    acc = series_term(11);
    for (k = 10; k >= 0; k--)
        acc = series_term(k) + z2 * acc;
    return 2.0 * z * acc + (double)e * LN2;
}

/* the three normals of sample k; -1 if fewer than two pairs were accepted */
static int normals(uint64_t seed, long long k, double out[3]) {
    uint64_t n = (uint64_t)k * DRAWS_PER_SAMPLE, end = n + DRAWS_PER_SAMPLE;
    int accepted = 0;
    while (n < end) {
        double v1 = 2.0 * uniform(seed, n) - 1.0;
        double v2 = 2.0 * uniform(seed, n + 1) - 1.0;
        double s = v1 * v1 + v2 * v2;
        n += 2;
        if (0.0 < s && s < 1.0) {
            double f = sqrt(-2.0 * agv_log(s) / s);
            if (accepted) {
                out[2] = v1 * f;
                return 0;
            }
            out[0] = v1 * f;
            out[1] = v2 * f;
            accepted = 1;
        }
    }
    return -1;
}

static int initialize(agv_instance *c) {
    State *st = (State *)c->model; /* the parameters' ranges: AGV_CHECKS, checked first */
    st->n = 0;
    st->every = 0;
    st->gm[0] = st->gm[1] = st->gm[2] = 0.0;
    return 0;
}

/* PoseSensor.correlated: the Gauss-Markov errors advanced to sample k (period h_s) */
static int correlated(agv_instance *c, long long k, double h_s) {
    State *st = (State *)c->model;
    const double *r = c->r;
    double z[3];
    if (normals((uint64_t)c->i[VR_seed] + GM_STREAM, k, z))
        return agv_fail(c, "sample %lld of seed %d: fewer than two accepted pairs in %d "
                        "(probability below 1e-18)", k, c->i[VR_seed], DRAWS_PER_SAMPLE / 2);
    if (r[VR_sigma_gm_xy] != 0.0) {
        if (k == 0) {
            st->gm[0] = r[VR_sigma_gm_xy] * z[0];
            st->gm[1] = r[VR_sigma_gm_xy] * z[1];
        } else {
            const double a = agv_exp(-h_s / r[VR_tau_xy]);
            const double b = r[VR_sigma_gm_xy] * sqrt(1.0 - a * a);
            st->gm[0] = a * st->gm[0] + b * z[0];
            st->gm[1] = a * st->gm[1] + b * z[1];
        }
    }
    if (r[VR_sigma_gm_phi] != 0.0) {
        if (k == 0) {
            st->gm[2] = r[VR_sigma_gm_phi] * z[2];
        } else {
            const double a = agv_exp(-h_s / r[VR_tau_phi]);
            st->gm[2] = a * st->gm[2] + r[VR_sigma_gm_phi] * sqrt(1.0 - a * a) * z[2];
        }
    }
    return 0;
}

static int measure(agv_instance *c, long long k, double pose[3]) {
    double *r = c->r, z[3];
    if (r[VR_sigma_xy] == 0.0 && r[VR_sigma_phi] == 0.0)
        return 0;
    if (normals((uint64_t)c->i[VR_seed], k, z))
        return agv_fail(c, "sample %lld of seed %d: fewer than two accepted pairs in %d "
                        "(probability below 1e-18)", k, c->i[VR_seed], DRAWS_PER_SAMPLE / 2);
    if (r[VR_sigma_xy] != 0.0) {
        pose[0] = pose[0] + r[VR_sigma_xy] * z[0];
        pose[1] = pose[1] + r[VR_sigma_xy] * z[1];
    }
    if (r[VR_sigma_phi] != 0.0)
        pose[2] = pose[2] + r[VR_sigma_phi] * z[2];
    return 0;
}

static int step(agv_instance *c, double t, double h) {
    State *st = (State *)c->model;
    double *r = c->r;
    (void)t;
    if (st->every == 0) {
        double T_s = r[VR_T_s];
        if (T_s == 0.0) {
            st->every = 1;
        } else {
            double n = nearbyint(T_s / h); /* Python's round(): half to even */
            char b1[AGV_REPR_SIZE], b2[AGV_REPR_SIZE];
            if (n < 1.0 || fabs(n * h - T_s) > PERIOD_TOL * T_s)
                return agv_fail(c, "T_s = %s s must be a whole multiple (>= 1) of the "
                                "communication step %s s (or 0: every step)",
                                agv_repr(T_s, b1), agv_repr(h, b2));
            st->every = (long long)n;
        }
    }
    if (st->n % st->every == 0) {
        double pose[3];
        pose[0] = r[VR_x];
        pose[1] = r[VR_y];
        pose[2] = r[VR_phi];
        if (measure(c, st->n / st->every, pose))
            return -1;
        if (r[VR_sigma_gm_xy] != 0.0 || r[VR_sigma_gm_phi] != 0.0) {
            if (correlated(c, st->n / st->every, r[VR_T_s] != 0.0 ? r[VR_T_s] : h))
                return -1;
            if (r[VR_sigma_gm_xy] != 0.0) {
                pose[0] = pose[0] + st->gm[0];
                pose[1] = pose[1] + st->gm[1];
            }
            if (r[VR_sigma_gm_phi] != 0.0)
                pose[2] = pose[2] + st->gm[2];
        }
        st->held[0] = pose[0];
        st->held[1] = pose[1];
        st->held[2] = pose[2];
    }
    st->n += 1;
    r[VR_x_m] = st->held[0];
    r[VR_y_m] = st->held[1];
    r[VR_phi_m] = st->held[2];
    return 0;
}

/* a restored state (the parameters' ranges: AGV_CHECKS, checked first): n (steps done) in 0 .. LLONG_MAX - 1 and every (N) >= 1,
 * or both 0 before the first step (n % every, n / every, n + 1 must be defined); the held
 * sample follows the inputs (any double) */
static int restored(agv_instance *c) {
    const State *st = (const State *)c->model;
    if (st->n < 0 || st->n == LLONG_MAX)
        return agv_fail(c, "field n (steps done) is %lld (must be 0 to %lld)", st->n, LLONG_MAX - 1);
    if (st->every < 0 || (st->every == 0 && st->n != 0))
        return agv_fail(c, "field every (the sampling period in steps) is %lld with n = %lld (must be "
                           ">= 1, or 0 before the first step)", st->every, st->n);
    return 0;
}

AGV_MODEL(State, initialize, step, restored)
