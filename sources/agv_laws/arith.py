"""The laws' own arithmetic where CPython's rounding depends on its version.

Every other operation of the laws is an IEEE 754 operation (``+ - * /``, ``math.sqrt``)
or a call of the C library (``math.sin``, ``cos``, ``tanh``, ``atan2``, ``pow`` for
``**``) that CPython 3.11, 3.12 and 3.13 make the same way. Two are not:

- ``sum()`` of floats adds left to right in CPython 3.11 and with a compensation term
  (Neumaier) from 3.12 on: :func:`sum_lr` is the left-to-right sum, written out;
- ``math.hypot`` changed in 3.12 (exact squares by ``fma`` and a different accumulation
  of the rounding errors, and another route below 2**-1022): the results differ in the
  last bit near a rounding midpoint, e.g. ``hypot(0x1.46d415caff93ap-1,
  0x1.90972cf7c3dc1p-23)``. :func:`hypot_311` is CPython 3.11's algorithm, written out;
  :data:`hypot` is the one the laws call: ``math.hypot`` itself under CPython 3.11 (the
  same algorithm in C, ten times faster), :func:`hypot_311` under every other version.

Both are what CPython 3.11 computes, bit for bit, so the results of 3.11 stay what they
were; the native twins compute the same (``sources/c/agv_pymath.c``). docs/interop.md
("Numbers") says why each remaining operation is version-independent.
"""

import math
import sys

_SPLIT = 134217729.0  # 2**27 + 1: Veltkamp's split of a double into two 26-bit halves
_INF = math.inf
_frexp, _ldexp, _sqrt = math.frexp, math.ldexp, math.sqrt


def sum_lr(values):
    """Sum of the floats ``values`` added left to right from 0.0 (CPython 3.11's ``sum()``
    of floats; an empty sum is 0.0)."""
    total = 0.0
    for v in values:
        total += v
    return total


def hypot_311(x, y):
    """sqrt(x*x + y*y) without overflow or underflow, as CPython 3.11's ``math.hypot``.

    Both magnitudes are scaled by the power of two that brings the larger into [0.5, 1)
    (exact), each is split in halves hi + lo (Veltkamp) whose products hi*hi and 2*hi*lo
    are exact; these are added onto 1.0 with their rounding errors kept in ``f1`` and
    ``f2`` (lo*lo, tiny, goes into ``f3``), the square root of the sum is taken and
    corrected once by the residual of its own square (computed the same way). Below
    2**-1024 the larger magnitude divides both instead (one error term).
    """
    x = abs(x)
    y = abs(y)
    if x == _INF or y == _INF:
        return _INF  # an infinity wins over a NaN
    if x != x or y != y:
        return math.nan
    m = x if x > y else y
    if m == 0.0:
        return m
    e = _frexp(m)[1]
    if e < -1023:  # 2**-e would overflow
        a = x / m
        a = a * a
        c = 1.0 + a
        f1 = (1.0 - c) + a
        a = y / m
        a = a * a
        s = c + a
        f1 += (c - s) + a
        return m * _sqrt(s - 1.0 + f1)
    scale = _ldexp(1.0, -e)
    a = x * scale
    t = a * _SPLIT
    hi = t - (t - a)
    lo = a - hi
    a = hi * hi
    c = 1.0 + a
    f1 = (1.0 - c) + a
    a = 2.0 * hi * lo
    s = c + a
    f2 = (c - s) + a
    f3 = lo * lo
    a = y * scale
    t = a * _SPLIT
    hi = t - (t - a)
    lo = a - hi
    a = hi * hi
    c = s + a
    f1 += (s - c) + a
    a = 2.0 * hi * lo
    s = c + a
    f2 += (c - s) + a
    f3 += lo * lo
    h = _sqrt(s - 1.0 + (f1 + f2 + f3))
    t = h * _SPLIT
    hi = t - (t - h)
    lo = h - hi
    a = -hi * hi
    c = s + a
    f1 += (s - c) + a
    a = -2.0 * hi * lo
    s = c + a
    f2 += (c - s) + a
    a = -lo * lo
    c = s + a
    f3 += (s - c) + a
    a = c - 1.0 + (f1 + f2 + f3)
    return (h + a / (2.0 * h)) / scale


# CPython 3.11 computes math.hypot with exactly these operations (Modules/mathmodule.c,
# vector_norm; x86-64 builds have no fused multiply-add to contract them into), so there the
# C function gives the same doubles, about ten times faster: tests/native/test_native_math.py
# compares the two on every run under 3.11 (random and near-midpoint pairs, subnormals).
hypot = math.hypot if sys.version_info[:2] == (3, 11) else hypot_311
