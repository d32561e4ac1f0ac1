"""Hybrid tricycle-differential AGV plant, equations (1)-(11) of the paper.

State ``x = [V_h, w_h, x_h, y_h, phi_h, x_b, y_b, phi_b]``: longitudinal speed
[m/s], yaw rate [rad/s], drive-unit pose [m, m, rad], body (rear-axle) pose
[m, m, rad]. Wheel speeds follow from (5)-(6): ``v_R = V_h + w_h*L_h/2``,
``v_L = V_h - w_h*L_h/2``.
"""

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

from . import params
from .arith import hypot


@dataclass
class PlantParams:
    """Table 1 plus the choices of docs/model.md."""

    L_h: float = params.L_H  # [m]
    L_b: float = params.L_B  # [m]
    R_h: float = params.R_H  # [m]
    m: float = params.M_T  # [kg]
    I_h: float = params.I_H  # [kg m^2]
    C_roll: float = params.C_ROLL  # [-]
    C_aero: float = params.C_AERO  # [-]
    F_sh: float = params.F_SH  # [N m]
    F_vh: float = params.F_VH  # [N m s/rad]
    F_sw: float = params.F_SW  # [N m]
    F_vw: float = params.F_VW  # [N m s/rad]
    rho_air: float = params.RHO_AIR  # [kg/m^3]
    S_agv: float = params.S_AGV  # [m^2]
    v_eps: float = params.V_EPS  # [m/s]
    gamma_min: float = params.GAMMA_MIN  # [rad]
    gamma_max: float = params.GAMMA_MAX  # [rad]
    gamma_rate_max: float = params.GAMMA_RATE_MAX  # [rad/s] limit of |d gamma/dt|
    v_wheel_max: float = params.V_WHEEL_MAX  # [m/s] limit of |v_L|, |v_R|

    def check(self):
        """Raise ValueError unless gamma_min <= gamma_max: the check across parameters. Each
        parameter's own range is its row in sources/agv_plant.py (``Var``: ``gt``, ``ge``, ...),
        which AgvPlant.fmu checks before this (agv_laws.interface.check_parameters)."""
        if math.isnan(self.gamma_min) or math.isnan(self.gamma_max) or self.gamma_min > self.gamma_max:
            raise ValueError(
                f"gamma_min <= gamma_max required, got {self.gamma_min!r} > {self.gamma_max!r}"
            )


def sgn(v, v_eps):
    """Regularised sign of a linear speed ``v`` [m/s]: tanh(v/v_eps) (docs/model.md)."""
    return math.tanh(v / v_eps)


STOP_TOL = 1e-9  # [rad] within this of the steering stop counts as at it (rounding of phi_h - phi_b)


def constrained(p):
    """Whether any limit of the motion is set: the wheel speed, the steering rate or the
    steering angle (9) (``+-NO_LIMIT`` = none, :func:`params.as_limit`)."""
    return (params.as_limit(p.v_wheel_max) != math.inf
            or params.as_limit(p.gamma_rate_max) != math.inf
            or params.as_limit(p.gamma_max) != math.inf
            or params.as_limit(p.gamma_min) != -math.inf)


def effective(p, V, w, phi_h, phi_b):
    """The speeds ``(V, w)`` the limits let the vehicle move at, for the state speeds
    ``(V, w)`` at the steering ``phi_h - phi_b`` (docs/model.md, "The limits act on the
    motion"), in this order:

    - the steering-rate limit on the relative yaw rate ``w - phi_b_dot``, ``phi_b_dot =
      V sin(gamma) / L_b`` (7): ``w`` clamped to ``phi_b_dot +- gamma_rate_max``;
    - the steering stop (9): at or beyond ``gamma_max`` (``phi_h >= phi_b + gamma_max``) a
      ``w`` above ``phi_b_dot`` becomes ``phi_b_dot``; likewise at ``gamma_min``;
    - the wheel-speed limit: when the faster wheel, ``max(|V + w L_h/2|, |V - w L_h/2|)``,
      exceeds ``v_wheel_max``, both ``V`` and ``w`` are scaled by ``v_wheel_max / top``:
      the turn's radius is kept, and a scaling by at most 1 keeps the two bounds above.

    Without limits ``(V, w)`` are returned untouched. The stages of RK4 move with these
    speeds and the state's speeds are set to them after every sub-step: a projection that
    keeps ``v_R - v_L = L_h phi_h_dot``."""
    rate = params.as_limit(p.gamma_rate_max)
    lo, hi = params.as_limit(p.gamma_min), params.as_limit(p.gamma_max)
    if rate != math.inf or hi != math.inf or lo != -math.inf:
        pbd = V * math.sin(phi_h - phi_b) / p.L_b  # (7)
        if rate != math.inf:
            if w > pbd + rate:
                w = pbd + rate
            elif w < pbd - rate:
                w = pbd - rate
        if phi_b + (hi - STOP_TOL) <= phi_h <= phi_b + (hi + STOP_TOL):  # at the stop
            if w > pbd:
                w = pbd
        elif phi_b + (lo - STOP_TOL) <= phi_h <= phi_b + (lo + STOP_TOL):
            if w < pbd:
                w = pbd
    vmax = params.as_limit(p.v_wheel_max)
    if vmax != math.inf:
        half = 0.5 * p.L_h
        a, b = abs(V + w * half), abs(V - w * half)  # v_R, v_L (5)-(6)
        top = a if a > b else b
        if top > vmax:
            scale = vmax / top
            V = V * scale
            w = w * scale
    return V, w


def derivatives(p, x, M_L, M_R):
    """Right-hand side of (1)-(8) for wheel torques ``M_L, M_R`` [N m], at the speeds the
    limits let the vehicle move at (:func:`effective`; the state's own without limits)."""
    V, w, _xh, _yh, phi_h, _xb, _yb, phi_b = x
    if constrained(p):
        V, w = effective(p, V, w, phi_h, phi_b)
    half = 0.5 * p.L_h
    v_R = V + w * half  # (5)-(6)
    v_L = V - w * half
    # (1): Coulomb (regularised on the wheel's linear speed) plus viscous term
    Me_R = M_R - p.F_sw * sgn(v_R, p.v_eps) - p.F_vw * v_R / p.R_h
    Me_L = M_L - p.F_sw * sgn(v_L, p.v_eps) - p.F_vw * v_L / p.R_h
    s_V = sgn(V, p.v_eps)
    f_rT = 0.5 * p.rho_air * p.S_agv * p.C_aero * V * V * s_V + params.G * p.m * p.C_roll * s_V  # (3)
    f_rR = p.F_vh * w + p.F_sh * sgn(w * half, p.v_eps)  # (4)
    dV = ((Me_R + Me_L) / (2.0 * p.R_h) - f_rT) / p.m  # (2), first row
    dw = ((Me_R - Me_L) * p.L_h / (2.0 * p.R_h) - f_rR) / p.I_h  # (2), second row
    gamma = phi_h - phi_b  # (9)
    Vc = V * math.cos(gamma)
    return (
        dV,
        dw,
        V * math.cos(phi_h),  # (6)
        V * math.sin(phi_h),
        w,
        Vc * math.cos(phi_b),  # (7)
        Vc * math.sin(phi_b),
        V * math.sin(gamma) / p.L_b,
    )


def rk4_step(p, x, M_L, M_R, dt):
    """One classical Runge-Kutta step of length ``dt`` [s] with torques held."""
    k1 = derivatives(p, x, M_L, M_R)
    x2 = [xi + 0.5 * dt * ki for xi, ki in zip(x, k1)]
    k2 = derivatives(p, x2, M_L, M_R)
    x3 = [xi + 0.5 * dt * ki for xi, ki in zip(x, k2)]
    k3 = derivatives(p, x3, M_L, M_R)
    x4 = [xi + dt * ki for xi, ki in zip(x, k3)]
    k4 = derivatives(p, x4, M_L, M_R)
    c = dt / 6.0
    return [xi + c * (a + 2.0 * b + 2.0 * d + e) for xi, a, b, d, e in zip(x, k1, k2, k3, k4)]


def clamp_steering(p, x):
    """Algorithm 1's steering limit (9) after a sub-step, ``phi_b + gamma_min <= phi_h <=
    phi_b + gamma_max``, by moving phi_h as Algorithm 1 does (``+-NO_LIMIT`` = none,
    :func:`params.as_limit`); the speeds are then projected by :func:`constrain`."""
    phi_h, phi_b = x[4], x[7]
    lo, hi = params.as_limit(p.gamma_min), params.as_limit(p.gamma_max)
    if phi_h > phi_b + hi:
        x[4] = phi_b + hi
    elif phi_h < phi_b + lo:
        x[4] = phi_b + lo
    return x


def constrain(p, x):
    """The state ``x`` with its speeds ``(V_h, w_h)`` set to :func:`effective` ones (after
    every sub-step, after :func:`clamp_steering`); ``x`` itself without limits."""
    if constrained(p):
        x[0], x[1] = effective(p, x[0], x[1], x[4], x[7])
    return x


def initial_state(p, x0, y0, phi0):
    """At rest, drive unit at (x0, y0, phi0), body aligned behind it (gamma = 0)."""
    return [0.0, 0.0, x0, y0, phi0, x0 - p.L_b * math.cos(phi0), y0 - p.L_b * math.sin(phi0), phi0]


MAX_SUBSTEPS = 10**6  # RK4 sub-steps one communication step may take (seconds of work)


def substeps(h, dt_max):
    """Sub-steps of a communication step ``h`` [s]: ceil(h/dt_max); ValueError beyond
    MAX_SUBSTEPS (a step that would run for hours and could not be interrupted)."""
    n = h / dt_max
    if not n <= MAX_SUBSTEPS:
        raise ValueError(f"a step of {h:g} s needs {n:.3g} RK4 sub-steps of at most dt_max = "
                         f"{dt_max:g} s; at most {MAX_SUBSTEPS:g} are allowed: use a smaller "
                         "communication step or a larger dt_max")
    return max(1, math.ceil(n - 1e-9))


def advance(p, x, M_L, M_R, h, dt_max):
    """Integrate over a communication step ``h`` [s] in ceil(h/dt_max) equal RK4 sub-steps,
    each followed by the steering limit and the projection of the speeds: the readable
    reference (``rk4_step`` over ``derivatives``, ``clamp_steering``, ``constrain``) that
    :func:`advance_fast` must equal bit for bit
    (tests/laws/test_plant_laws.py)."""
    n = substeps(h, dt_max)
    dt = h / n
    x = list(x)
    for _ in range(n):
        x = constrain(p, clamp_steering(p, rk4_step(p, x, M_L, M_R, dt)))
    return x


class Constants(NamedTuple):
    """The parameter combinations the fast integrator needs, computed once per parameter
    set by :func:`constants`. Each is the leading sub-product of an expression in
    ``derivatives`` (Python multiplies left to right), so the fast stage rounds exactly as
    the readable one (and as AgvPlantC.c's State)."""

    half: float  # [m] 0.5*L_h
    F_sw: float
    F_vw: float
    R_h: float
    v_eps: float
    k_aero: float  # [kg/m] 0.5*rho_air*S_agv*C_aero, (3)
    k_roll: float  # [N] G*m*C_roll, (3)
    F_vh: float
    F_sh: float
    two_R_h: float  # [m] 2*R_h
    L_h: float
    m: float
    I_h: float
    L_b: float
    limited: bool  # a finite steering limit (9)
    gamma_min: float
    gamma_max: float
    rate_limited: bool  # a finite steering-rate limit
    gamma_rate_max: float  # [rad/s]
    wheel_limited: bool  # a finite wheel-speed limit
    v_wheel_max: float  # [m/s]


def constants(p):
    """:class:`Constants` of the parameters ``p``."""
    return Constants(
        half=0.5 * p.L_h, F_sw=p.F_sw, F_vw=p.F_vw, R_h=p.R_h, v_eps=p.v_eps,
        k_aero=0.5 * p.rho_air * p.S_agv * p.C_aero, k_roll=params.G * p.m * p.C_roll,
        F_vh=p.F_vh, F_sh=p.F_sh, two_R_h=2.0 * p.R_h, L_h=p.L_h, m=p.m, I_h=p.I_h, L_b=p.L_b,
        limited=params.as_limit(p.gamma_max) != math.inf or params.as_limit(p.gamma_min) != -math.inf,
        gamma_min=params.as_limit(p.gamma_min), gamma_max=params.as_limit(p.gamma_max),
        rate_limited=params.as_limit(p.gamma_rate_max) != math.inf,
        gamma_rate_max=params.as_limit(p.gamma_rate_max),
        wheel_limited=params.as_limit(p.v_wheel_max) != math.inf,
        v_wheel_max=params.as_limit(p.v_wheel_max),
    )


# The fast integrator is generated from one stage: _STAGE is the right-hand side (1)-(9) at
# a stage state (V, w, phi_h, phi_b) -- the expressions of ``derivatives`` in its order, on
# local floats -- and _FAST is the RK4 loop around four copies of it. ``fast_plant`` expands
# and compiles them once per parameter set, so the FMU's step has no call per stage, no
# per-stage tuple and no attribute look-up (a stage function cost ~15 % of the plant step).
# AgvPlantC.c expands its STAGE macro the same way.
_STAGE = """\
        v_R = {V} + {w} * half  # (5)-(6)
        v_L = {V} - {w} * half
        Me_R = M_R - F_sw * tanh(v_R / v_eps) - F_vw * v_R / R_h  # (1)
        Me_L = M_L - F_sw * tanh(v_L / v_eps) - F_vw * v_L / R_h
        s_V = tanh({V} / v_eps)
        gamma = {phi_h} - {phi_b}  # (9)
        Vc = {V} * cos(gamma)
        dV{i} = ((Me_R + Me_L) / two_R_h - (k_aero * {V} * {V} * s_V + k_roll * s_V)) / m  # (2), (3)
        dw{i} = ((Me_R - Me_L) * L_h / two_R_h - (F_vh * {w} + F_sh * tanh({w} * half / v_eps))) / I_h
        dxh{i} = {V} * cos({phi_h})  # (6)
        dyh{i} = {V} * sin({phi_h})
        dxb{i} = Vc * cos({phi_b})  # (7)
        dyb{i} = Vc * sin({phi_b})
        dpb{i} = {V} * sin(gamma) / L_b
"""
# stage i's state: x + c * k_(i-1) (phi_h' is the stage's own w)
_STATE = """\
        V{i} = V + {c} * dV{j}
        w{i} = w + {c} * dw{j}
        ph{i} = ph + {c} * {w_j}
        pb{i} = pb + {c} * dpb{j}
"""
# with limits (``constrained``): the speeds a stage moves at, ``effective`` on (V, w) in place
_EFFECTIVE = """\
        if steer_limited:
            pbd = {V} * sin({phi_h} - {phi_b}) / L_b
            if rate_limited:
                if {w} > pbd + gamma_rate_max:
                    {w} = pbd + gamma_rate_max
                elif {w} < pbd - gamma_rate_max:
                    {w} = pbd - gamma_rate_max
            if {phi_b} + (gamma_max - STOP_TOL) <= {phi_h} <= {phi_b} + (gamma_max + STOP_TOL):
                if {w} > pbd:
                    {w} = pbd
            elif {phi_b} + (gamma_min - STOP_TOL) <= {phi_h} <= {phi_b} + (gamma_min + STOP_TOL):
                if {w} < pbd:
                    {w} = pbd
        if wheel_limited:
            a = abs({V} + {w} * half)
            b = abs({V} - {w} * half)
            top = a if a > b else b
            if top > v_wheel_max:
                scale = v_wheel_max / top
                {V} = {V} * scale
                {w} = {w} * scale
"""
_UPDATE = "        {y} = {y} + c6 * ({d}1 + 2.0 * {d}2 + 2.0 * {d}3 + {d}4)\n"
_FAST = """\
def make(k, substeps, functions, stop_tol):
    def advance_fast(x, M_L, M_R, h, dt_max, k=k, functions=functions):
        (half, F_sw, F_vw, R_h, v_eps, k_aero, k_roll, F_vh, F_sh, two_R_h, L_h, m, I_h, L_b,
         limited, gamma_min, gamma_max, rate_limited, gamma_rate_max, wheel_limited,
         v_wheel_max) = k  # locals: faster
        tanh, cos, sin = functions  # than closure cells
        STOP_TOL = stop_tol
        steer_limited = limited or rate_limited
        n = substeps(h, dt_max)
        dt = h / n
        hdt = 0.5 * dt
        c6 = dt / 6.0
        V, w, xh, yh, ph, xb, yb, pb = x
        for _ in range(n):
{body}\
        return [V, w, xh, yh, ph, xb, yb, pb]

    return advance_fast
"""
_ANGLE = """\
        if limited:  # clamp_steering: the angle limit
            if ph > pb + gamma_max:
                ph = pb + gamma_max
            elif ph < pb + gamma_min:
                ph = pb + gamma_min
"""


def fast_source(limits=False):
    """The source of the generated fast integrator (``fast_plant`` compiles it): without
    limits the plain RK4 of ``derivatives``; with ``limits`` (:func:`constrained`) each stage
    moves at its :func:`effective` speeds and the state is projected after each sub-step."""
    if limits:
        body = "        V1 = V\n        w1 = w\n" + _EFFECTIVE.format(V="V1", w="w1", phi_h="ph", phi_b="pb")
        body += _STAGE.format(i=1, V="V1", w="w1", phi_h="ph", phi_b="pb")
    else:
        body = _STAGE.format(i=1, V="V", w="w", phi_h="ph", phi_b="pb")
    for i, c in ((2, "hdt"), (3, "hdt"), (4, "dt")):
        j = i - 1
        body += _STATE.format(i=i, j=j, c=c, w_j="w" if j == 1 and not limits else f"w{j}")
        if limits:
            body += _EFFECTIVE.format(V=f"V{i}", w=f"w{i}", phi_h=f"ph{i}", phi_b=f"pb{i}")
        body += _STAGE.format(i=i, V=f"V{i}", w=f"w{i}", phi_h=f"ph{i}", phi_b=f"pb{i}")
    derivative = {"V": "dV", "xh": "dxh", "yh": "dyh", "ph": None, "w": "dw", "xb": "dxb",
                  "yb": "dyb", "pb": "dpb"}
    for y, d in derivative.items():
        if d is None:  # phi_h' = w at each stage
            w1 = "w1" if limits else "w"
            body += f"        ph = ph + c6 * ({w1} + 2.0 * w2 + 2.0 * w3 + w4)\n"
        else:
            body += _UPDATE.format(y=y, d=d)
    body += _ANGLE
    if limits:  # constrain: the state's speeds projected at the end of the sub-step
        body += _EFFECTIVE.format(V="V", w="w", phi_h="ph", phi_b="pb")
    body = "".join("    " + line + "\n" for line in body.splitlines())
    return _FAST.format(body=body)


@functools.lru_cache(maxsize=2)
def _fast_code(limits):
    """The compiled :func:`fast_source` (compiled on first use, once per process)."""
    return compile(fast_source(limits), "<agv_laws.plant.fast_source>", "exec")


def fast_plant(p):
    """The fast integrator of the parameters ``p``: a function ``advance_fast(x, M_L, M_R,
    h, dt_max)`` with the arithmetic of :func:`advance` (``rk4_step`` over ``derivatives``,
    ``clamp_steering``, ``constrain``), generated from the one stage ``_STAGE``
    (:func:`fast_source`) with the :class:`Constants` of ``p`` bound; it returns the new
    state as a list."""
    namespace = {}
    exec(_fast_code(constrained(p)), namespace)
    return namespace["make"](constants(p), substeps, (math.tanh, math.cos, math.sin), STOP_TOL)


# Model Exchange (issue #32): the same law for a host's solver (the FMI 3.0 AgvPlant's
# ModelExchange interface, agv_laws.fmi3.model_exchange; docs/fmi3.md, "Model Exchange").


def me_derivatives(p, x, M_L, M_R, tau):
    """The continuous right-hand side of the state ``x``: :func:`derivatives` (its limits are
    saturations of the speeds the vehicle moves at, :func:`effective`), and, with a limit set,
    the state's speeds relaxed towards those with the time constant ``tau`` [s] (the
    continuous counterpart of :func:`constrain`, which the RK4 applies after every sub-step of
    at most ``dt_max``: without it a saturated speed state would wind up)."""
    d = derivatives(p, x, M_L, M_R)
    if not constrained(p):
        return list(d)
    V, w = effective(p, x[0], x[1], x[4], x[7])
    return [d[0] + (V - x[0]) / tau, d[1] + (w - x[1]) / tau, *d[2:]]


def me_refusal(p):
    """Why Model Exchange cannot integrate the parameters ``p`` (None: it can). The steering
    stop (9) is not continuous: :func:`effective` holds ``phi_h`` within STOP_TOL of it and
    :func:`clamp_steering` moves it back after a sub-step; a variable-step solver's corrector
    moves ``phi_h - phi_b`` by more than that window while it sits at the stop, and then
    runs past it. A state event with a discrete "at the stop" mode is the way (not built)."""
    if params.as_limit(p.gamma_max) != math.inf or params.as_limit(p.gamma_min) != -math.inf:
        return (f"the steering stop gamma_min = {p.gamma_min!r}, gamma_max = {p.gamma_max!r} has "
                "no Model Exchange form yet: use the co-simulation plant, or no stop "
                "(+-1.7976931348623157e+308); the rate and wheel-speed limits are supported")
    return None


OUTPUT_NAMES = ("v_L", "v_R", "V_h", "x_h", "y_h", "phi_h", "phi_h_dot", "x_b", "y_b", "phi_b",
                "gamma", "a_lat", "res_10", "res_11", "hitch")


def output_values(p, x):
    """Output signals of the plant for state ``x``, in ``OUTPUT_NAMES`` order."""
    V, w, xh, yh, phi_h, xb, yb, phi_b = x
    half = 0.5 * p.L_h
    L_b = p.L_b
    gamma = phi_h - phi_b
    cg, cb, sb = math.cos(gamma), math.cos(phi_b), math.sin(phi_b)
    Vc = V * cg
    xb_dot, yb_dot = Vc * cb, Vc * sb
    phib_dot = V * math.sin(gamma) / L_b
    res_10 = xb_dot * sb - yb_dot * cb  # (10)
    res_11 = (
        xb_dot * math.sin(phi_b + gamma)
        - yb_dot * math.cos(phi_b + gamma)
        - phib_dot * L_b * cg
    )  # (11)
    hitch = hypot(xh - xb - L_b * cb, yh - yb - L_b * sb)
    return (V - w * half, V + w * half, V, xh, yh, phi_h, w, xb, yb, phi_b, gamma, V * w,
            res_10, res_11, hitch)
