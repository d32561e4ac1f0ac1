"""Figures of one run in the spirit of the paper's Figures 10-15 (path, errors, yaw rate,
lateral acceleration, longitudinal speed against v_refd), and the drawing conventions the
paper's figures share (:mod:`orchestrator.reports.paper.figures`).

Drawn with matplotlib's object API (no pyplot, no backend selection). The reference is drawn
first, wide and light, so the vehicle's path on top stays visible; the body's (rear axle's)
path is shown beside the drive unit's; error panels are scaled to the tracking after the
start-up, and the start-up's peak is written in the panel.
"""

from collections.abc import Mapping

import numpy as np

from orchestrator.outputs.metrics import STARTUP as LATER  # [s] the end of the start-up

REF = dict(color="0.75", lw=4.0, solid_capstyle="round", zorder=1, label="reference")


def figure(rows, cols, size):
    """A matplotlib Figure and its axes as a 2-D array (no pyplot)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=size)
    return fig, fig.subplots(rows, cols, squeeze=False)


def save(fig, path, dpi=100):
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)


def zoomed(ax, t, series, unit="cm", scale=100.0):
    """Plot ``series`` ({label: values [m]}) against ``t`` in ``unit`` with the y range of the
    tracking after the start-up (t > LATER); a start-up that goes beyond it is shaded and its
    peak written in the panel."""
    late = t > LATER
    hi = 0.0
    for label, v in series.items():
        ax.plot(t, scale * v, lw=0.8, label=label)
        if np.any(late):
            hi = max(hi, float(np.max(np.abs(scale * v[late]))))
    early = ~late
    if hi > 0:
        ax.set_ylim(-1.15 * hi, 1.15 * hi)
        if np.any(early):
            peak = max(float(np.max(np.abs(scale * v[early]))) for v in series.values())
            if peak > 1.15 * hi:
                ax.axvspan(0, LATER, color="0.92", zorder=0)
                ax.text(0.01, 0.97, f"start-up (t < {LATER:g} s) clipped: peak {peak:.3g} {unit}",
                        transform=ax.transAxes, va="top", fontsize=7)
    ax.axhline(0, color="k", lw=0.4)
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=7, loc="lower right")


def path(ax, ref, runs, body=True):
    """The reference path of ``ref`` (columns), then each run's drive-unit path (and body
    path): ``runs`` = [(label, columns, colour)]."""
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


class _Columns(Mapping):
    """A run's columns by name, each read from the recording when first asked for (a long,
    spilled run: only the dozen plotted columns are read, not all of them)."""

    def __init__(self, result):
        self._result, self._read = result, {}

    def __getitem__(self, name):
        if name not in self._read:
            if name not in self._result.columns:
                raise KeyError(name)
            self._read[name] = self._result.column(name)
        return self._read[name]

    def __iter__(self):
        return iter(self._result.columns)

    def __len__(self):
        return len(self._result.columns)


def run_plots(result, out_dir):
    """Write tracking.png and dynamics.png for one run; return the file names."""
    col = _Columns(result)
    t = col["time"]
    label = result_label(result)
    names = []
    fig, ax = figure(1, 3, (16, 4.8))
    path(ax[0, 0], col, [("", col, "C0")])
    ax[0, 0].set_title(f"{label}: path")
    zoomed(ax[0, 1], t, {"e_x": col["tracker.e_x"], "e_y": col["tracker.e_y"]})
    ax[0, 1].set(ylabel="[cm]", title="x, y error of the controlled point")
    if "planner.e_gui" in col:
        zoomed(ax[0, 2], t, {"guidance": col["planner.e_gui"]})
        ax[0, 2].set(ylabel="[cm]", title="guidance error (signed distance from the path)")
    else:
        zoomed(ax[0, 2], t, {"|e|": col["tracker.e"]})
        ax[0, 2].set(ylabel="[cm]", title="tracking error |hd - h|")
    save(fig, out_dir / "tracking.png", dpi=110)
    names.append("tracking.png")
    fig, ax = figure(3, 1, (9, 8))
    ax[0, 0].plot(t, col["plant.phi_h_dot"])
    ax[0, 0].set(ylabel="yaw rate [rad/s]", title=f"{label}: dynamics")
    ax[1, 0].plot(t, col["plant.a_lat"])
    ax[1, 0].set(ylabel="lateral acc. [m/s²]")
    ax[2, 0].plot(t, col["plant.V_h"], label="V_h")
    ax[2, 0].plot(t, col["planner.v_refd"], "k--", lw=0.8, label="v_refd")
    ax[2, 0].set(ylabel="speed [m/s]", xlabel="time [s]")
    ax[2, 0].legend(fontsize=8)
    save(fig, out_dir / "dynamics.png", dpi=110)
    names.append("dynamics.png")
    return names


def result_label(result):
    return getattr(result, "label", "") or "run"
