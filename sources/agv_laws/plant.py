"""Hybrid tricycle-differential AGV plant, equations (1)-(11) of the paper.

State ``x = [V_h, w_h, x_h, y_h, phi_h, x_b, y_b, phi_b]``: longitudinal speed
[m/s], yaw rate [rad/s], drive-unit pose [m, m, rad], body (rear-axle) pose
[m, m, rad]. Wheel speeds follow from (5)-(6): ``v_R = V_h + w_h*L_h/2``,
``v_L = V_h - w_h*L_h/2``.

(Over 500 lines: the co-simulation law with its RK4 and its Model Exchange form, the section
``me_*`` at the end, evaluate the same pieces, :func:`motion`, :func:`effective` and
:func:`wheel_limited`, and the C twin ``sources/c/AgvPlantC.c`` mirrors this one file; the
Model Exchange section can move to a module of its own that imports those three.)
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
    return wheel_limited(p, V, w)


def wheel_limited(p, V, w):
    """The speeds ``(V, w)`` scaled by ``v_wheel_max / top`` when the faster wheel ``top =
    max(|V + w L_h/2|, |V - w L_h/2|)`` exceeds ``v_wheel_max`` (the last stage of
    :func:`effective` and :func:`me_speeds`); untouched otherwise."""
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
    return motion(p, V, w, phi_h, phi_b, M_L=M_L, M_R=M_R)


def motion(p, V, w, phi_h, phi_b, *, M_L, M_R):
    """Right-hand side of (1)-(8) when the vehicle moves at the speeds ``(V, w)`` with the
    headings ``phi_h, phi_b``: the one law :func:`derivatives` (the RK4's) and
    :func:`me_derivatives` (Model Exchange) evaluate, in the state's order."""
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
# The steering stop (9) is a hybrid: a discrete mode ``at_stop`` beside the continuous state,
# set at state events (fmi3UpdateDiscreteStates: :func:`me_event`) located by the event
# indicators (:func:`me_indicators`).

FREE, AT_MAX, AT_MIN = 0, 1, -1  # the modes at_stop: free, at gamma_max, at gamma_min
EVENT_INDICATORS = 2  # me_indicators: (at gamma_max, at gamma_min)


def me_speeds(p, V, w, phi_h, phi_b, at_stop):
    """The speeds ``(V, w)`` the vehicle moves at in Model Exchange, for the state speeds
    ``(V, w)`` in the mode ``at_stop``: :func:`effective` with its stop stage by mode instead
    of by the window ``STOP_TOL``. Free: the rate bound ``w`` within ``phi_b_dot +-
    gamma_rate_max``, then the wheel limit; at a stop: ``w = phi_b_dot = V sin(phi_h -
    phi_b) / L_b`` (7), the drive unit turns with the body (the hitch moves as one body: the
    value :func:`effective` gives at the stop when it clamps), then the wheel limit (a common
    scaling of ``V`` and ``w``, which keeps ``w = phi_b_dot``)."""
    if at_stop != FREE:
        w = V * math.sin(phi_h - phi_b) / p.L_b  # (7)
    else:
        rate = params.as_limit(p.gamma_rate_max)
        if rate != math.inf:
            pbd = V * math.sin(phi_h - phi_b) / p.L_b  # (7)
            if w > pbd + rate:
                w = pbd + rate
            elif w < pbd - rate:
                w = pbd - rate
    return wheel_limited(p, V, w)


def me_derivatives(p, x, M_L, M_R, tau, at_stop=FREE):
    """The continuous right-hand side of the state ``x`` in the mode ``at_stop``.

    Without a limit it is :func:`derivatives`. With one, :func:`motion` at the
    :func:`me_speeds` of the mode (the saturated speeds the vehicle moves at), and the speed
    states relaxed towards those with the time constant ``tau`` [s] (the continuous
    counterpart of :func:`constrain`, which the RK4 applies after every sub-step of at most
    ``dt_max``: without it a saturated speed state would wind up). At a stop the yaw-rate
    state instead follows the constraint ``w = V sin(gamma) / L_b``: ``dw/dt = (dV/dt)
    sin(gamma) / L_b`` (``gamma`` is constant there) plus the relaxation of ``w`` towards
    ``V sin(gamma) / L_b`` (zero on the constraint; it removes the solver's drift), and
    ``d phi_h/dt`` is ``d phi_b/dt``, the same float, so ``d(phi_h - phi_b)/dt = 0``
    exactly. The constraint torque acts on the yaw only: ``dV/dt`` is the law's at those
    speeds (the RK4's projection keeps ``V_h`` too)."""
    if not constrained(p):
        return list(derivatives(p, x, M_L, M_R))
    V, w, phi_h, phi_b = x[0], x[1], x[4], x[7]
    Ve, we = me_speeds(p, V, w, phi_h, phi_b, at_stop)
    d = list(motion(p, Ve, we, phi_h, phi_b, M_L=M_L, M_R=M_R))
    d[0] = d[0] + (Ve - V) / tau
    if at_stop == FREE:
        d[1] = d[1] + (we - w) / tau
    else:
        s = math.sin(phi_h - phi_b) / p.L_b
        d[1] = d[0] * s + (V * s - w) / tau
        d[4] = d[7]
    return d


def me_push(p, x, M_L, M_R, at_stop):
    """At the stop ``at_stop`` (AT_MAX or AT_MIN), how hard the free law drives the hitch
    into it [rad/s2]: ``d/dt (w - phi_b_dot)`` that :func:`motion` gives at the stop's
    speeds, ``dw - dV sin(gamma) / L_b``, signed so that it is > 0 while the stop holds
    (i.e. minus the stop's constraint torque over ``I_h``, outwards). At or below 0 the free
    motion leaves the stop."""
    V, w, phi_h, phi_b = x[0], x[1], x[4], x[7]
    Ve, we = me_speeds(p, V, w, phi_h, phi_b, at_stop)
    d = motion(p, Ve, we, phi_h, phi_b, M_L=M_L, M_R=M_R)
    a = d[1] - d[0] * math.sin(phi_h - phi_b) / p.L_b
    return a if at_stop == AT_MAX else -a


def me_indicators(p, x, M_L, M_R, at_stop):
    """The two event indicators ``(z_max, z_min)`` of the mode ``at_stop``; an event is a
    change of sign. Free: ``gamma_max - gamma`` and ``gamma - gamma_min`` [rad] (> 0 inside
    the stops; 1.0 for a stop that is not set). At a stop, its indicator is
    :func:`me_push` [rad/s2] (> 0 while it holds: a sign change is the motion leaving it);
    the other keeps its free form."""
    lo, hi = params.as_limit(p.gamma_min), params.as_limit(p.gamma_max)
    gamma = x[4] - x[7]
    z_max = hi - gamma if hi != math.inf else 1.0
    z_min = gamma - lo if lo != -math.inf else 1.0
    if at_stop == AT_MAX:
        z_max = me_push(p, x, M_L, M_R, AT_MAX)
    elif at_stop == AT_MIN:
        z_min = me_push(p, x, M_L, M_R, AT_MIN)
    return [z_max, z_min]


def me_event(p, x, M_L, M_R, at_stop):
    """The discrete update at an event (fmi3UpdateDiscreteStates): ``(x, at_stop,
    changed)``, the state after it, the new mode and whether ``x`` changed. The same for
    any event (a state event, the initial event iteration, an input event of the host), and
    idempotent: a second call changes nothing.

    - at a stop whose :func:`me_push` is <= 0: free (the state is continuous);
    - at a stop that holds: the state is put on it exactly (``phi_h = phi_b + gamma_stop``,
      ``w = V sin(gamma) / L_b``: removes the solver's drift, as the RK4's clamp and
      projection after every sub-step do);
    - free, at or beyond a stop (within STOP_TOL) and not moving back from it (``w -
      V sin(gamma) / L_b`` not inwards): the inelastic impact of the RK4 (:func:`clamp_steering`
      then :func:`constrain`'s stop stage): ``phi_h = phi_b + gamma_stop`` and the relative
      yaw rate set to 0, ``w = V sin(gamma) / L_b`` (``V`` unchanged); the mode is then that
      stop if :func:`me_push` > 0, else free (the hitch leaves it from rest).

    Both stops at one angle (a locked steering): the mode is the one the free law drives the
    hitch into. No stop set: ``(x, FREE, False)``."""
    lo, hi = params.as_limit(p.gamma_min), params.as_limit(p.gamma_max)
    y = list(x)
    if at_stop != FREE and me_push(p, y, M_L, M_R, at_stop) <= 0.0:
        at_stop = FREE
    # gamma_max again last: a reset onto gamma_min reaches it too when the stops are one
    # angle (gamma_min = gamma_max, within STOP_TOL)
    for mode, stop in ((AT_MAX, hi), (AT_MIN, lo), (AT_MAX, hi)):
        if at_stop not in (FREE, mode) or abs(stop) == math.inf:
            continue
        V, w, phi_h, phi_b = y[0], y[1], y[4], y[7]
        rel = (w - V * math.sin(phi_h - phi_b) / p.L_b) * mode  # > 0: outwards
        gamma = phi_h - phi_b
        reached = gamma >= stop - STOP_TOL if mode == AT_MAX else gamma <= stop + STOP_TOL
        if at_stop == mode or (reached and rel >= 0.0):
            y[4] = phi_b + stop
            y[1] = V * math.sin(y[4] - phi_b) / p.L_b
            at_stop = mode if me_push(p, y, M_L, M_R, mode) > 0.0 else FREE
    return y, at_stop, y != list(x)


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
