"""Figures in the spirit of the paper's Figures 10-15 (path, errors, yaw rate,
lateral acceleration, longitudinal speed against v_refd)."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def run_plots(result, out_dir):
    """Write tracking.png and dynamics.png for one run; return the file names."""
    t = result.column("time")
    col = result.column
    names = []
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    try:
        ax[0].plot(col("planner.x_d"), col("planner.y_d"), "k--", lw=1, label="reference")
        ax[0].plot(col("plant.x_h"), col("plant.y_h"), "C0", lw=1.2, label="drive unit")
        ax[0].plot(col("plant.x_b"), col("plant.y_b"), "C2", lw=0.8, alpha=0.6, label="body rear axle")
        ax[0].set_aspect("equal", "datalim")
        ax[0].set_xlabel("x [m]")
        ax[0].set_ylabel("y [m]")
        ax[0].legend(loc="best", fontsize=8)
        ax[0].set_title(f"{result_label(result)}: path")
        ax[1].plot(t, col("tracker.e_x"), label="e_x")
        ax[1].plot(t, col("tracker.e_y"), label="e_y")
        ax[1].plot(t, col("tracker.e"), "k", lw=0.8, label="|e|")
        ax[1].set_xlabel("time [s]")
        ax[1].set_ylabel("error [m]")
        ax[1].legend(fontsize=8)
        ax[1].set_title("tracking error of the controlled point")
        fig.tight_layout()
        fig.savefig(out_dir / "tracking.png", dpi=110)
        names.append("tracking.png")
    finally:
        plt.close(fig)
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    try:
        ax[0].plot(t, col("plant.phi_h_dot"))
        ax[0].set_ylabel("yaw rate [rad/s]")
        ax[1].plot(t, col("plant.a_lat"))
        ax[1].set_ylabel("lateral acc. [m/s²]")
        ax[2].plot(t, col("plant.V_h"), label="V_h")
        ax[2].plot(t, col("planner.v_refd"), "k--", lw=0.8, label="v_refd")
        ax[2].set_ylabel("speed [m/s]")
        ax[2].set_xlabel("time [s]")
        ax[2].legend(fontsize=8)
        ax[0].set_title(f"{result_label(result)}: dynamics")
        fig.tight_layout()
        fig.savefig(out_dir / "dynamics.png", dpi=110)
        names.append("dynamics.png")
    finally:
        plt.close(fig)
    return names


def result_label(result):
    return getattr(result, "label", "") or "run"
