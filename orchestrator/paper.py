"""``python -m orchestrator paper``: regenerate ``results/paper/`` — Table 3, Figures 7-18
in the spirit of the paper's, and REPORT.md saying which claims this reproduction confirms.

Every number comes from runs of the FMUs through the master, like any other run. The
tuned gains are read from ``gains/tuned.toml`` (``--gains`` to choose another set).
"""

import csv
import io
import json
import math
import sys
import time

import numpy as np

from .paths import RESULTS_DIR
from .system import E_MAX, TRAJECTORIES, check_trajectories

PAPER_DIR = RESULTS_DIR / "paper"
CURVES = tuple(TRAJECTORIES)
CONTROLLERS = ("lpc", "pid")
METRICS = ("MAE", "RMSE", "ME", "STD", "MAX", "YAR")
TABLE_METRICS = ("MAE", "RMSE", "STD", "MAX")
# The paper's Table 3 (MODEL.md). Units are not printed; the 40 cm loss threshold suggests cm.
PAPER_TABLE3 = {  # [cm]
    "circle": {"lpc": {"MAE": 0.2, "RMSE": 0.279, "STD": 0.35, "MAX": 1.17},
               "pid": {"MAE": 0.57, "RMSE": 0.79, "STD": 1.02, "MAX": 2.45}},
    "ellipse": {"lpc": {"MAE": 0.4, "RMSE": 0.54, "STD": 0.62, "MAX": 2.22},
                "pid": {"MAE": 1.15, "RMSE": 1.56, "STD": 2.01, "MAX": 6.44}},
    "lemniscate": {"lpc": {"MAE": 0.04, "RMSE": 0.0542, "STD": 0.058, "MAX": 1.83},
                   "pid": {"MAE": 0.175, "RMSE": 0.24, "STD": 0.28, "MAX": 2.085}},
}
OFF_PATH_START = {"circle": (0.3, 0.0), "ellipse": (0.7, 0.0), "lemniscate": (1.2, 0.0)}  # [m]
K_VALUES = (0.5, 1.0, 1.5)  # [1/s] Figures 16-18
POOR_PID = {"Kp": 10.0, "Ki": 0.0, "Kd": 0.0}  # Figures 7-9: proportional only, far too low
GAMMA_LIMIT = math.pi / 2  # [rad] steering-limit finding of MODEL.md

def system_for(trajectory, controller="lpc", gains="tuned", parameters=None, monitor=True,
               **options):
    """The System a ``run`` with these options would simulate (the configuration layer).
    ``monitor=False`` switches the track-loss stop off (off-path starts begin beyond e_MAX)."""
    from .config import make_system
    if not monitor:
        options["e_max"] = math.inf
    return make_system(trajectory, controller=controller, gains=gains, parameters=parameters,
                       **options)


def simulate_quiet(system):
    """One run and its metrics; a run stopped by Ctrl-C/SIGTERM stops the whole command."""
    from .master import simulate
    from .metrics import result_metrics
    r = simulate(system)
    if r.reason == "interrupted":
        raise KeyboardInterrupt
    return r, result_metrics(r)


class Job:
    """One run of the paper: a label, its System, and what is kept of the result."""

    def __init__(self, key, system, keep=("planner.x_d", "planner.y_d", "plant.x_h", "plant.y_h",
                                          "tracker.e", "tracker.e_x", "tracker.e_y", "tracker.V",
                                          "plant.phi_h_dot", "plant.a_lat", "plant.V_h",
                                          "planner.v_refd", "tracker.u", "plant.gamma")):
        self.key, self.system, self.keep = key, system, keep

    def run(self):
        r, m = simulate_quiet(self.system)
        cols = {c: r.column(c).copy() for c in self.keep if c in r.columns}
        cols["time"] = r.column("time").copy()
        return {"key": self.key, "metrics": m, "completed": r.completed, "reason": r.reason,
                "message": r.message, "t_end": r.t_end, "wall": r.wall_loop,
                "parameters": r.parameters, "columns": cols}


def jobs(curves, gains):
    out = []
    for c in curves:
        for ctrl in CONTROLLERS:
            out.append(Job(("main", c, ctrl), system_for(c, ctrl, gains)))
        x0, y0 = OFF_PATH_START[c]
        for k in K_VALUES:
            out.append(Job(("ksens", c, k), system_for(
                c, "lpc", gains, {"tracker.K": k, "plant.x0": x0, "plant.y0": y0},
                monitor=False)))
        out.append(Job(("poor", c, "pid"), system_for(
            c, "pid", gains, {f"tracker.{n}": v for n, v in POOR_PID.items()})))
        out.append(Job(("steer", c, "lpc"), system_for(
            c, "lpc", gains, {"plant.gamma_max": GAMMA_LIMIT, "plant.gamma_min": -GAMMA_LIMIT})))
    return out


def improvement(lpc, pid):
    """LPC's improvement over the PID [%]: (PID - LPC) / PID * 100."""
    return 100.0 * (pid - lpc) / pid if pid else float("nan")


def table3_rows(results, curves):
    rows = []
    for c in curves:
        lpc = results[("main", c, "lpc")]
        pid = results[("main", c, "pid")]
        row = {"trajectory": c, "lpc_completed": lpc["completed"], "pid_completed": pid["completed"]}
        for m in METRICS:
            row[f"{m}_lpc_cm"] = 100.0 * lpc["metrics"][m] if m != "YAR" else lpc["metrics"][m]
            row[f"{m}_pid_cm"] = 100.0 * pid["metrics"][m] if m != "YAR" else pid["metrics"][m]
            row[f"{m}_improvement_pct"] = improvement(lpc["metrics"][m], pid["metrics"][m])
            paper = PAPER_TABLE3[c]
            if m in TABLE_METRICS:
                row[f"{m}_lpc_paper_cm"] = paper["lpc"][m]
                row[f"{m}_pid_paper_cm"] = paper["pid"][m]
                row[f"{m}_improvement_paper_pct"] = improvement(paper["lpc"][m], paper["pid"][m])
        rows.append(row)
    return rows


def write_table3(rows, out):
    fields = list(rows[0])
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    (out / "table3.csv").write_text(buf.getvalue())
    lines = ["| Trajectory | Metric | LPC (this) | PID (this) | LPC better by | LPC (paper) | PID (paper) | paper: LPC better by |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for m in METRICS:
            unit = "rad/s" if m == "YAR" else "cm"
            this = f"{r[f'{m}_lpc_cm']:.4g} | {r[f'{m}_pid_cm']:.4g} | {r[f'{m}_improvement_pct']:.1f} %"
            if m in TABLE_METRICS:
                paper = (f"{r[f'{m}_lpc_paper_cm']:g} | {r[f'{m}_pid_paper_cm']:g} | "
                         f"{r[f'{m}_improvement_paper_pct']:.1f} %")
            else:
                paper = "— | — | —"
            lines.append(f"| {r['trajectory']} | {m} [{unit}] | {this} | {paper} |")
    (out / "table3.md").write_text(
        "# Table 3: this reproduction next to the paper\n\nErrors in cm (the paper prints no "
        "units; its 40 cm loss threshold suggests cm), YAR in rad/s. ME equals MAE because the "
        "tracking error e is a distance (>= 0).\n\n" + "\n".join(lines) + "\n")


def _plots(results, curves, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        names.append(name)

    for i, c in enumerate(curves):
        fig_no = {"circle": 10, "ellipse": 11, "lemniscate": 12}[c]
        lpc, pid = results[("main", c, "lpc")]["columns"], results[("main", c, "pid")]["columns"]
        fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
        ax[0].plot(lpc["planner.x_d"], lpc["planner.y_d"], "k--", lw=1, label="reference")
        ax[0].plot(lpc["plant.x_h"], lpc["plant.y_h"], lw=1, label="LPC")
        ax[0].plot(pid["plant.x_h"], pid["plant.y_h"], lw=1, label="PID")
        ax[0].set_aspect("equal", "datalim")
        ax[0].set(xlabel="x [m]", ylabel="y [m]", title=f"Fig. {fig_no}: {c}, path")
        ax[0].legend(fontsize=8)
        for j, comp in ((1, "e_x"), (2, "e_y")):
            ax[j].plot(lpc["time"], lpc[f"tracker.{comp}"], lw=0.8, label="LPC")
            ax[j].plot(pid["time"], pid[f"tracker.{comp}"], lw=0.8, label="PID")
            ax[j].set(xlabel="time [s]", ylabel=f"{comp} [m]", title=f"{comp} of the controlled point")
            ax[j].legend(fontsize=8)
        save(fig, f"fig{fig_no}_{c}_path_errors.png")
        fig_no = {"circle": 13, "ellipse": 14, "lemniscate": 15}[c]
        fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        for lab, col in (("LPC", lpc), ("PID", pid)):
            ax[0].plot(col["time"], col["plant.phi_h_dot"], lw=0.8, label=lab)
            ax[1].plot(col["time"], col["plant.a_lat"], lw=0.8, label=lab)
            ax[2].plot(col["time"], col["plant.V_h"], lw=0.8, label=f"V_h {lab}")
        ax[2].plot(lpc["time"], lpc["planner.v_refd"], "k--", lw=0.8, label="v_refd")
        ax[0].set(ylabel="yaw rate [rad/s]", title=f"Fig. {fig_no}: {c}, dynamics")
        ax[1].set(ylabel="lateral acc. [m/s²]")
        ax[2].set(ylabel="speed [m/s]", xlabel="time [s]")
        for a in ax:
            a.legend(fontsize=7)
        save(fig, f"fig{fig_no}_{c}_dynamics.png")
        fig_no = {"circle": 16, "ellipse": 17, "lemniscate": 18}[c]
        fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
        ref = results[("ksens", c, K_VALUES[0])]["columns"]
        ax[0].plot(ref["planner.x_d"], ref["planner.y_d"], "k--", lw=1, label="reference")
        for k in K_VALUES:
            col = results[("ksens", c, k)]["columns"]
            ax[0].plot(col["plant.x_h"], col["plant.y_h"], lw=0.9, label=f"K = {k}")
            ax[1].plot(col["time"], col["tracker.e"], lw=0.9, label=f"K = {k}")
        ax[0].set_aspect("equal", "datalim")
        ax[0].set(xlabel="x [m]", ylabel="y [m]", title=f"Fig. {fig_no}: {c}, start {OFF_PATH_START[c]}")
        ax[1].set(xlabel="time [s]", ylabel="e [m]", yscale="log", title="tracking error, LPC")
        ax[0].legend(fontsize=8)
        ax[1].legend(fontsize=8)
        save(fig, f"fig{fig_no}_{c}_k_sensitivity.png")
        fig_no = {"circle": 7, "ellipse": 8, "lemniscate": 9}[c]
        poor = results[("poor", c, "pid")]
        col = poor["columns"]
        fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
        ax[0].plot(lpc["planner.x_d"], lpc["planner.y_d"], "k--", lw=1, label="reference")
        ax[0].plot(col["plant.x_h"], col["plant.y_h"], "C3", lw=1, label="poorly tuned PID")
        ax[0].set_aspect("equal", "datalim")
        ax[0].set(xlabel="x [m]", ylabel="y [m]", title=f"Fig. {fig_no}: {c}, {poor['reason']} at {poor['t_end']:g} s")
        ax[0].legend(fontsize=8)
        ax[1].plot(col["time"], col["tracker.e"], "C3")
        ax[1].axhline(E_MAX, color="k", ls=":", label="e_MAX = 0.40 m")
        ax[1].set(xlabel="time [s]", ylabel="e [m]", title="tracking error")
        ax[1].legend(fontsize=8)
        save(fig, f"fig{fig_no}_{c}_poor_pid.png")
    fig, ax = plt.subplots(figsize=(9, 4))
    for c in curves:
        col = results[("main", c, "lpc")]["columns"]
        ax.semilogy(col["time"], np.maximum(col["tracker.V"], 1e-16), lw=0.8, label=c)
    ax.set(xlabel="time [s]", ylabel="V = |he|²/2 [m²]", title="Lyapunov function (34), LPC")
    ax.legend(fontsize=8)
    save(fig, "lyapunov.png")
    fig, ax = plt.subplots(2, len(curves), figsize=(5 * len(curves), 8), squeeze=False)
    for i, c in enumerate(curves):
        s = results[("steer", c, "lpc")]
        col, ref = s["columns"], results[("main", c, "lpc")]["columns"]
        ax[0, i].plot(ref["planner.x_d"], ref["planner.y_d"], "k--", lw=1, label="reference")
        ax[0, i].plot(col["plant.x_h"], col["plant.y_h"], "C3", lw=1, label="|gamma| <= 90°")
        ax[0, i].set_aspect("equal", "datalim")
        ax[0, i].set(title=f"{c}: {s['reason']} at {s['t_end']:g} s", xlabel="x [m]", ylabel="y [m]")
        ax[0, i].legend(fontsize=8)
        ax[1, i].plot(ref["time"], np.degrees(ref["plant.gamma"]), lw=0.8, label="no limit")
        ax[1, i].plot(col["time"], np.degrees(col["plant.gamma"]), lw=0.8, label="±90°")
        ax[1, i].set(xlabel="time [s]", ylabel="gamma [deg]", title="steering angle")
        ax[1, i].legend(fontsize=8)
    save(fig, "steering_limit.png")
    return names


def lyapunov_stats(col, h):
    """Where V(t) increases: fraction of steps, the largest rise, and when."""
    V = col["tracker.V"]
    dV = np.diff(V)
    up = dV > 0
    t = col["time"][1:]
    acc = np.diff(col["planner.v_refd"]) > 0
    late = t > 5.0
    return {"up_when_accelerating": float(np.mean(up[late & acc])) if np.any(late & acc) else float("nan"),
            "up_when_decelerating": float(np.mean(up[late & ~acc])) if np.any(late & ~acc) else float("nan"),
            "fraction_increasing": float(np.mean(up)),
            "fraction_increasing_after_5s": float(np.mean(up[t > 5.0])) if np.any(t > 5.0) else float("nan"),
            "largest_increase_m2": float(dV.max()) if dV.size else 0.0,
            "largest_increase_at_s": float(t[int(np.argmax(dV))]) if dV.size else 0.0,
            "V_start_m2": float(V[0]), "V_end_m2": float(V[-1]), "V_max_after_5s_m2":
                float(V[col["time"] > 5.0].max()) if np.any(col["time"] > 5.0) else float("nan")}


def settle_time(col, tol=0.01):
    """First time after which e stays below ``tol`` [m] (inf if never)."""
    e, t = col["tracker.e"], col["time"]
    above = np.flatnonzero(e >= tol)
    if above.size == 0:
        return 0.0
    if above[-1] == len(e) - 1:
        return math.inf
    return float(t[above[-1] + 1])


def _verdict(ok):
    return "**confirmed**" if ok else "**not confirmed**"


def report(results, curves, rows, gains_path, wall):
    from .results import versions
    by = {r["trajectory"]: r for r in rows}
    L = ["# Reproduction report", "",
         "Generated by `python -m orchestrator paper` from runs of the FMUs through this project's "
         "master (Gauss-Seidel in Figure 2 order, 1 ms communication step, 40 s). Numbers in cm "
         "unless stated. Tables: [table3.md](table3.md); figures next to this file.", ""]
    L += ["## Claims of the paper", ""]
    all_better = all(by[c][f"{m}_improvement_pct"] > 0 for c in curves for m in TABLE_METRICS)
    L.append(f"1. *LPC better than PID on every metric and curve*: {_verdict(all_better)}.")
    for c in curves:
        r = by[c]
        parts = ", ".join(f"{m} {r[f'{m}_lpc_cm']:.3g} vs {r[f'{m}_pid_cm']:.3g} "
                          f"({r[f'{m}_improvement_pct']:+.0f} %)" for m in TABLE_METRICS)
        L.append(f"   - {c}: LPC vs PID {parts}; PID completed: {r['pid_completed']}.")
    if len(curves) == 3:
        for ctrl in CONTROLLERS:
            maes = {c: by[c][f"MAE_{ctrl}_cm"] for c in curves}
            smallest = min(maes, key=maes.get)
            L.append(f"2{'a' if ctrl == 'lpc' else 'b'}. *Lemniscate has the smallest errors* "
                     f"({ctrl.upper()}): {_verdict(smallest == 'lemniscate')} — MAE "
                     + ", ".join(f"{c} {v:.3g}" for c, v in maes.items()) + ".")
    if "ellipse" in curves:
        imp = by["ellipse"]["MAE_improvement_pct"]
        L.append(f"3. *Ellipse: LPC improves MAE by about 65 %*: {_verdict(abs(imp - 65) <= 15)} — "
                 f"this reproduction {imp:.1f} %, the paper's own Table 3 "
                 f"{by['ellipse']['MAE_improvement_paper_pct']:.1f} %.")
    L.append("4. *Larger K converges faster with less stationary error* (Figures 16-18, off-path "
             "starts " + ", ".join(f"{c} {OFF_PATH_START[c]}" for c in curves) + "):")
    ok4 = True
    for c in curves:
        st = [settle_time(results[("ksens", c, k)]["columns"]) for k in K_VALUES]
        mae_late = [float(np.mean(results[("ksens", c, k)]["columns"]["tracker.e"][
            results[("ksens", c, k)]["columns"]["time"] > 20.0])) * 100 for k in K_VALUES]
        ok = all(a >= b for a, b in zip(st, st[1:])) and all(a >= b for a, b in zip(mae_late, mae_late[1:]))
        ok4 &= ok
        L.append(f"   - {c}: time to stay within 1 cm " + ", ".join(
            f"K={k}: {s:.2f} s" for k, s in zip(K_VALUES, st)) + "; mean e after 20 s " + ", ".join(
            f"K={k}: {m:.3g}" for k, m in zip(K_VALUES, mae_late)) + f" → {_verdict(ok)}.")
    L.append(f"   Overall: {_verdict(ok4)}.")
    L.append("5. *The Lyapunov function decreases* (34):")
    for c in curves:
        s = lyapunov_stats(results[("main", c, "lpc")]["columns"], 1e-3)
        L.append(f"   - {c}: V from {s['V_start_m2']:.3g} to {s['V_end_m2']:.3g} m²; it rises on "
                 f"{100 * s['fraction_increasing']:.1f} % of the steps ({100 * s['fraction_increasing_after_5s']:.1f} % "
                 f"after 5 s), at most by {s['largest_increase_m2']:.3g} m² (t = {s['largest_increase_at_s']:.3f} s); "
                 f"after 5 s it rises on {100 * s['up_when_accelerating']:.0f} % of the steps where v_refd "
                 f"accelerates and {100 * s['up_when_decelerating']:.0f} % where it decelerates.")
    L += ["   The proof of (33)-(35) assumes the wheels follow u, w exactly. Here the PI loops and "
          "the plant's inertia lag the commands and the tracker reads the pose one step late (12), "
          "so V is not monotone: it rises mostly while v_refd accelerates (the lag grows; numbers "
          "above) and in the start-up while the drive unit turns from heading 0 to the curve's "
          "tangent. Between those episodes it decays; V stays small (it never approaches "
          "e_MAX²/2 = 0.08 m²). "
          "**Partly confirmed**: bounded and decaying on average, not monotone.", ""]
    L += ["## Poorly tuned PID (Figures 7-9)", "",
          f"PID with Kp = {POOR_PID['Kp']}, Ki = {POOR_PID['Ki']}, Kd = {POOR_PID['Kd']} "
          "(`scenarios/pid_poor_lemniscate.toml` for the lemniscate):"]
    for c in curves:
        p = results[("poor", c, "pid")]
        L.append(f"- {c}: {p['reason']} at t = {p['t_end']:g} s ({p['message'] or 'no message'}).")
    L += ["", "## Steering limit (MODEL.md finding)", "",
          "A tricycle whose drive unit is L_b = 1.0 m ahead of the rear axle turns its drive unit "
          "on a steady radius of at least L_b/sin(gamma_max): **1.00 m for |gamma| <= 90°**. The "
          "paper's circle (0.7 m), ellipse (smallest radius of curvature 0.35 m) and lemniscate "
          "(0.75 m at its ends) are all tighter somewhere. Runs with gamma clamped to ±90° as in "
          "Algorithm 1:", "",
          "| curve | max abs(gamma), no limit | outcome with ±90° | t_end [s] | MAE [cm] | MAX [cm] |",
          "|---|---|---|---|---|---|"]
    for c in curves:
        s = results[("steer", c, "lpc")]
        gmax = float(np.max(np.abs(results[("main", c, "lpc")]["columns"]["plant.gamma"])))
        L.append(f"| {c} | {math.degrees(gmax):.1f}° | {s['reason']} | {s['t_end']:g} | "
                 f"{100 * s['metrics']['MAE']:.3g} | {100 * s['metrics']['MAX']:.3g} |")
    wound = [c for c in curves
             if np.max(np.abs(results[("main", c, "lpc")]["columns"]["plant.gamma"])) > 2 * math.pi]
    if wound:
        L += ["", f"Without a limit, on the {', '.join(wound)} gamma grows without bound: the drive "
              "unit turns round and round relative to the body, which is the cable winding that "
              "constraint (9) exists to prevent."]
    L += ["", "Where the curve is tighter than 1 m only on short arcs (the ellipse's and the "
          "lemniscate's ends), the clamped vehicle runs wide there and catches up, so the error "
          "grows but the track may be kept; on the circle, tighter than 1 m everywhere, no steady "
          "state exists. The paper's small errors on all three curves imply that its steering "
          "limit never binds; the default here is no limit (±INF). See steering_limit.png.", ""]
    p = results[("main", curves[0], "lpc")]["parameters"]
    L += ["## Parameters the paper does not state, and the values used", "",
          "| parameter | value | note |", "|---|---|---|",
          f"| air density rho_air | {p['plant']['rho_air']} kg/m³ | standard air |",
          f"| frontal area S_agv | {p['plant']['S_agv']} m² | drag ~0.06 N at 1 m/s, negligible |",
          f"| sign regularisation v_eps | {p['plant']['v_eps']} m/s | tanh(v/v_eps) on linear speeds |",
          f"| plant internal step dt_max | {p['plant']['dt_max']} s | RK4 |",
          f"| steering limits gamma_min, gamma_max | {p['plant']['gamma_min']}, {p['plant']['gamma_max']} rad | see above |",
          f"| speed-profile frequency omega_v | {p['planner']['omega_v']:.6g} rad/s | 2π/10 |",
          f"| LPC offset a | {p['tracker']['a']} m | paper prints 0.08 cm |",
          f"| LPC gain K | {p['tracker']['K']} 1/s | paper prefers k > 1 |",
          f"| PI gains Kp, Ki | {p['pi_left']['Kp']}, {p['pi_left']['Ki']} | gains file {gains_path} |",
          "| control period | 0.001 s | communication step of the master |",
          "| initial pose | planner's first point, heading 0 rad | paper: 'the AGV needs to be aligned' |",
          "| PID error and output | signed lateral error of the controlled point → w; u = v_refd | MODEL.md |",
          ""]
    pid_g = {c: results[("main", c, "pid")]["parameters"]["tracker"] for c in curves}
    L += ["PID gains used: " + "; ".join(
        f"{c} Kp {g['Kp']:.4g}, Ki {g['Ki']:.4g}, Kd {g['Kd']:.4g}" for c, g in pid_g.items()) + ".", ""]
    L += ["## Where this reproduction disagrees with the paper", "",
          "The absolute errors differ from Table 3: they depend on parameters the paper does not "
          "state (PI gains, omega_v, the regularisation, the PID structure), and Table 3's units are "
          "not printed. The comparison is therefore made on the relations the paper claims, above.",
          "", "## Provenance", "",
          f"Wall time {wall:.0f} s. Versions: " + ", ".join(
              f"{k} {v}" for k, v in versions().items()) + ".", ""]
    return "\n".join(L)


def run_paper(curves=None, gains="tuned", out=None, progress=True):
    """Run every job of the reproduction and write ``out`` atomically.

    Parameters
    ----------
    curves : sequence of str, optional
        Trajectories (default all three).
    gains : str
        Gains file for the PID and PI controllers (``tuned``, ``paper`` or a path).
    out : path, optional
        Output directory (new, empty or an earlier result; default ``results/paper``).
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    tuple
        ``(rows, results, wall, out)``: Table 3 rows, every job's result, the wall time
        [s] and the directory written.
    """
    from . import build as B
    from .files import atomic_dir, check_output_dir
    from .gains import load_gains
    curves = check_trajectories(curves) if curves else CURVES
    out = check_output_dir(out if out is not None else PAPER_DIR)
    B.ensure_built(log=lambda m: print(m, file=sys.stderr))
    t0 = time.perf_counter()
    todo = jobs(curves, gains)
    results = {}
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(todo), desc="paper runs", unit="run", file=sys.stderr)
    try:
        for j in todo:
            results[j.key] = j.run()
            if bar:
                bar.set_postfix_str("/".join(str(k) for k in j.key[1:]))
                bar.update()
    finally:
        if bar:
            bar.close()
    rows = table3_rows(results, curves)
    with atomic_dir(out) as tmp:
        write_table3(rows, tmp)
        _plots(results, curves, tmp)
        wall = time.perf_counter() - t0
        (tmp / "REPORT.md").write_text(report(results, curves, rows, load_gains(gains)["path"], wall))
        summary = {"runs": {"/".join(str(k) for k in key): {kk: r[kk] for kk in
                                                           ("metrics", "completed", "reason", "t_end")}
                            for key, r in results.items()}}
        (tmp / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    return rows, results, time.perf_counter() - t0, out
