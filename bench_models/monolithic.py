"""The Figure 2 system as one plain Python loop: the reference figure of ``bench``.

The same laws as the FMUs (``agv_laws``: the planner's arc-length sampling, the LPC
tracker's fused step, the inverse kinematics, the two PI controllers, the plant's inlined
RK4) called directly, in the master's Gauss-Seidel order (planner, tracker, IK, PIs,
plant; the tracker and the PIs read the plant's outputs of the previous step), with the
FMUs' default parameters and the plant's initial pose from the planner's first point as the
Figure 2 system's start pose says (``orchestrator.cosim.system``, the default reading). No FMI, no
co-simulation master, nothing recorded but the tracking error: what the model costs in
Python with nothing around it.

It computes the same doubles as the co-simulated system (the FMU code paths are these
functions), so ``monolithic_run`` returns the same tracking errors, step by step, as the bench's
40 s lemniscate run with the FMUs (bench checks that they are equal).

    python bench_models/monolithic.py [STOP]      # prints the loop time and the MAE
"""

import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "sources"))
sys.path.insert(0, str(ROOT))

from agv_laws import params  # noqa: E402
from agv_laws.control import PiController, TrackerInputs, inverse_kinematics, lpc_step  # noqa: E402
from agv_laws.curves import ArcLengthCurve, arc_length_closed_form, lemniscate, unwrap  # noqa: E402
from agv_laws.plant import PlantParams, fast_plant, initial_state, output_values  # noqa: E402


def monolithic_run(stop=40.0, h=1e-3, start_pose=None):
    """Run the lemniscate for ``stop`` seconds; return (loop wall time [s], the tracking
    error e [m] of every step as a list). ``start_pose``: an ``orchestrator.cosim.system.StartPose``
    (default: that of ``figure2_system``)."""
    if start_pose is None:
        from orchestrator.cosim.figure2 import figure2_system
        start_pose = figure2_system("lemniscate").start_pose
    path = ArcLengthCurve(*lemniscate(params.A_LEM))
    V_amp, omega_v = params.V_AMP, params.OMEGA_V

    def planner(t, phi_prev):
        v = V_amp * abs(math.sin(omega_v * t))
        s = arc_length_closed_form(t, V_amp, omega_v)
        x, y, phi, dx, dy, _ = path.sample(s, v)
        return x, y, unwrap(phi_prev, phi), dx, dy

    _, _, phi0, _, _, _ = path.sample(0.0, 0.0)
    x_d, y_d, phi_d, _, _ = planner(0.0, phi0)
    p = PlantParams()
    advance = fast_plant(p)
    offset = params.LPC_A if start_pose.point == "controlled" else 0.0  # the tracker's a
    x = initial_state(p, *start_pose.pose(x_d, y_d, phi_d, offset))
    out = output_values(p, x)
    v_L, v_R, x_h, y_h, phi_h = out[0], out[1], out[3], out[4], out[5]
    left, right = PiController(params.PI_KP, params.PI_KI), PiController(params.PI_KP, params.PI_KI)
    K, a, L_h, dt_max = params.LPC_K, params.LPC_A, params.L_H, params.DT_MAX
    n_steps = round(stop / h)
    errors = [0.0] * n_steps
    t0 = time.perf_counter()
    for n in range(n_steps):
        x_d, y_d, phi_d, dx_d, dy_d = planner((n * h + h) - 0.0, phi_d)
        u, w, e, _, _, _, _ = lpc_step(TrackerInputs(x_d, y_d, phi_d, dx_d, dy_d, x_h, y_h, phi_h),
                                       K, a)
        v_L_ref, v_R_ref = inverse_kinematics(u, w, L_h)
        M_L = left.step(v_L_ref, v_L, h)
        M_R = right.step(v_R_ref, v_R, h)
        x = advance(x, M_L, M_R, h, dt_max)
        out = output_values(p, x)
        v_L, v_R, x_h, y_h, phi_h = out[0], out[1], out[3], out[4], out[5]
        errors[n] = e
    wall = time.perf_counter() - t0
    return wall, errors


if __name__ == "__main__":
    wall, errors = monolithic_run(float(sys.argv[1]) if len(sys.argv) > 1 else 40.0)
    n = len(errors)
    print(f"monolithic Python loop: {n} steps in {wall:.3f} s ({wall / n * 1e6:.2f} us/step), "
          f"mean tracking error {sum(errors) / n * 1e3:.4f} mm")
