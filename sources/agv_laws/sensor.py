"""The pose sensor: additive Gaussian noise on a pose, sampled and held.

A real AGV knows its pose from a localisation sensor (lidar, optical or magnetic guidance,
odometry fused with them), not from the plant's state. :class:`PoseSensor` measures a pose
``(x, y, phi)``:

- every ``N``-th communication step (``T_s = N h``; ``T_s = 0`` means every step) it takes
  sample ``k`` of the pose it reads: ``x + sigma_xy n_1``, ``y + sigma_xy n_2``,
  ``phi + sigma_phi n_3``, with ``(n_1, n_2, n_3) = noise.normals(seed, k)``;
- in between it holds the last sample (zero-order hold); before the first step it outputs
  0 (no pose read yet, as the planner's guidance sensor).

On top of the white noise, a correlated error per channel (docs/model.md, "A realistic
configuration"): a first-order Gauss-Markov process, one for each of x and y
(``sigma_gm_xy``, ``tau_xy``) and one for the heading (``sigma_gm_phi``, ``tau_phi``),
advanced once per sample of period ``h_s`` (``T_s``, or the step for ``T_s = 0``)::

    e[0] = sigma n[0]                 (stationary from the first sample)
    e[k] = a e[k-1] + sigma sqrt(1 - a^2) n[k],    a = exp(-h_s / tau)

so that ``e`` has variance ``sigma^2`` and correlation ``a^j`` at lag ``j`` samples. Its
normals are ``noise.normals(seed + GM_STREAM, k)``: a stream of its own, so the white noise
of every seed is unchanged. ``a`` comes from the C library's ``exp`` (the one function here
that is not exactly rounded; both twins call the same library). With ``sigma_gm = 0`` (the
default) a channel has no such error and no term is added.

A channel whose sigma is 0 passes the pose through untouched (no ``+ 0.0``, which would turn
-0.0 into 0.0), so the sensor with no noise and ``T_s = 0`` outputs exactly what it reads.
Sample ``k`` depends only on ``(seed, k)``: the same seed gives the same noise whatever the
sigmas, the step or the run length.
"""

import math
from typing import NamedTuple

from . import noise

GM_STREAM = 2 ** 32  # the Gauss-Markov normals: stream seed + 2^32, beyond every 31-bit seed
PERIOD_TOL = 1e-9  # [-] relative: T_s must be N h to this (h sums to N h with rounding error)


class SensorParams(NamedTuple):
    """The sensor's parameters: ``sigma_xy`` [m], ``sigma_phi`` [rad], ``T_s`` [s] (0: every
    communication step), ``seed`` (an integer, 0 to 2^31 - 1), and the Gauss-Markov errors'
    ``sigma_gm_xy`` [m], ``tau_xy`` [s], ``sigma_gm_phi`` [rad], ``tau_phi`` [s]."""

    sigma_xy: float
    sigma_phi: float
    T_s: float
    seed: int
    sigma_gm_xy: float = 0.0
    tau_xy: float = 1.0
    sigma_gm_phi: float = 0.0
    tau_phi: float = 1.0


def steps_per_sample(T_s, h):
    """``N`` with ``T_s = N h`` (1 for ``T_s = 0``), or ValueError when T_s is no multiple of h."""
    if T_s == 0.0:
        return 1
    n = round(T_s / h)
    if n < 1 or abs(n * h - T_s) > PERIOD_TOL * T_s:
        raise ValueError(f"T_s = {T_s!r} s must be a whole multiple (>= 1) of the "
                         f"communication step {h!r} s (or 0: every step)")
    return n


class PoseSensor:
    """Sample-and-hold of a noisy pose; ``n`` counts the steps, ``held`` is the last sample."""

    def __init__(self, p):
        """``p`` in range: the rows of sources/pose_sensor.py (PoseSensor.fmu checks them)."""
        self.p = p
        self.n = 0  # communication steps done
        self.every = None  # N, from the first step's size
        self.held = (0.0, 0.0, 0.0)
        self.gm = (0.0, 0.0, 0.0)  # the Gauss-Markov errors of x, y, phi at the last sample

    def measure(self, k, x, y, phi):
        """Sample ``k`` of the pose ``(x, y, phi)``."""
        p = self.p
        if p.sigma_xy == 0.0 and p.sigma_phi == 0.0:
            return x, y, phi
        n1, n2, n3 = noise.normals(p.seed, k)
        if p.sigma_xy != 0.0:
            x = x + p.sigma_xy * n1
            y = y + p.sigma_xy * n2
        if p.sigma_phi != 0.0:
            phi = phi + p.sigma_phi * n3
        return x, y, phi

    def correlated(self, k, h_s):
        """Advance the Gauss-Markov errors to sample ``k`` (period ``h_s`` [s]); the errors."""
        p = self.p
        z1, z2, z3 = noise.normals(p.seed + GM_STREAM, k)
        ex, ey, ephi = self.gm
        if p.sigma_gm_xy != 0.0:
            if k == 0:
                ex = p.sigma_gm_xy * z1
                ey = p.sigma_gm_xy * z2
            else:
                a = math.exp(-h_s / p.tau_xy)
                b = p.sigma_gm_xy * math.sqrt(1.0 - a * a)
                ex = a * ex + b * z1
                ey = a * ey + b * z2
        if p.sigma_gm_phi != 0.0:
            if k == 0:
                ephi = p.sigma_gm_phi * z3
            else:
                a = math.exp(-h_s / p.tau_phi)
                ephi = a * ephi + p.sigma_gm_phi * math.sqrt(1.0 - a * a) * z3
        self.gm = (ex, ey, ephi)
        return self.gm

    def step(self, x, y, phi, h):
        """One communication step of size ``h`` reading ``(x, y, phi)``: a new sample at
        every ``N``-th step (the first included), else the held one."""
        if self.every is None:
            self.every = steps_per_sample(self.p.T_s, h)
        if self.n % self.every == 0:
            k = self.n // self.every
            x, y, phi = self.measure(k, x, y, phi)
            p = self.p
            if p.sigma_gm_xy != 0.0 or p.sigma_gm_phi != 0.0:
                ex, ey, ephi = self.correlated(k, p.T_s if p.T_s != 0.0 else h)
                if p.sigma_gm_xy != 0.0:
                    x = x + ex
                    y = y + ey
                if p.sigma_gm_phi != 0.0:
                    phi = phi + ephi
            self.held = (x, y, phi)
        self.n += 1
        return self.held
