"""The figures of ``results/paper/`` (in the spirit of the paper's Figures 7-18) from the job
results of :mod:`orchestrator.reports.paper.jobs`, with the conventions of :mod:`orchestrator.outputs.plots`
(reference under the path, body path, error panels scaled to the tracking after the
start-up); track-loss plots carry the e_MAX line, K-sensitivity errors are on a log scale.
"""

from dataclasses import dataclass, field

import numpy as np

from orchestrator.cosim.system import E_MAX
from orchestrator.defaults import ERRORS as ERROR_COLUMN  # error definition -> recorded column
from orchestrator.outputs.plots import REF, figure, path, save, zoomed
from orchestrator.reports.paper.jobs import K_VALUES, OFF_PATH_START

FIG_NO = {"path": (10, 11, 12), "dynamics": (13, 14, 15), "ksens": (16, 17, 18), "poor": (7, 8, 9)}
CURVE_INDEX = {"circle": 0, "ellipse": 1, "lemniscate": 2}


def _fig(*shape, size):
    return figure(*shape, size)


def _save(fig, out, name, names):
    save(fig, out / name)
    names.append(name)


@dataclass
class _Figures:
    """What every figure of :func:`write_figures` reads (the job results, the error
    definition and its column) and where it goes (``out``, the names written so far)."""
    results: dict
    error: str
    out: object
    names: list = field(default_factory=list)

    @property
    def err_col(self):
        return ERROR_COLUMN[self.error]

    def main(self, c):
        """The LPC's and the PID's columns of curve ``c``'s main runs."""
        return self.results[("main", c, "lpc")]["columns"], self.results[("main", c, "pid")]["columns"]


def write_figures(results, curves, error, out):
    """Write every figure into ``out``; return their names."""
    p = _Figures(results, error, out)
    for c in curves:
        for draw in (_path_errors, _dynamics, _k_sensitivity, _poor_pid, _tricycle):
            draw(p, c)
    _lyapunov(p, curves)
    _steering_limit(p, curves)
    return p.names


def _path_errors(p, c):
    """Figures 10-12: the path and the errors, each controller's at its own scale."""
    i = CURVE_INDEX[c]
    lpc, pid = p.main(c)
    fig, ax = _fig(2, 2, size=(13, 9))
    path(ax[0, 0], lpc, [("LPC", lpc, "C0"), ("PID", pid, "C3")], body=False)
    ax[0, 0].set_title(f"Fig. {FIG_NO['path'][i]}: {c}, path of the drive unit")
    for a, col, name in ((ax[0, 1], lpc, "LPC"), (ax[1, 0], pid, "PID")):
        zoomed(a, col["time"], {"e_x": col["tracker.e_x"], "e_y": col["tracker.e_y"],
                                "guidance": col["planner.e_gui"]})
        a.set(ylabel="[cm]", title=f"{name}: x, y error (to hd(t)) and guidance error")
    for col, name, style in ((lpc, "LPC", "C0"), (pid, "PID", "C3")):
        ax[1, 1].semilogy(col["time"], np.maximum(np.abs(col[p.err_col]), 1e-7), style,
                          lw=0.7, label=name)
    ax[1, 1].set(xlabel="time [s]", ylabel=f"|{p.error} error| [m]", title="both, log scale")
    ax[1, 1].legend(fontsize=8)
    _save(fig, p.out, f"fig{FIG_NO['path'][i]}_{c}_path_errors.png", p.names)


def _dynamics(p, c):
    """Figures 13-15: yaw rate, lateral acceleration and speed."""
    i = CURVE_INDEX[c]
    lpc, pid = p.main(c)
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
    _save(fig, p.out, f"fig{FIG_NO['dynamics'][i]}_{c}_dynamics.png", p.names)


def _k_sensitivity(p, c):
    """Figures 16-18: the K sensitivity from an off-path start."""
    i = CURVE_INDEX[c]
    fig, ax = _fig(1, 2, size=(12, 4.5))
    ref = p.results[("ksens", c, K_VALUES[0])]["columns"]
    ax[0, 0].plot(ref["planner.x_d"], ref["planner.y_d"], **REF)
    for k in K_VALUES:
        col = p.results[("ksens", c, k)]["columns"]
        ax[0, 0].plot(col["plant.x_h"], col["plant.y_h"], lw=0.9, zorder=3, label=f"K = {k}")
        ax[0, 1].semilogy(col["time"], np.maximum(np.abs(col[p.err_col]), 1e-7), lw=0.9,
                          label=f"K = {k}")
    ax[0, 0].set_aspect("equal", "datalim")
    ax[0, 0].set(xlabel="x [m]", ylabel="y [m]",
                 title=f"Fig. {FIG_NO['ksens'][i]}: {c}, start {OFF_PATH_START[c]}")
    ax[0, 1].set(xlabel="time [s]", ylabel=f"|{p.error} error| [m]", title="LPC, log scale")
    ax[0, 0].legend(fontsize=8)
    ax[0, 1].legend(fontsize=8)
    _save(fig, p.out, f"fig{FIG_NO['ksens'][i]}_{c}_k_sensitivity.png", p.names)


def _poor_pid(p, c):
    """Figures 7-9: a poorly tuned PID loses the track."""
    i = CURVE_INDEX[c]
    lpc, _ = p.main(c)
    poor = p.results[("poor", c)]
    col = poor["columns"]
    fig, ax = _fig(1, 2, size=(12, 4.5))
    path(ax[0, 0], lpc, [("poorly tuned PID", col, "C3")])
    ax[0, 0].set_title(f"Fig. {FIG_NO['poor'][i]}: {c}, {poor['reason']} at {poor['t_end']:g} s")
    ax[0, 1].plot(col["time"], np.abs(col[p.err_col]), "C3", label=f"|{p.error} error|")
    ax[0, 1].axhline(E_MAX, color="k", ls=":", label=f"e_MAX = {E_MAX:g} m")
    ax[0, 1].set(xlabel="time [s]", ylabel="[m]", title="error")
    ax[0, 1].legend(fontsize=8)
    _save(fig, p.out, f"fig{FIG_NO['poor'][i]}_{c}_poor_pid.png", p.names)


def _tricycle(p, c):
    """The tricycle form with the steering limit, in the style of Figures 10-12."""
    i = CURVE_INDEX[c]
    tri = p.results[("steer", c, "lpc-tricycle", True, 1)]
    col = tri["columns"]
    fig, ax = _fig(1, 3, size=(16, 4.8))
    path(ax[0, 0], col, [("tricycle LPC", col, "C2")])
    ax[0, 0].set_title(f"Fig. {FIG_NO['path'][i]}t: {c}, tricycle form, |gamma| <= 90°: "
                       f"{tri['reason']}")
    zoomed(ax[0, 1], col["time"], {"e_x": col["tracker.e_x"], "e_y": col["tracker.e_y"]})
    ax[0, 1].set(ylabel="[cm]", title="x, y error of the body's controlled point")
    zoomed(ax[0, 2], col["time"], {"guidance": col["planner.e_gui"]})
    ax[0, 2].set(ylabel="[cm]", title="guidance error of the body's controlled point")
    _save(fig, p.out, f"fig{FIG_NO['path'][i]}t_{c}_tricycle.png", p.names)


def _lyapunov(p, curves):
    """The Lyapunov function (34) of the LPC on every curve."""
    fig, ax = _fig(1, 1, size=(9, 4))
    for c in curves:
        col = p.results[("main", c, "lpc")]["columns"]
        ax[0, 0].semilogy(col["time"], np.maximum(col["tracker.V"], 1e-16), lw=0.8, label=c)
    ax[0, 0].set(xlabel="time [s]", ylabel="V = |he|²/2 [m²]", title="Lyapunov function (34), LPC")
    ax[0, 0].legend(fontsize=8)
    _save(fig, p.out, "lyapunov.png", p.names)


def _steering_limit(p, curves):
    """The steering angle of both forms with and without the limit."""
    fig, ax = _fig(2, len(curves), size=(5 * len(curves), 8))
    for i, c in enumerate(curves):
        ref = p.results[("main", c, "lpc")]["columns"]
        ax[0, i].plot(ref["planner.x_d"], ref["planner.y_d"], **REF)
        for ctrl, style, name in (("lpc", "C3", "differential"), ("lpc-tricycle", "C2", "tricycle")):
            r = p.results[("steer", c, ctrl, True, 1 if ctrl == "lpc-tricycle" else None)]
            col = r["columns"]
            ax[0, i].plot(col["plant.x_h"], col["plant.y_h"], style, lw=1, zorder=3,
                          label=f"{name}: {r['reason']} at {r['t_end']:g} s")
            for limited, ls in ((False, ":"), (True, "-")):
                rr = p.results[("steer", c, ctrl, limited, 1 if ctrl == "lpc-tricycle" else None)]
                ax[1, i].plot(rr["columns"]["time"], np.degrees(rr["columns"]["plant.gamma"]),
                              style, ls=ls, lw=0.8,
                              label=f"{name}, {'±90°' if limited else 'no limit'}")
        ax[0, i].set_aspect("equal", "datalim")
        ax[0, i].set(title=f"{c}: drive unit, |gamma| <= 90°", xlabel="x [m]", ylabel="y [m]")
        ax[0, i].legend(fontsize=7)
        ax[1, i].set(xlabel="time [s]", ylabel="gamma [deg]", title="steering angle",
                     ylim=(-200, 200))
        ax[1, i].legend(fontsize=7)
    _save(fig, p.out, "steering_limit.png", p.names)
