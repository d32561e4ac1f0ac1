"""Every number the paper fixes, in one place, with its unit and source.

Values not given by the paper carry the project's documented default (README, "Model
choices") and are marked ``# not in paper``. FMU start values are taken from here, so the
model descriptions of the built FMUs publish exactly these numbers.
"""

G = 9.8  # [m/s^2] gravity, as printed in (3)

# Table 1: hybrid tricycle-differential AGV
L_H = 0.30  # [m] track of the drive unit, (2), (6), (14)
L_B = 1.00  # [m] pivot of the drive unit to the passive rear axle, (7)
R_H = 0.06  # [m] drive-wheel radius, (2), (5)
R_B = 0.09  # [m] passive rear-wheel radius (unused by the equations)
M_T = 100.0  # [kg] mass m_T in (2), (3)
I_H = 0.11  # [kg m^2] yaw inertia of the drive unit, (2)
C_ROLL = 0.01  # [-] rolling coefficient, (3)
C_AERO = 0.35  # [-] aerodynamic drag coefficient, (3)
F_SH = 0.1  # [N m] Coulomb yaw friction of the drive unit, (4)
F_VH = 0.01  # [N m s/rad] viscous yaw friction of the drive unit, (4)
F_SW = 2.94e-2  # [N m] Coulomb friction of each drive wheel, (1)
F_VW = 5e-4  # [N m s/rad] viscous friction of each drive wheel, (1) (viscous term: docs/model.md)

RHO_AIR = 1.225  # [kg/m^3] air density in (3)  # not in paper
S_AGV = 0.3  # [m^2] frontal area in (3)  # not in paper
V_EPS = 1e-3  # [m/s] speed scale of the tanh sign regularisation  # not in paper
DT_MAX = 1e-3  # [s] largest internal RK4 step of the plant  # not in paper
# the ranges of the plant's parameters: their rows in sources/agv_plant.py (agv_laws.interface)
# "No limit": a limit of +-NO_LIMIT, the largest finite double, is no limit at all (nothing
# finite lies beyond it) and is applied exactly as +-inf (as_limit). Every tool holds a finite
# start value, where several cannot hold +-inf; +-inf set by a user still means no limit too.
NO_LIMIT = 1.7976931348623157e308  # [-] sys.float_info.max


def as_limit(value):
    """A limit as the laws apply it: ``+-NO_LIMIT`` (or beyond) as ``+-inf``, others as they are."""
    if value >= NO_LIMIT:
        return float("inf")
    if value <= -NO_LIMIT:
        return float("-inf")
    return value


GAMMA_MIN = -NO_LIMIT  # [rad] steering limit (9); paper gives none (docs/model.md)
GAMMA_MAX = NO_LIMIT  # [rad] steering limit (9)
GAMMA_RATE_MAX = NO_LIMIT  # [rad/s] steering-rate limit |d gamma/dt|, with (9)  # not in paper
V_WHEEL_MAX = NO_LIMIT  # [m/s] wheel-speed limit |v_L|, |v_R| of the drive motors  # not in paper

# Trajectories (37)-(42), section 5.1
A_CIR = 0.7  # [m] circle radius (37)-(38)
A_ELI = 1.4  # [m] ellipse semi-axis along x (39)-(40)
B_ELI = 0.7  # [m] ellipse semi-axis along y (39)-(40)
A_LEM = 1.6  # [m] lemniscate size (41)-(42); starts at x = sqrt(2)*a_lem
V_AMP = 1.0  # [m/s] amplitude of v_refd = V_amp*|sin(omega_v t)|, section 6
OMEGA_V = 2.0 * 3.141592653589793 / 10.0  # [rad/s] speed-profile frequency  # not in paper
CURVES = {1: "circle", 2: "ellipse", 3: "lemniscate"}
# the smallest sizes and speed-profile frequency the planner takes: a curve of a micrometre is
# below any AGV's positioning, a profile of 1e-6 rad/s has a period of 72 days; below them the
# laws lose every digit (the lemniscate's k c / d underflows to 0/0 at a = 5e-324, V_amp /
# omega_v overflows to inf * 0 = nan in the closed-form arc length) and the two twins would
# fail differently  # not in paper
MIN_SIZE = 1e-6  # [m] a_cir, a_eli, b_eli, a_lem
MIN_OMEGA_V = 1e-6  # [rad/s] omega_v

# Lyapunov controller (22)-(26)
LPC_K = 1.5  # [1/s] gain k of K = k*I in (26); the paper prefers k > 1
LPC_A = 0.08  # [m] offset of the controlled point, (22); paper prints "0.08 cm"
L_AHEAD = 0.3  # [m] the planner's look-ahead distance (pure pursuit's goal point)  # not in paper
STANLEY_K = 2.0  # [1/s] Stanley's cross-track gain (before tuning)  # not in paper
STANLEY_K_SOFT = 0.1  # [m/s] Stanley's softening speed  # not in paper
STANLEY_DELTA_MAX = 1.2  # [rad] Stanley's steering limit  # not in paper

# Tricycle form of the Lyapunov controller (27)-(32) (agv_laws.tricycle); K and a as above
TRI_SPEED_FORM = 1  # (31): 1 sqrt(u1^2+u2^2), consistent with (29); 2 sqrt((u1^2+u2^2)/2), as printed
TRI_K_GAMMA = 30.0  # [1/s] gain of the steering loop gamma_ref -> w  # not in paper (agv_laws.tricycle)

# PI wheel-speed controllers (15)-(17): gains not in paper (GA-tuned there)
PI_KP = 100.0  # [N m s/m] proportional gain on wheel-speed error  # not in paper
PI_KI = 1000.0  # [N m/m] integral gain  # not in paper
PI_M_MAX = NO_LIMIT  # [N m] torque limit with anti-windup; off (NO_LIMIT) as in the paper

# PID tracker (43): default gains = Table 2, lemniscate row (the paper's GA gains for its own
# PID structure). The whole of Table 2 is the data file gains/paper.toml (`--gains paper`);
# tests/laws/test_pid_tracker.py checks that these defaults agree with it.
PID_KP = 25.4700  # [rad/(s m)]
PID_KI = 0.1201  # [rad/(s^2 m)]
PID_KD = 2.2300  # [rad/m]


# Pose sensor (agv_laws.sensor; not in paper: the paper's controllers read the true pose).
# The defaults measure without noise at every communication step, i.e. the true pose.
SENSOR_SIGMA_XY = 0.0  # [m] position noise, each axis  # not in paper
SENSOR_SIGMA_PHI = 0.0  # [rad] heading noise  # not in paper
SENSOR_T_S = 0.0  # [s] measurement period; 0 = every communication step  # not in paper
SENSOR_SEED = 0  # [-] seed of the noise stream (agv_laws.noise)  # not in paper
SENSOR_SIGMA_GM_XY = 0.0  # [m] Gauss-Markov position error, each axis; 0 = none  # not in paper
SENSOR_TAU_XY = 1.0  # [s] its correlation time  # not in paper
SENSOR_SIGMA_GM_PHI = 0.0  # [rad] Gauss-Markov heading error; 0 = none  # not in paper
SENSOR_TAU_PHI = 1.0  # [s] its correlation time  # not in paper
