/* agv_pymath: the few operations where the laws do not simply call the C library, written
 * so that the native FMUs compute the same doubles as the Python FMUs (agv_laws) do.
 *
 *   agv_hypot(x, y)      agv_laws.arith.hypot(x, y): the laws' own hypot (CPython 3.11's
 *                        algorithm, written out; not libm's hypot(), not CPython 3.12's)
 *   agv_remainder(x, y)  math.remainder(x, y): the IEEE 754 remainder (exact, so libm's
 *                        remainder() gives the same double; the special cases are Python's)
 *   agv_pow(x, y)        x ** y: libm's pow(), called so that the compiler cannot replace
 *                        pow(x, 2.0) by x*x (the same double only if pow is correctly rounded)
 *   agv_exp(x)           math.exp(x): libm's exp() under its oldest symbol version
 *   agv_repr(x, buf)     repr(x) of a float, for error messages identical to the Python FMUs'
 *   agv_limit(x)         params.as_limit(x): a limit of +-DBL_MAX (the "no limit" start value,
 *                        params.NO_LIMIT) or beyond as +-inf, any other as it is
 *
 * math.sin, cos, tanh, atan2, floor, ceil, sqrt are libm calls in CPython too; the native
 * FMUs call the same functions, so on the same C library they give the same doubles.
 */
#ifndef AGV_PYMATH_H
#define AGV_PYMATH_H

#define AGV_REPR_SIZE 32

double agv_hypot(double x, double y);
double agv_remainder(double x, double y);
double agv_pow(double x, double y);
double agv_exp(double x);
const char *agv_repr(double x, char buf[AGV_REPR_SIZE]);
double agv_limit(double x);

#endif
