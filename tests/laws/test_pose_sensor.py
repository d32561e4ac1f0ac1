"""The pose sensor's laws (agv_laws.noise, agv_laws.sensor): the random stream is the published
SplitMix64, its ln is the true one to 2 ulp, its normals have the moments of N(0, 1), and the
sensor samples, holds and passes through as documented. The twins' bitwise equality is in
tests/native/test_native.py (test_pose_sensor_computes_the_same_doubles)."""

import math
import random
import re
import statistics

import pytest

import pose_sensor
from agv_laws import noise
from agv_laws.interface import check_parameters
from agv_laws.sensor import PoseSensor, SensorParams, steps_per_sample
from orchestrator.building import build_c


def test_splitmix64_is_the_published_generator():
    """The first outputs of SplitMix64 seeded with 0 (the reference implementation's
    well-known values), and the C twin's constants are the Python ones."""
    assert noise.mix((0 + 1 * noise.GAMMA) & noise.M64) == 0xE220A8397B1DCDAF
    assert noise.mix((0 + 2 * noise.GAMMA) & noise.M64) == 0x6E789E6AA1B965F4
    c = (build_c.C_SOURCES / "PoseSensorC.c").read_text()
    for name in ("GAMMA", "MIX1", "MIX2"):
        m = re.search(rf"#define {name} UINT64_C\((0x[0-9A-F]+)\)", c)
        assert m and int(m.group(1), 16) == getattr(noise, name), name


def test_uniforms_are_inside_the_open_interval_and_exact():
    """u >> 11 keeps 53 bits: (j + 0.5) 2^-53 is exact, never 0 or 1 (ln(0) is never asked)."""
    for n in range(2000):
        u = noise.uniform(12345, n)
        assert 0.0 < u < 1.0
        j = (u / noise.TWO_M53) - 0.5
        assert j == int(j) and 0 <= j < 2 ** 53


def test_log_is_within_two_ulp_of_the_true_value():
    """Against math.log (correctly rounded or within 1 ulp in glibc): the written-out ln may
    be off by at most 2 ulp of the result (the series is truncated below 2e-19 relative; the
    rest is the rounding of a dozen operations), over random s in (0, 1), tiny s and s near 1
    (where ln s -> 0 and the relative error is the hardest)."""
    rng = random.Random(3)
    values = [rng.random() for _ in range(20000)] + [2.0 ** -k for k in range(1, 106)]
    values += [1.0 - k * 2.0 ** -53 for k in range(1, 200)] + [0.70710678118654757, 0.7071067811865475]
    for s in values:
        if s <= 0.0:
            continue
        exact = math.log(s)
        assert abs(noise.log(s) - exact) <= 2.0 * math.ulp(exact), s


def test_normals_have_the_moments_of_a_standard_normal():
    """30 000 samples of each channel: mean within 4 standard errors (4/sqrt(N) = 0.023),
    standard deviation within 0.02 (its standard error is 1/sqrt(2N) = 0.004), the channels
    uncorrelated (|r| < 0.03, 5 standard errors), and 95.4 % +- 0.6 % inside +-2 sigma."""
    xs = [noise.normals(7, k) for k in range(30000)]
    for j in range(3):
        v = [x[j] for x in xs]
        assert abs(statistics.fmean(v)) < 0.023
        assert abs(statistics.pstdev(v) - 1.0) < 0.02
        inside = sum(abs(z) < 2.0 for z in v) / len(v)
        assert abs(inside - 0.9545) < 0.006
    for a, b in ((0, 1), (0, 2), (1, 2)):
        assert abs(statistics.correlation([x[a] for x in xs], [x[b] for x in xs])) < 0.03


def test_a_sample_depends_only_on_seed_and_index():
    """Sample k is the same however many were drawn before; other seeds give other numbers."""
    assert noise.normals(5, 1000) == noise.normals(5, 1000)
    assert noise.normals(5, 1000) != noise.normals(6, 1000)
    assert noise.normals(5, 1000) != noise.normals(5, 1001)


def _run(p, poses, h=1e-3):
    law = PoseSensor(p)
    return [law.step(*pose, h) for pose in poses]


POSES = [(0.1 * k, -0.05 * k, 0.01 * k) for k in range(40)]


def test_no_noise_passes_the_pose_through_untouched():
    """sigma = 0: the very doubles read, -0.0 included (x + 0.0 would make it 0.0)."""
    poses = [(-0.0, 1.5, -0.0)] + POSES
    out = _run(SensorParams(0.0, 0.0, 0.0, 3), poses)
    signs = lambda rows: [[math.copysign(1.0, v) for v in r] for r in rows]  # noqa: E731
    assert out == poses and signs(out) == signs(poses)


def test_noise_is_sigma_times_the_stream_and_sampled_every_N_steps():
    """T_s = 5 h: sample k is taken at step 5k from the pose read then, x + sigma_xy n1,
    y + sigma_xy n2, phi + sigma_phi n3 with n = normals(seed, k), and held for 5 steps."""
    p = SensorParams(0.002, 0.01, 0.005, 11)
    out = _run(p, POSES)
    for i, o in enumerate(out):
        k, at = i // 5, 5 * (i // 5)
        n1, n2, n3 = noise.normals(11, k)
        x, y, phi = POSES[at]
        assert o == (x + 0.002 * n1, y + 0.002 * n2, phi + 0.01 * n3), i


def test_a_channel_without_noise_stays_exact_when_the_other_is_noisy():
    out = _run(SensorParams(0.0, 0.01, 0.0, 1), POSES)
    assert [o[:2] for o in out] == [p[:2] for p in POSES]
    assert all(o[2] != p[2] for o, p in zip(out, POSES))
    out = _run(SensorParams(0.01, 0.0, 0.0, 1), POSES)
    assert [o[2] for o in out] == [p[2] for p in POSES]


def test_the_same_seed_gives_the_same_noise_whatever_the_sigma():
    """Common random numbers: doubling sigma_xy doubles every position error exactly (the
    errors are sigma * n, n the same; 2 * a is exact)."""
    a = _run(SensorParams(0.001, 0.0, 0.0, 9), POSES)
    b = _run(SensorParams(0.002, 0.0, 0.0, 9), POSES)
    for p, x, y in zip(POSES, a, b):
        assert (y[0] - p[0]) == pytest.approx(2.0 * (x[0] - p[0]), rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("T_s, h, n", [(0.0, 1e-3, 1), (1e-3, 1e-3, 1), (0.01, 1e-3, 10),
                                       (0.003, 1e-3, 3), (0.1, 0.01, 10)])
def test_steps_per_sample(T_s, h, n):
    assert steps_per_sample(T_s, h) == n


@pytest.mark.parametrize("T_s, h", [(0.0025, 1e-3), (5e-4, 1e-3), (0.0101, 1e-3)])
def test_a_period_that_is_no_multiple_of_the_step_is_refused(T_s, h):
    with pytest.raises(ValueError, match="must be a whole multiple"):
        steps_per_sample(T_s, h)


@pytest.mark.parametrize("field, value", [("sigma_xy", -1e-3), ("sigma_phi", math.nan),
                                          ("T_s", math.inf), ("seed", -1), ("seed", 2 ** 31)])
def test_bad_parameters_are_refused(field, value):
    """By the sensor's rows (PoseSensor.fmu checks them before it builds the law)."""
    p = SensorParams(0.0, 0.0, 0.0, 0)._replace(**{field: value})
    with pytest.raises(ValueError, match=field):
        check_parameters(p, pose_sensor.INTERFACE)


def _gm_series(n, h_s, tau, sigma, channel, seed=3):
    """``n`` samples of the Gauss-Markov error of one channel (0 = x, 2 = phi), read through
    the sensor at a pose of 0 with no white noise, one sample a step of ``h_s``."""
    if channel == 0:
        p = SensorParams(0.0, 0.0, h_s, seed, sigma_gm_xy=sigma, tau_xy=tau)
    else:
        p = SensorParams(0.0, 0.0, h_s, seed, sigma_gm_phi=sigma, tau_phi=tau)
    s = PoseSensor(p)
    return [s.step(0.0, 0.0, 0.0, h_s)[channel] for _ in range(n)]


@pytest.mark.parametrize("channel", [0, 2])
def test_gauss_markov_error_has_its_stationary_variance_and_correlation(channel):
    # AR(1) with a = exp(-h_s/tau) = exp(-0.4) = 0.670 and variance sigma^2, stationary from
    # the first sample. Over N = 60000 samples (hand-derived spreads of the estimators, for an
    # AR(1) of Gaussian innovations, Bartlett's formulas):
    #   sample variance / sigma^2:  sd = sqrt(2 (1 + a^2) / ((1 - a^2) N)) = 0.0089
    #   lag-1 autocorrelation:      sd = sqrt((1 - a^2) / N)               = 0.0030
    #   lag-2 autocorrelation a^2:  sd = sqrt(((1 + a^2)(1 - a^4)/(1 - a^2) - 4 a^4) / N) = 0.0046
    # tolerances are 5 sd (a false failure below 1e-6 for the seed fixed here anyway).
    N, h_s, tau, sigma = 60000, 0.02, 0.05, 0.003
    a = math.exp(-h_s / tau)
    e = _gm_series(N, h_s, tau, sigma, channel)
    mean = statistics.fmean(e)
    var = statistics.fmean([(v - mean) ** 2 for v in e])
    assert abs(var / sigma ** 2 - 1) < 5 * math.sqrt(2 * (1 + a * a) / ((1 - a * a) * N))
    assert abs(mean) < 5 * sigma * math.sqrt((1 + a) / ((1 - a) * N))  # sd of an AR(1) mean
    def rho(j):
        return statistics.fmean([(e[k] - mean) * (e[k + j] - mean) for k in range(N - j)]) / var
    assert abs(rho(1) - a) < 5 * math.sqrt((1 - a * a) / N)
    assert abs(rho(2) - a * a) < 5 * 0.006
    # the correlation time is the parameter's: a white sequence would give rho(1) ~ 0
    assert rho(1) > 0.6


def test_gauss_markov_error_is_slow_when_tau_is_long():
    # tau = 2 s at h_s = 0.02 s: a = exp(-0.01) = 0.990; lag-1 within 5 sqrt((1-a^2)/N)
    N, h_s, tau = 20000, 0.02, 2.0
    a = math.exp(-h_s / tau)
    e = _gm_series(N, h_s, tau, 0.004, 0)
    mean = statistics.fmean(e)
    num = statistics.fmean([(e[k] - mean) * (e[k + 1] - mean) for k in range(N - 1)])
    den = statistics.fmean([(v - mean) ** 2 for v in e])
    assert abs(num / den - a) < 5 * math.sqrt((1 - a * a) / N)


def test_gauss_markov_error_leaves_the_white_noise_and_is_added_on_top():
    # its own stream: the white noise of the same seed is unchanged, and the measured pose
    # is the white-noise measurement plus the Gauss-Markov error, channel by channel
    white = PoseSensor(SensorParams(0.002, 0.0035, 0.0, 9))
    both = PoseSensor(SensorParams(0.002, 0.0035, 0.0, 9, sigma_gm_xy=0.003, tau_xy=1.0,
                                   sigma_gm_phi=0.004, tau_phi=3.0))
    for k in range(200):
        w = white.step(1.0, -2.0, 0.5, 1e-3)
        b = both.step(1.0, -2.0, 0.5, 1e-3)
        ex, ey, ephi = both.gm
        assert b == (w[0] + ex, w[1] + ey, w[2] + ephi)
        assert ex != 0.0 and ephi != 0.0
    # sigma_gm = 0 (the default): exactly the white-noise sensor
    off = PoseSensor(SensorParams(0.002, 0.0035, 0.0, 9, 0.0, 0.5, 0.0, 0.5))
    white = PoseSensor(SensorParams(0.002, 0.0035, 0.0, 9))
    assert [off.step(1.0, 2.0, 3.0, 1e-3) for _ in range(50)] == \
        [white.step(1.0, 2.0, 3.0, 1e-3) for _ in range(50)]


def test_gauss_markov_first_sample_is_stationary_and_the_recursion_is_the_formula():
    p = SensorParams(0.0, 0.0, 0.0, 4, sigma_gm_xy=0.003, tau_xy=0.5)
    s = PoseSensor(p)
    h = 0.01
    e0 = s.step(0.0, 0.0, 0.0, h)[0]
    z = noise.normals(4 + 2 ** 32, 0)
    assert e0 == 0.003 * z[0]
    e1 = s.step(0.0, 0.0, 0.0, h)[0]
    a = math.exp(-h / 0.5)
    assert e1 == a * e0 + 0.003 * math.sqrt(1 - a * a) * noise.normals(4 + 2 ** 32, 1)[0]


@pytest.mark.parametrize("field, value", [("sigma_gm_xy", -1e-3), ("sigma_gm_phi", math.inf),
                                          ("tau_xy", 0.0), ("tau_phi", math.nan)])
def test_bad_gauss_markov_parameters_are_refused(field, value):
    p = SensorParams(0.0, 0.0, 0.0, 1)._replace(**{field: value})
    with pytest.raises(ValueError, match=field):
        check_parameters(p, pose_sensor.INTERFACE)
