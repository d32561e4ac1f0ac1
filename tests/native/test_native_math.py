"""sources/c/agv_pymath.c computes the laws' hypot (agv_laws.arith), math.remainder and
repr(float) exactly (tolerance 0): the native FMUs' bit-identity with the Python FMUs and
their error messages rest on it. The file is compiled here with the native FMUs' flags and
called through ctypes on the same arguments as Python."""

import ctypes
import math
import random
import struct
import subprocess
import sys
from fractions import Fraction

import pytest

from agv_laws.arith import hypot as law_hypot
from agv_laws.arith import hypot_311
from agv_laws.arith import sum_lr
from orchestrator.building import build_c

D = ctypes.c_double


@pytest.fixture(scope="module")
def pymath(tmp_path_factory):
    try:
        cc = build_c.compiler()
    except Exception as exc:  # an optional tool: the C compiler
        pytest.skip(f"no C compiler: {exc}")
    so = tmp_path_factory.mktemp("pymath") / "agv_pymath.so"
    subprocess.run([cc, *build_c.CFLAGS, "-fvisibility=default", str(build_c.C_SOURCES / "agv_pymath.c"),
                    "-o", str(so), "-lm"], check=True, capture_output=True)
    lib = ctypes.CDLL(str(so))
    for name in ("agv_hypot", "agv_remainder", "agv_pow"):
        getattr(lib, name).restype = D
        getattr(lib, name).argtypes = [D, D]
    lib.agv_exp.restype = D
    lib.agv_exp.argtypes = [D]
    lib.agv_repr.restype = ctypes.c_char_p
    lib.agv_repr.argtypes = [D, ctypes.c_char_p]
    return lib


def _bits(x):
    return struct.pack("<d", x)


def _random_doubles(rng, n):
    """Doubles with random bit patterns (every exponent, subnormals, both signs), no NaN."""
    out = []
    while len(out) < n:
        x = struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0]
        if not math.isnan(x):
            out.append(x)
    return out


SPECIAL = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-310, 1.0, -1.0, 3.0, 4.0,
           1e300, 1.7976931348623157e308, math.inf, -math.inf, math.nan]


def _near_midpoints(rng, n):
    """Pairs (a, b), b << a, whose exact hypot lies within a few ulps(b) of a midpoint between
    two doubles: where hypot algorithms that are correct to within an ulp may part (as
    CPython 3.11's and 3.12's do, on about one pair in five million of these)."""
    out = []
    for _ in range(n):
        a = 0.5 + 0.5 * rng.random()
        ulp = math.nextafter(a, 2.0) - a
        m = Fraction(a) + (rng.randrange(2_000_000) + Fraction(1, 2)) * Fraction(ulp)
        b = math.sqrt(float(m * m - Fraction(a) ** 2))
        for _ in range(rng.randrange(4)):
            b = math.nextafter(b, 1.0)
        out.append((a, b))
    return out


# Pairs where CPython 3.11's math.hypot (bits on the left, the laws' hypot) and 3.12's and
# 3.13's (on the right) give different doubles, found by the search in _near_midpoints and
# checked with CPython 3.11.7, 3.12.1 and 3.13.0: the laws' hypot must keep the left ones.
X = float.fromhex
VERSIONS_PART = [
    ((X("0x1.46d415caff93ap-1"), X("0x1.90972cf7c3dc1p-23")),
     X("0x1.46d415caffa30p-1"), X("0x1.46d415caffa2fp-1")),
    ((X("0x1.bb9338fad215dp-1"), X("0x1.50fac451d3b36p-27")),
     X("0x1.bb9338fad215ep-1"), X("0x1.bb9338fad215dp-1")),
    # below 2**-1022 3.12 rescales by 2**1022 first, 3.11 divides by the larger magnitude
    ((-8.2e-311, -4.55e-316), X("0x0.00f184961b37ep-1022"), X("0x0.00f184961b37fp-1022")),
]


@pytest.mark.slow
def test_hypot_is_the_laws(pymath):
    """The C twin's hypot is the laws' hypot bit for bit, on random bit patterns, the
    ranges the FMUs use, subnormals, special values and near-midpoint pairs."""
    rng = random.Random(11)
    pairs = [(a, b) for a in SPECIAL for b in SPECIAL]
    pairs += list(zip(_random_doubles(rng, 100_000), _random_doubles(rng, 100_000)))
    # the ranges the FMUs use: tracking errors, curve derivatives, the plant's hitch
    pairs += [(rng.uniform(-5, 5), rng.uniform(-5, 5)) for _ in range(300_000)]
    pairs += [(rng.uniform(-1e-3, 1e-3), rng.uniform(-2, 2)) for _ in range(100_000)]
    pairs += [(rng.uniform(-1, 1) * 1e-310, rng.uniform(-1, 1) * 1e-315) for _ in range(10_000)]
    pairs += _near_midpoints(rng, 20_000) + [p for p, _, _ in VERSIONS_PART]
    bad = [(a, b) for a, b in pairs if _bits(pymath.agv_hypot(a, b)) != _bits(hypot_311(a, b))]
    assert bad == [], f"{len(bad)} differ, e.g. hypot{bad[0]!r}"
    # the laws call hypot_311 itself, or under CPython 3.11 math.hypot, the same algorithm
    bad = [(a, b) for a, b in pairs if _bits(law_hypot(a, b)) != _bits(hypot_311(a, b))]
    assert bad == [], f"{len(bad)} differ from {law_hypot!r}, e.g. hypot{bad[0]!r}"
    assert (law_hypot is math.hypot) == (sys.version_info[:2] == (3, 11))
    # and it is not libm's hypot (which differs from the laws' in the last bit sometimes):
    # the comparison above could tell them apart
    libm = ctypes.CDLL("libm.so.6").hypot
    libm.restype, libm.argtypes = D, [D, D]
    assert any(libm(a, b) != hypot_311(a, b) for a, b in pairs[225:])


def test_hypot_keeps_cpython_311s_doubles_where_the_versions_part():
    for (a, b), v311, v312 in VERSIONS_PART:
        assert v311 != v312
        assert _bits(law_hypot(a, b)) == _bits(v311) == _bits(hypot_311(-b, -a))
        if sys.version_info >= (3, 12):  # this interpreter's own hypot is the other one
            assert _bits(math.hypot(a, b)) == _bits(v312)


def test_hypot_is_within_an_ulp_of_the_exact_value():
    """An independent route: the exact sqrt(a^2 + b^2) by rational arithmetic. The written-out
    hypot is the nearest double or its neighbour (bound: one ulp, what CPython promises
    for the algorithm; it is the nearest on nearly every pair)."""
    rng = random.Random(15)
    pairs = [(rng.uniform(-5, 5), rng.uniform(-5, 5)) for _ in range(5_000)]
    pairs += _near_midpoints(rng, 5_000) + [p for p, _, _ in VERSIONS_PART[:2]]
    nearest = 0
    for a, b in pairs:
        h = hypot_311(a, b)
        exact2 = Fraction(a) ** 2 + Fraction(b) ** 2
        lo, hi = math.nextafter(h, 0.0), math.nextafter(h, math.inf)
        assert Fraction(lo) ** 2 < exact2 < Fraction(hi) ** 2, (a, b)
        mid_lo, mid_hi = (Fraction(lo) + Fraction(h)) / 2, (Fraction(h) + Fraction(hi)) / 2
        nearest += mid_lo ** 2 <= exact2 <= mid_hi ** 2
    assert nearest >= 0.999 * len(pairs)
    # the special cases: an infinity wins over a NaN, zeros, no overflow, no underflow
    assert hypot_311(math.inf, math.nan) == hypot_311(math.nan, -math.inf) == math.inf
    assert math.isnan(hypot_311(math.nan, 1.0)) and hypot_311(-0.0, 0.0) == 0.0
    assert hypot_311(3e300, 4e300) == 5e300 and hypot_311(3e-320, 4e-320) == 5e-320


def test_sum_lr_adds_left_to_right():
    # 1e16 + 1.0 rounds back to 1e16 (ties to even), so left to right the 1.0 is lost;
    # a compensated sum (CPython 3.12's sum()) or math.fsum keeps it
    assert sum_lr([1e16, 1.0, -1e16]) == 0.0 and math.fsum([1e16, 1.0, -1e16]) == 1.0
    assert sum_lr([-1e16, 1e16, 1.0]) == 1.0 and sum_lr([]) == 0.0 and sum_lr(iter([0.5])) == 0.5
    rng = random.Random(16)
    for _ in range(1000):
        xs = [rng.uniform(-1, 1) * 10.0 ** rng.randrange(-8, 8) for _ in range(rng.randrange(1, 12))]
        acc = 0.0
        for x in xs:
            acc = acc + x
        assert _bits(sum_lr(xs)) == _bits(acc)


@pytest.mark.subprocess
def test_remainder_is_pythons(pymath):
    rng = random.Random(12)
    cases = [(rng.uniform(-1e3, 1e3), 2.0 * math.pi) for _ in range(200_000)]
    cases += [(rng.uniform(-10, 10), rng.uniform(-3, 3)) for _ in range(100_000)]
    # exact ties x = (k + 1/2) y: the even multiple is taken, zero results keep x's sign
    cases += [((k + 0.5) * y, y) for k in range(-200, 200) for y in (0.5, 2.0, -0.25, 3.0)]
    cases += [(k * y, y) for k in (-3, -1, 0, 1, 4) for y in (0.5, -2.0)] + [(-0.0, 1.0)]
    cases += [(x, math.inf) for x in (0.0, -2.5, 1e300)]
    bad = [(x, y) for x, y in cases if _bits(pymath.agv_remainder(x, y)) != _bits(math.remainder(x, y))]
    assert bad == [], f"{len(bad)} differ, e.g. remainder{bad[0]!r}"
    # where Python raises ValueError (domain error) the C function returns NaN
    assert math.isnan(pymath.agv_remainder(1.0, 0.0)) and math.isnan(pymath.agv_remainder(math.inf, 1.0))


@pytest.mark.subprocess
def test_pow_is_pythons_power_on_positive_bases(pymath):
    rng = random.Random(13)
    xs = [1.0 + rng.random() for _ in range(200_000)] + [rng.uniform(0, 1e6) for _ in range(50_000)]
    bad = [x for x in xs if _bits(pymath.agv_pow(x, 2.0)) != _bits(x ** 2)]
    bad += [x for x in xs[:50_000] if _bits(pymath.agv_pow(x, 0.37)) != _bits(x ** 0.37)]
    assert bad == []


@pytest.mark.subprocess
def test_exp_is_pythons_on_what_the_sensor_passes(pymath):
    """exp(-h_s/tau) of the Gauss-Markov error (agv_laws.sensor): negative arguments, down to
    the underflow to 0; the C twin's exp (oldest symbol version) is CPython's bitwise."""
    rng = random.Random(29)
    xs = [-rng.uniform(0, 1) for _ in range(100_000)] + [-10 ** rng.uniform(-12, 3) for _ in range(50_000)]
    xs += [-745.2, -746.0, -1e300, -0.0]
    bad = [x for x in xs if _bits(pymath.agv_exp(x)) != _bits(math.exp(x))]
    assert bad == [], f"{len(bad)} differ, e.g. exp({bad[0]!r})"


@pytest.mark.slow
def test_repr_is_pythons(pymath):
    rng = random.Random(14)
    values = SPECIAL + _random_doubles(rng, 200_000) + [rng.uniform(-1e3, 1e3) for _ in range(50_000)]
    values += [2.0 ** k for k in range(-1074, 1024)] + [float(k) for k in range(-300, 300)]
    values += [1e15, 1e16, 9999999999999998.0, 1e-4, 1e-5, 0.1, 0.30000000000000004, 123.456]
    buf = ctypes.create_string_buffer(32)
    bad = [x for x in values if pymath.agv_repr(x, buf).decode() != repr(x)]
    assert bad == [], f"{len(bad)} differ, e.g. {bad[0]!r} -> {pymath.agv_repr(bad[0], buf)!r}"

