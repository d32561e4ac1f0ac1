"""Hybrid tricycle-differential AGV plant, equations (1)-(11) of the paper.

State ``x = [V_h, w_h, x_h, y_h, phi_h, x_b, y_b, phi_b]``: longitudinal speed
[m/s], yaw rate [rad/s], drive-unit pose [m, m, rad], body (rear-axle) pose
[m, m, rad]. Wheel speeds follow from (5)-(6): ``v_R = V_h + w_h*L_h/2``,
``v_L = V_h - w_h*L_h/2``.
"""

import math
from dataclasses import dataclass

from . import params as P


@dataclass
class PlantParams:
    """Table 1 plus the choices MODEL.md documents."""

    L_h: float = P.L_H  # [m]
    L_b: float = P.L_B  # [m]
    R_h: float = P.R_H  # [m]
    m: float = P.M_T  # [kg]
    I_h: float = P.I_H  # [kg m^2]
    C_roll: float = P.C_ROLL  # [-]
    C_aero: float = P.C_AERO  # [-]
    F_sh: float = P.F_SH  # [N m]
    F_vh: float = P.F_VH  # [N m s/rad]
    F_sw: float = P.F_SW  # [N m]
    F_vw: float = P.F_VW  # [N m s/rad]
    rho_air: float = P.RHO_AIR  # [kg/m^3]
    S_agv: float = P.S_AGV  # [m^2]
    v_eps: float = P.V_EPS  # [m/s]
    gamma_min: float = P.GAMMA_MIN  # [rad]
    gamma_max: float = P.GAMMA_MAX  # [rad]

    def check(self):
        """Raise ValueError naming the first parameter outside its physical range."""
        positive = ("L_h", "L_b", "R_h", "m", "I_h", "v_eps")
        nonneg = ("C_roll", "C_aero", "F_sh", "F_vh", "F_sw", "F_vw", "rho_air", "S_agv")
        for name in positive + nonneg:
            value = getattr(self, name)
            if math.isnan(value) or math.isinf(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in nonneg:
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if math.isnan(self.gamma_min) or math.isnan(self.gamma_max) or self.gamma_min > self.gamma_max:
            raise ValueError(
                f"gamma_min <= gamma_max required, got {self.gamma_min!r} > {self.gamma_max!r}"
            )


def sgn(v, v_eps):
    """Regularised sign of a linear speed ``v`` [m/s]: tanh(v/v_eps) (MODEL.md)."""
    return math.tanh(v / v_eps)


def derivatives(p, x, M_L, M_R):
    """Right-hand side of (1)-(8) for wheel torques ``M_L, M_R`` [N m]."""
    V, w, _xh, _yh, phi_h, _xb, _yb, phi_b = x
    half = 0.5 * p.L_h
    v_R = V + w * half  # (5)-(6)
    v_L = V - w * half
    # (1): Coulomb (regularised on the wheel's linear speed) plus viscous term
    Me_R = M_R - p.F_sw * sgn(v_R, p.v_eps) - p.F_vw * v_R / p.R_h
    Me_L = M_L - p.F_sw * sgn(v_L, p.v_eps) - p.F_vw * v_L / p.R_h
    s_V = sgn(V, p.v_eps)
    f_rT = 0.5 * p.rho_air * p.S_agv * p.C_aero * V * V * s_V + P.G * p.m * p.C_roll * s_V  # (3)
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
    """Algorithm 1's steering limit (9): keep phi_b + gamma_min <= phi_h <= phi_b + gamma_max."""
    phi_h, phi_b = x[4], x[7]
    if phi_h > phi_b + p.gamma_max:
        x[4] = phi_b + p.gamma_max
    elif phi_h < phi_b + p.gamma_min:
        x[4] = phi_b + p.gamma_min
    return x


def initial_state(p, x0, y0, phi0):
    """At rest, drive unit at (x0, y0, phi0), body aligned behind it (gamma = 0)."""
    return [0.0, 0.0, x0, y0, phi0, x0 - p.L_b * math.cos(phi0), y0 - p.L_b * math.sin(phi0), phi0]


def advance(p, x, M_L, M_R, h, dt_max):
    """Integrate over a communication step ``h`` [s] in ceil(h/dt_max) equal RK4 sub-steps."""
    n = max(1, math.ceil(h / dt_max - 1e-9))
    dt = h / n
    limited = p.gamma_max != math.inf or p.gamma_min != -math.inf
    for _ in range(n):
        x = rk4_step(p, x, M_L, M_R, dt)
        if limited:
            clamp_steering(p, x)
    return x


def outputs(p, x):
    """Output signals of the plant for state ``x`` (see AgvPlant.fmu)."""
    V, w, xh, yh, phi_h, xb, yb, phi_b = x
    half = 0.5 * p.L_h
    gamma = phi_h - phi_b
    Vc = V * math.cos(gamma)
    xb_dot, yb_dot = Vc * math.cos(phi_b), Vc * math.sin(phi_b)
    phib_dot = V * math.sin(gamma) / p.L_b
    res_10 = xb_dot * math.sin(phi_b) - yb_dot * math.cos(phi_b)  # (10)
    res_11 = (
        xb_dot * math.sin(phi_b + gamma)
        - yb_dot * math.cos(phi_b + gamma)
        - phib_dot * p.L_b * math.cos(gamma)
    )  # (11)
    hitch = math.hypot(xh - xb - p.L_b * math.cos(phi_b), yh - yb - p.L_b * math.sin(phi_b))
    return {
        "v_L": V - w * half,
        "v_R": V + w * half,
        "V_h": V,
        "x_h": xh,
        "y_h": yh,
        "phi_h": phi_h,
        "phi_h_dot": w,
        "x_b": xb,
        "y_b": yb,
        "phi_b": phi_b,
        "gamma": gamma,
        "a_lat": V * w,
        "res_10": res_10,
        "res_11": res_11,
        "hitch": hitch,
    }
