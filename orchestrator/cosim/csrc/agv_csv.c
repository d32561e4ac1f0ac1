/* The rows of timeseries.csv as text (orchestrator/outputs/results.py write_csv): every number as
 * Python's '%.10g' % x writes it, byte for byte, about 10 x faster than formatting in Python.
 *
 * '%.10g' is the correctly rounded 10-significant-digit decimal (ties to even), in
 * positional notation for decimal exponents -4 <= e < 10, else d.ddde+XX, trailing zeros
 * removed; Python writes every NaN as "nan". The fast path scales |x| by an exact power
 * of ten (10^k, |k| <= 27, held exactly as a sum of two doubles) in double-double
 * arithmetic and rounds to an integer of 10 digits; when the scaled value is within 1e-12
 * of a half (an exact tie above all), or |x| is outside 1e-18 .. 1e36, it asks snprintf,
 * which is exact.
 * tests/outputs/test_results_csv.py compares the output with Python's on millions of values.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#define DIGITS 10
#define MAXK 27 /* 10^k, k <= 27, is exact in double-double: 5^27 < 2^63 */

/* a*b = *p + *e exactly (Dekker's product, Veltkamp's split; |a|, |b| < 2^995) */
static void two_prod(double a, double b, double *p, double *e)
{
    double t = a * 134217729.0, ah = t - (t - a), al = a - ah;
    double u = b * 134217729.0, bh = u - (u - b), bl = b - bh;
    *p = a * b;
    *e = ((ah * bh - *p) + ah * bl + al * bh) + al * bl;
}

static double P_hi[MAXK + 1], P_lo[MAXK + 1]; /* 10^k = P_hi + P_lo exactly */

static void init_powers(void)
{
    P_hi[0] = 1.0;
    P_lo[0] = 0.0;
    for (int k = 1; k <= MAXK; k++) { /* (hi + lo) * 10, renormalised: exact */
        double p, e, s;
        two_prod(P_hi[k - 1], 10.0, &p, &e);
        e += P_lo[k - 1] * 10.0;
        s = p + e;
        P_lo[k] = e - (s - p);
        P_hi[k] = s;
    }
}

/* Write x as '%.10g' at out (room for 32 bytes); return the length. */
static int g10(double x, char *out)
{
    static int ready = 0;
    char digits[DIGITS + 1];
    unsigned long long d;
    double yh, yl, r, frac;
    int e, n, i, len = 0;
    double ax = fabs(x);
    if (!ready) {
        init_powers();
        ready = 1;
    }
    if (isnan(x)) return (int)(strcpy(out, "nan"), 3);
    if (isinf(x)) return (int)(strcpy(out, x > 0 ? "inf" : "-inf"), x > 0 ? 3 : 4);
    if (ax == 0.0) return (int)(strcpy(out, signbit(x) ? "-0" : "0"), signbit(x) ? 2 : 1);
    if (!(ax >= 1e-18 && ax < 1e36))
        return snprintf(out, 32, "%.10g", x);
    { /* the binary exponent b (2^b <= ax < 2^(b+1), ax normal here); the decimal one is
       * about b*log10(2) = b*78913/2^18 (rounded towards minus infinity by the shift) */
        unsigned long long bits;
        memcpy(&bits, &ax, sizeof bits);
        e = (int)((long)((bits >> 52) & 0x7ff) - 1023);
        e = (int)(((long)e * 78913L) >> 18);
    }
    for (;;) { /* y = yh + yl = |x| * 10^(9 - e) to ~2^-100 relative, in [1e9, 1e10) */
        int k = DIGITS - 1 - e;
        if (k > MAXK || k < -MAXK) return snprintf(out, 32, "%.10g", x); /* no exact 10^k */
        if (k >= 0) {
            two_prod(ax, P_hi[k], &yh, &yl);
            yl += ax * P_lo[k];
        } else { /* |x| / 10^-k: quotient, exact residual, correction */
            double t, te;
            yh = ax / P_hi[-k];
            two_prod(yh, P_hi[-k], &t, &te);
            yl = (((ax - t) - te) - yh * P_lo[-k]) / P_hi[-k];
        }
        if (yh + yl < 1e9) {
            e--;
        } else if (yh + yl >= 1e10) {
            e++;
        } else {
            break;
        }
    }
    r = (double)(unsigned long long)yh; /* floor: 1e9 <= yh < 1e10 (up to rounding) */
    frac = (yh - r) + yl; /* yh - r is exact */
    if (frac < 0.0) {
        r -= 1.0;
        frac += 1.0;
    } else if (frac >= 1.0) {
        r += 1.0;
        frac -= 1.0;
    }
    /* y is known to ~1e-19 (its error bound 1e10 * 2^-98 is far smaller): only a value this
     * close to a half, an exact tie above all, is left to the exact route */
    if (fabs(frac - 0.5) <= 1e-12) return snprintf(out, 32, "%.10g", x);
    d = (unsigned long long)r + (frac > 0.5);
    if (d == 10000000000ULL) { /* rounded up to the next power of ten */
        d = 1000000000ULL;
        e++;
    }
    {
        unsigned hi = (unsigned)(d / 100000), lo = (unsigned)(d % 100000); /* two 5-digit halves */
        for (i = 4; i >= 0; i--) {
            digits[5 + i] = (char)('0' + lo % 10);
            lo /= 10;
            digits[i] = (char)('0' + hi % 10);
            hi /= 10;
        }
    }
    n = DIGITS;
    while (n > 1 && digits[n - 1] == '0') n--;
    if (x < 0) out[len++] = '-';
    if (e < -4 || e >= DIGITS) {
        out[len++] = digits[0];
        if (n > 1) {
            out[len++] = '.';
            for (i = 1; i < n; i++) out[len++] = digits[i];
        }
        out[len++] = 'e';
        out[len++] = e < 0 ? '-' : '+';
        e = e < 0 ? -e : e;
        if (e >= 100) out[len++] = (char)('0' + e / 100);
        out[len++] = (char)('0' + e / 10 % 10);
        out[len++] = (char)('0' + e % 10);
    } else if (e < 0) {
        out[len++] = '0';
        out[len++] = '.';
        for (i = 0; i < -e - 1; i++) out[len++] = '0';
        for (i = 0; i < n; i++) out[len++] = digits[i];
    } else {
        for (i = 0; i <= e; i++) out[len++] = digits[i];
        if (n > e + 1) {
            out[len++] = '.';
            for (i = e + 1; i < n; i++) out[len++] = digits[i];
        }
    }
    out[len] = '\0';
    return len;
}

/* ``rows`` x ``cols`` doubles (row-major) as CSV lines into ``out`` (``cap`` bytes): values
 * joined by ',', each row ended by '\n'. Returns the bytes written, or -1 if ``cap`` is too
 * small (at most 25 bytes per value are needed). */
long agv_csv_g10(const double *data, long rows, long cols, char *out, long cap)
{
    long pos = 0;
    for (long i = 0; i < rows; i++) {
        for (long j = 0; j < cols; j++) {
            if (cap - pos < 34) return -1;
            pos += g10(data[i * cols + j], out + pos);
            out[pos++] = j + 1 < cols ? ',' : '\n';
        }
    }
    return pos;
}
