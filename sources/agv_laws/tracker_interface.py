"""The tracker interface: the signals every trajectory tracker of the project shares.

LpcTracker, PidTracker, PurePursuitTracker and StanleyTracker declare all of these inputs
and outputs (same names, order, units) and add their own parameters and extra inputs or
outputs after them; LpcTricycleTracker declares the desired-path inputs and the outputs but
reads the body's pose (``x_b, y_b, phi_b, gamma``) instead of the drive unit's. So the
master swaps one tracker for another without rewiring: any other input is wired by name.
"""

from .fmi_adapter import INPUT, OUTPUT, Var

TRACKER_SIGNALS = (
    Var("x_d", INPUT, "m", "desired x"),
    Var("y_d", INPUT, "m", "desired y"),
    Var("phi_d", INPUT, "rad", "desired heading"),
    Var("dx_d", INPUT, "m/s", "desired x velocity"),
    Var("dy_d", INPUT, "m/s", "desired y velocity"),
    Var("v_refd", INPUT, "m/s", "reference longitudinal speed"),
    Var("x_h", INPUT, "m", "drive-unit x"),
    Var("y_h", INPUT, "m", "drive-unit y"),
    Var("phi_h", INPUT, "rad", "drive-unit heading"),
    Var("u", OUTPUT, "m/s", "longitudinal speed command"),
    Var("w", OUTPUT, "rad/s", "yaw-rate command"),
    Var("e", OUTPUT, "m", "tracking error |hd - h| of the controlled point"),
    Var("e_x", OUTPUT, "m", "x component of hd - h"),
    Var("e_y", OUTPUT, "m", "y component of hd - h"),
    Var("e_lat", OUTPUT, "m", "signed lateral error in the desired frame"),
    Var("V", OUTPUT, "m2", "Lyapunov function he.he/2, (34)"),
)
