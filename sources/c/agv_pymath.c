/* agv_pymath: the laws' own float operations, for bit-identical native FMUs (see agv_pymath.h).
 *
 * tests/native/test_native_math.py compiles this file and compares every function with its Python
 * counterpart (agv_laws.arith.hypot, CPython's math.remainder, ** and repr) on millions of
 * random arguments and on the special values (tolerance 0).
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "agv_pymath.h"

/* The laws' hypot (sources/agv_laws/arith.py, CPython 3.11's math.hypot), operation for
 * operation in the same order; the comments name the Python variables. */
static const double SPLIT = 134217729.0; /* 2^27 + 1: Veltkamp's split into 26-bit halves */

double agv_hypot(double x, double y) {
    double m, scale, a, t, hi, lo, c, s, f1, f2, f3, h;
    int e;
    x = fabs(x);
    y = fabs(y);
    if (isinf(x) || isinf(y)) return INFINITY; /* an infinity wins over a NaN, as in Python */
    if (isnan(x) || isnan(y)) return NAN;
    m = x > y ? x : y;
    if (m == 0.0) return m;
    frexp(m, &e);
    if (e < -1023) { /* m < 2^-1024: 2^-e would overflow; m divides both (one error term) */
        a = x / m;
        a = a * a;
        c = 1.0 + a;
        f1 = (1.0 - c) + a;
        a = y / m;
        a = a * a;
        s = c + a;
        f1 += (c - s) + a;
        return m * sqrt(s - 1.0 + f1);
    }
    scale = ldexp(1.0, -e); /* m*scale in [0.5, 1): exact */
    /* x: hi*hi and 2*hi*lo are exact, added onto 1.0 with their errors in f1, f2 */
    a = x * scale;
    t = a * SPLIT;
    hi = t - (t - a);
    lo = a - hi;
    a = hi * hi;
    c = 1.0 + a;
    f1 = (1.0 - c) + a;
    a = 2.0 * hi * lo;
    s = c + a;
    f2 = (c - s) + a;
    f3 = lo * lo;
    /* y, the same onto the running sum s */
    a = y * scale;
    t = a * SPLIT;
    hi = t - (t - a);
    lo = a - hi;
    a = hi * hi;
    c = s + a;
    f1 += (s - c) + a;
    a = 2.0 * hi * lo;
    s = c + a;
    f2 += (c - s) + a;
    f3 += lo * lo;
    h = sqrt(s - 1.0 + (f1 + f2 + f3));
    /* subtract h*h (split the same way): the residual corrects the root once */
    t = h * SPLIT;
    hi = t - (t - h);
    lo = h - hi;
    a = -hi * hi;
    c = s + a;
    f1 += (s - c) + a;
    a = -2.0 * hi * lo;
    s = c + a;
    f2 += (c - s) + a;
    a = -lo * lo;
    c = s + a;
    f3 += (s - c) + a;
    a = c - 1.0 + (f1 + f2 + f3);
    return (h + a / (2.0 * h)) / scale;
}

double agv_remainder(double x, double y) {
    /* The IEEE 754 remainder x - n*y (n the nearest integer, even on a tie) is exact, so any
     * correct implementation, CPython's and the C library's, returns the same double, the
     * sign of a zero result included (that of x). Python raises ValueError where this
     * returns NaN (y = 0 or x infinite). */
    if (isfinite(x) && isfinite(y)) return y == 0.0 ? NAN : remainder(x, y);
    if (isnan(x)) return x;
    if (isnan(y)) return y;
    if (isinf(x)) return NAN;
    return x; /* finite x, infinite y */
}

/* Through a volatile pointer: GCC rewrites pow(x, 2.0) as x*x, which is the same double only
 * where the C library's pow is correctly rounded. CPython's float ** float calls pow() (for
 * the positive bases used here; it negates pow(-x, y) itself for negative ones). */
#if defined(__GLIBC__) && defined(__x86_64__)
/* glibc 2.29 gave pow a new symbol version (pow@GLIBC_2.29: the same computation without the
 * SVID error-handling wrapper); linking against it makes the FMU refuse to load on any glibc
 * before 2.29 (RHEL 8, Debian 10, the glibc-2.17 systems FMI tools still target). The
 * original pow@GLIBC_2.2.5 exists in every x86_64 glibc and returns the same double for every
 * argument the twins pass it (finite, non-negative bases: no error path is taken), in 2.29+
 * as the new one does, and on an older glibc as that system's CPython, which calls the same
 * pow. tests/native/test_binaries.py checks the versions of every binary and compares this pow with
 * CPython's float ** bitwise. */
__asm__(".symver pow,pow@GLIBC_2.2.5");
/* exp got a new symbol version in the same release, for the same reason: exp@GLIBC_2.2.5 is
 * the same computation behind the old error-handling wrapper, and the Gauss-Markov error's
 * exp(-h_s/tau) (h_s, tau > 0 and finite) takes no error path but underflow to 0, which both
 * versions return alike. tests/native/test_native_math.py compares it with CPython's math.exp. */
__asm__(".symver exp,exp@GLIBC_2.2.5");
#endif
static double (*volatile libm_pow)(double, double) = pow;
static double (*volatile libm_exp)(double) = exp;

double agv_pow(double x, double y) { return libm_pow(x, y); }

double agv_exp(double x) { return libm_exp(x); }

/* The decimal digits (without trailing zeros) and exponent of the shortest string that
 * reads back as x (finite): the correctly rounded string with the fewest digits that
 * round-trips, or one unit of its last digit away from it (at a power of two the
 * round-trip interval below x is half as wide as above, so the nearest p-digit string
 * can miss it while its neighbour above does not). */
static int shortest_digits(double x, char digits[24], int *exp10) {
    char tmp[48];
    int prec, n = 0;
    for (prec = 1; prec <= 17; prec++) {
        const char *p;
        unsigned long long m = 0;
        int e, d;
        snprintf(tmp, sizeof tmp, "%.*e", prec - 1, fabs(x));
        for (p = tmp; *p && *p != 'e'; p++)
            if (*p >= '0' && *p <= '9') m = 10 * m + (unsigned long long)(*p - '0');
        e = atoi(p + 1);
        if (strtod(tmp, NULL) == fabs(x)) {
            snprintf(digits, 24, "%llu", m);
            *exp10 = e;
            break;
        }
        for (d = -1; d <= 1; d += 2) { /* the neighbours m - 1 and m + 1 */
            unsigned long long c = m + (unsigned long long)d;
            snprintf(tmp, sizeof tmp, "%llue%d", c, e - (prec - 1));
            if (strtod(tmp, NULL) == fabs(x)) {
                int len = snprintf(digits, 24, "%llu", c);
                *exp10 = e + (len - prec); /* 99..9 + 1 = 100..0 has one digit more */
                prec = 99;
                break;
            }
        }
        if (prec == 99) break;
    }
    n = (int)strlen(digits);
    while (n > 1 && digits[n - 1] == '0') n--;
    digits[n] = '\0';
    return n;
}

/* repr(x) of a Python float: the shortest digit string that reads back as x, positional
 * for decimal exponents -5 < e < 16 (with ".0" if integral), else d.ddde+XX. */
const char *agv_repr(double x, char buf[AGV_REPR_SIZE]) {
    char digits[24];
    int exp10, n, i;
    char *o = buf;
    if (isnan(x)) return strcpy(buf, "nan");
    if (isinf(x)) return strcpy(buf, x > 0 ? "inf" : "-inf");
    n = shortest_digits(x, digits, &exp10);
    if (signbit(x)) *o++ = '-';
    if (exp10 < -4 || exp10 >= 16) {
        *o++ = digits[0];
        if (n > 1) {
            *o++ = '.';
            for (i = 1; i < n; i++) *o++ = digits[i];
        }
        *o++ = 'e';
        *o++ = exp10 < 0 ? '-' : '+';
        exp10 = exp10 < 0 ? -exp10 : exp10; /* at most 324 */
        if (exp10 >= 100) *o++ = (char)('0' + exp10 / 100);
        *o++ = (char)('0' + exp10 / 10 % 10);
        *o++ = (char)('0' + exp10 % 10);
    } else if (exp10 < 0) {
        *o++ = '0';
        *o++ = '.';
        for (i = 0; i < -exp10 - 1; i++) *o++ = '0';
        for (i = 0; i < n; i++) *o++ = digits[i];
    } else {
        for (i = 0; i <= exp10; i++) *o++ = i < n ? digits[i] : '0';
        *o++ = '.';
        if (n > exp10 + 1)
            for (i = exp10 + 1; i < n; i++) *o++ = digits[i];
        else
            *o++ = '0';
    }
    *o = '\0';
    return buf;
}

double agv_limit(double x) {
    if (x >= DBL_MAX) return INFINITY;
    if (x <= -DBL_MAX) return -INFINITY;
    return x;
}
