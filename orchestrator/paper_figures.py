"""The figures of ``results/paper/`` (in the spirit of the paper's Figures 7-18) from the job
results of :mod:`orchestrator.paper_jobs`, drawn with matplotlib's object API (no pyplot, no
backend selection).

Plots a control engineer can read: the reference is drawn first, wide and light, so the
vehicle's path on top of it stays visible; the body's (rear axle's) path is shown beside the
drive unit's; error panels are scaled to the tracking after the start-up (the start-up's
peak is named in the panel), with the full signal on a log scale beside them; track-loss
plots carry the e_MAX line.
"""

import numpy as np

from .paper_jobs import K_VALUES, LATER, OFF_PATH_START
from .system import E_MAX

FIG_NO = {"path": (10, 11, 12), "dynamics": (13, 14, 15), "ksens": (16, 17, 18), "poor": (7, 8, 9)}
CURVE_INDEX = {"circle": 0, "ellipse": 1, "lemniscate": 2}
REF = dict(color="0.75", lw=4.0, solid_capstyle="round", zorder=1, label="reference")


def _fig(*shape, size):
    from matplotlib.figure import Figure
    fig = Figure(figsize=size)
    return fig, fig.subplots(*shape, squeeze=False)


def _save(fig, out, name, names):
    fig.tight_layout()
    fig.savefig(out / name, dpi=100)
    names.append(name)


def zoomed(ax, t, series, label_unit="cm", scale=100.0):
    """Plot ``series`` ({label: values [m]}) against ``t`` in ``label_unit`` with the y range of
    the tracking after the start-up (t > LATER); the start-up's peak is written in the panel."""
    late = t > LATER
    hi = 0.0
    for label, v in series.items():
        ax.plot(t, scale * v, lw=0.8, label=label)
        if np.any(late):
            hi = max(hi, float(np.max(np.abs(scale * v[late]))))
    if hi > 0:
        ax.set_ylim(-1.15 * hi, 1.15 * hi)
    early = ~late
    if np.any(early):
        peak = max(float(np.max(np.abs(scale * v[early]))) for v in series.values())
        if peak > 1.15 * hi:
            ax.axvspan(0, LATER, color="0.92", zorder=0)
            ax.text(0.01, 0.97, f"start-up (t < {LATER:g} s) clipped: peak {peak:.3g} {label_unit}",
                    transform=ax.transAxes, va="top", fontsize=7)
    ax.axhline(0, color="k", lw=0.4)
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=7, loc="lower right")


def _path(ax, ref, runs, body=True):
    ax.plot(ref["planner.x_d"], ref["planner.y_d"], **REF)
    for label, col, style in runs:
        ax.plot(col["plant.x_h"], col["plant.y_h"], style, lw=1.0, zorder=3,
                label=f"{label} drive unit")
        if body:
            ax.plot(col["plant.x_b"], col["plant.y_b"], style, lw=0.6, alpha=0.5, zorder=2,
                    ls=":", label=f"{label} body (rear axle)")
    ax.set_aspect("equal", "datalim")
    ax.set(xlabel="x [m]", ylabel="y [m]")
    ax.legend(fontsize=7)


def write_figures(results, curves, error, out):
    """Write every figure into ``out``; return their names."""
    names = []
    err_col = "planner.e_gui" if error == "guidance" else "tracker.e"
    for c in curves:
        i = CURVE_INDEX[c]
        lpc, pid = results[("main", c, "lpc")]["columns"], results[("main", c, "pid")]["columns"]
        # Figures 10-12: path and errors
        fig, ax = _fig(2, 2, size=(13, 9))
        _path(ax[0, 0], lpc, [("LPC", lpc, "C0"), ("PID", pid, "C3")], body=False)
        ax[0, 0].set_title(f"Fig. {FIG_NO['path'][i]}: {c}, path of the drive unit")
        for j, (comp, title) in enumerate((("tracker.e_x", "x error of the controlled point"),
                                           ("tracker.e_y", "y error of the controlled point"),
                                           ("planner.e_gui", "guidance error (signed distance from the path)"))):
            a = ax.flat[1 + j]
            zoomed(a, lpc["time"], {"LPC": lpc[comp], "PID": pid[comp]})
            a.set(ylabel=f"{comp.split('.')[1]} [cm]", title=title)
        _save(fig, out, f"fig{FIG_NO['path'][i]}_{c}_path_errors.png", names)
        # Figures 13-15: dynamics
        fig, ax = _fig(3, 1, size=(9, 8))
        for lab, col in (("LPC", lpc), ("PID", pid)):
            ax[0, 0].plot(col["time"], col["plant.phi_h_dot"], lw=0.8, label=lab)
            ax[1, 0].plot(col["time"], col["plant.a_lat"], lw=0.8, label=lab)
            ax[2, 0].plot(col["time"], col["plant.V_h"], lw=0.8, label=f"V_h {lab}")
        ax[2, 0].plot(lpc["time"], lpc["planner.v_refd"], "k--", lw=0.8, label="v_refd")
        ax[0, 0].set(ylabel="yaw rate [rad/s]", title=f"Fig. {FIG_NO['dynamics'][i]}: {c}, dynamics")
        ax[1, 0].set(ylabel="lateral acc. [m/s²]")
        ax[2, 0].set(ylabel="speed [m/s]", xlabel="time [s]")
        for a in ax.flat:
            a.legend(fontsize=7)
        _save(fig, out, f"fig{FIG_NO['dynamics'][i]}_{c}_dynamics.png", names)
        # Figures 16-18: K sensitivity from an off-path start
        fig, ax = _fig(1, 2, size=(12, 4.5))
        ref = results[("ksens", c, K_VALUES[0])]["columns"]
        ax[0, 0].plot(ref["planner.x_d"], ref["planner.y_d"], **REF)
        for k in K_VALUES:
            col = results[("ksens", c, k)]["columns"]
            ax[0, 0].plot(col["plant.x_h"], col["plant.y_h"], lw=0.9, zorder=3, label=f"K = {k}")
            ax[0, 1].semilogy(col["time"], np.maximum(np.abs(col[err_col]), 1e-7), lw=0.9,
                              label=f"K = {k}")
        ax[0, 0].set_aspect("equal", "datalim")
        ax[0, 0].set(xlabel="x [m]", ylabel="y [m]",
                     title=f"Fig. {FIG_NO['ksens'][i]}: {c}, start {OFF_PATH_START[c]}")
        ax[0, 1].set(xlabel="time [s]", ylabel=f"|{error} error| [m]", title="LPC, log scale")
        ax[0, 0].legend(fontsize=8)
        ax[0, 1].legend(fontsize=8)
        _save(fig, out, f"fig{FIG_NO['ksens'][i]}_{c}_k_sensitivity.png", names)
        # Figures 7-9: a poorly tuned PID loses the track
        poor = results[("poor", c)]
        col = poor["columns"]
        fig, ax = _fig(1, 2, size=(12, 4.5))
        _path(ax[0, 0], lpc, [("poorly tuned PID", col, "C3")])
        ax[0, 0].set_title(f"Fig. {FIG_NO['poor'][i]}: {c}, {poor['reason']} at {poor['t_end']:g} s")
        ax[0, 1].plot(col["time"], np.abs(col[err_col]), "C3", label=f"|{error} error|")
        ax[0, 1].axhline(E_MAX, color="k", ls=":", label=f"e_MAX = {E_MAX:g} m")
        ax[0, 1].set(xlabel="time [s]", ylabel="[m]", title="error")
        ax[0, 1].legend(fontsize=8)
        _save(fig, out, f"fig{FIG_NO['poor'][i]}_{c}_poor_pid.png", names)
        # the tricycle form with the steering limit, in the style of Figures 10-12
        tri = results[("steer", c, "lpc-tricycle", True, 1)]
        col = tri["columns"]
        fig, ax = _fig(1, 3, size=(16, 4.8))
        _path(ax[0, 0], col, [("tricycle LPC", col, "C2")])
        ax[0, 0].set_title(f"Fig. {FIG_NO['path'][i]}t: {c}, tricycle form, |gamma| <= 90°: "
                           f"{tri['reason']}")
        zoomed(ax[0, 1], col["time"], {"e_x": col["tracker.e_x"], "e_y": col["tracker.e_y"]})
        ax[0, 1].set(ylabel="[cm]", title="x, y error of the body's controlled point")
        zoomed(ax[0, 2], col["time"], {"guidance": col["planner.e_gui"]})
        ax[0, 2].set(ylabel="[cm]", title="guidance error of the body's controlled point")
        _save(fig, out, f"fig{FIG_NO['path'][i]}t_{c}_tricycle.png", names)
    # the Lyapunov function
    fig, ax = _fig(1, 1, size=(9, 4))
    for c in curves:
        col = results[("main", c, "lpc")]["columns"]
        ax[0, 0].semilogy(col["time"], np.maximum(col["tracker.V"], 1e-16), lw=0.8, label=c)
    ax[0, 0].set(xlabel="time [s]", ylabel="V = |he|²/2 [m²]", title="Lyapunov function (34), LPC")
    ax[0, 0].legend(fontsize=8)
    _save(fig, out, "lyapunov.png", names)
    # steering angle of both forms with and without the limit
    fig, ax = _fig(2, len(curves), size=(5 * len(curves), 8))
    for i, c in enumerate(curves):
        ref = results[("main", c, "lpc")]["columns"]
        ax[0, i].plot(ref["planner.x_d"], ref["planner.y_d"], **REF)
        for ctrl, style, name in (("lpc", "C3", "differential"), ("lpc-tricycle", "C2", "tricycle")):
            r = results[("steer", c, ctrl, True, 1 if ctrl == "lpc-tricycle" else None)]
            col = r["columns"]
            ax[0, i].plot(col["plant.x_h"], col["plant.y_h"], style, lw=1, zorder=3,
                          label=f"{name}: {r['reason']} at {r['t_end']:g} s")
            for limited, ls in ((False, ":"), (True, "-")):
                rr = results[("steer", c, ctrl, limited, 1 if ctrl == "lpc-tricycle" else None)]
                ax[1, i].plot(rr["columns"]["time"], np.degrees(rr["columns"]["plant.gamma"]),
                              style, ls=ls, lw=0.8,
                              label=f"{name}, {'±90°' if limited else 'no limit'}")
        ax[0, i].set_aspect("equal", "datalim")
        ax[0, i].set(title=f"{c}: drive unit, |gamma| <= 90°", xlabel="x [m]", ylabel="y [m]")
        ax[0, i].legend(fontsize=7)
        ax[1, i].set(xlabel="time [s]", ylabel="gamma [deg]", title="steering angle",
                     ylim=(-200, 200))
        ax[1, i].legend(fontsize=7)
    _save(fig, out, "steering_limit.png", names)
    return names
