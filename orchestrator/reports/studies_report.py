"""``results/studies/``: STUDIES.md, CSV tables, plots and study.json from the rows of
:mod:`orchestrator.reports.studies`. Every verdict in STUDIES.md is computed from the numbers
printed beside it (the functions ``*_verdict`` below, tested with altered numbers)."""

import json
import math

import numpy as np

from orchestrator.defaults import ERRORS
from orchestrator.files import atomic_dir
from orchestrator.outputs.metrics import STARTUP
from orchestrator.outputs.results import jsonable

INSENSITIVE = 0.05  # a spread of the MAE below 5 % of its median counts as insensitive


def _late(x):
    """A late metric's cell: a dash where the run ended before the start-up did (NaN)."""
    return "—" if math.isnan(x) else f"{x:.4g}"


def yaw_time_constant(parameters):
    """tau = 2 I_h R_h / (Kp L_h^2) [s] of the sampled PI yaw loop, from a run's parameters
    (docs/choices.md, "Coupling and the PI gains")."""
    p, pi = parameters["plant"], parameters["pi_left"]
    return 2.0 * p["I_h"] * p["R_h"] / (pi["Kp"] * p["L_h"] ** 2)


def stable_bound(coupling, tau):
    """The largest stable communication step [s]: 2 tau in Gauss-Seidel, tau in Jacobi."""
    return 2.0 * tau if coupling == "gs" else tau


def coupling_verdict(rows):
    """``(agree, disagree)``: the rows whose outcome (finished or not) the bound h < 2 tau
    (Gauss-Seidel) / h < tau (Jacobi) predicts, and those it does not."""
    agree, disagree = [], []
    for r in rows:
        predicted = r["step_ms"] * 1e-3 < stable_bound(r["coupling"], r["tau_ms"] * 1e-3)
        (agree if predicted == (r["reason"] == "finished") else disagree).append(r)
    return agree, disagree


def friction_verdict(lpc, pid):
    """Sentences about two MAE samples [cm] of the same friction draws: whether the worst LPC
    sample beats the best PID sample, and each controller's spread against INSENSITIVE."""
    lpc, pid = np.asarray(lpc, float), np.asarray(pid, float)
    if lpc.max() < pid.min():
        order = (f"the worst LPC sample (MAE {lpc.max():.4g} cm) is better than the best PID "
                 f"sample ({pid.min():.4g} cm)")
    elif pid.max() < lpc.min():
        order = (f"the worst PID sample (MAE {pid.max():.4g} cm) is better than the best LPC "
                 f"sample ({lpc.min():.4g} cm)")
    else:
        better = float(np.mean(lpc < pid))
        order = (f"the samples overlap (LPC {lpc.min():.4g}-{lpc.max():.4g} cm, PID "
                 f"{pid.min():.4g}-{pid.max():.4g} cm); the LPC is better on "
                 f"{100 * better:.0f} % of the paired draws")
    parts = []
    for name, v in (("LPC", lpc), ("PID", pid)):
        spread = (v.max() - v.min()) / np.median(v)
        word = "insensitive" if spread < INSENSITIVE else "sensitive"
        parts.append(f"{name} MAE spread {100 * spread:.2g} % of its median: {word} "
                     f"(threshold {100 * INSENSITIVE:.0f} %)")
    return order + "; " + "; ".join(parts)


def _percentiles(values):
    v = np.asarray(values, dtype=float)
    return {p: float(np.percentile(v, p)) for p in (5, 25, 50, 75, 95)}


def _coupling_section(tmp, rows, Figure):
    import pandas as pd
    df = pd.DataFrame(rows)
    df.to_csv(tmp / "coupling.csv", index=False, float_format="%.6g")
    tau = rows[0]["tau_ms"]
    md = ["## Co-simulation coupling (LPC)", "",
          f"Communication step h and coupling. The sampled PI yaw loop has tau = 2 I_h R_h/(Kp "
          f"L_h^2) = {tau:.3g} ms with the PI gains used: in Gauss-Seidel order it is stable "
          f"for h < 2 tau = {2 * tau:.3g} ms, in Jacobi coupling (the plant also reads the "
          f"torque one step late) only for h < tau = {tau:.3g} ms.", "",
          "| curve | coupling | h [ms] | outcome | t_end [s] | MAE [cm] | "
          f"MAE t > {STARTUP:g} s [cm] | MAX [cm] | bound predicts |",
          "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        pred = "stable" if r["step_ms"] * 1e-3 < stable_bound(r["coupling"], r["tau_ms"] * 1e-3) \
            else "unstable"
        md.append(f"| {r['trajectory']} | {r['coupling']} | {r['step_ms']:g} | {r['reason']} | "
                  f"{r['t_end']:g} | {r['MAE_cm']:.4g} | {_late(r['late_MAE_cm'])} | "
                  f"{r['MAX_cm']:.4g} | {pred} |")
    agree, disagree = coupling_verdict(rows)
    md += ["", f"The bound predicts the outcome of {len(agree)} of {len(rows)} runs" +
           ("." if not disagree else "; not of: " + ", ".join(
               f"{r['trajectory']} {r['coupling']} {r['step_ms']:g} ms ({r['reason']})"
               for r in disagree) + "."), ""]
    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    for (c, cp), g in df.groupby(["trajectory", "coupling"]):
        ok = g[g["completed"]]
        ax.loglog(ok["step_ms"], ok["MAE_cm"], "o-" if cp == "gs" else "s--", label=f"{c} {cp}")
    ax.set(xlabel="communication step [ms]", ylabel="MAE [cm] (completed runs)",
           title="LPC: MAE vs communication step and coupling")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(tmp / "coupling.png", dpi=100)
    return md


def _friction_section(tmp, rows, meta, Figure):
    import pandas as pd
    df = pd.DataFrame(rows)
    df.to_csv(tmp / "friction_mc.csv", index=False, float_format="%.6g")
    errors = [f"{e}{part}" for e in sorted(ERRORS) for part in ("", "-late")
              if f"{e}{part}_MAE_cm" in df]  # guidance, guidance-late, tracking, tracking-late
    md = ["## Friction robustness (Monte-Carlo)", "",
          f"{meta['samples']} samples per controller and curve, each of "
          f"{', '.join(meta['friction'])} uniform within +-{100 * meta['spread']:.0f} % of its "
          f"nominal value (seed {meta['seed']}; the same samples for both controllers). MAE and "
          f"MAX in cm, for each error definition, over the whole run and over t > {STARTUP:g} s "
          "(\"-late\": the tracking after the start-up).", "",
          "| curve | controller | error | completed | MAE p5 | p25 | p50 | p75 | p95 | MAX p95 |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for (c, ctrl), g in df.groupby(["trajectory", "controller"], sort=False):
        for e in errors:
            p = _percentiles(g[f"{e}_MAE_cm"])
            md.append(f"| {c} | {ctrl} | {e} | {int((g['reason'] == 'finished').sum())}/{len(g)} | "
                      + " | ".join(f"{p[q]:.4g}" for q in (5, 25, 50, 75, 95))
                      + f" | {np.percentile(g[f'{e}_MAX_cm'], 95):.4g} |")
    md.append("")
    for c, g in df.groupby("trajectory", sort=False):
        for e in errors:
            lpc = g[g["controller"] == "lpc"][f"{e}_MAE_cm"]
            pid = g[g["controller"] == "pid"][f"{e}_MAE_cm"]
            if len(lpc) and len(pid):
                md.append(f"- {c}, {e} error: {friction_verdict(lpc, pid)}.")
    md.append("")
    fig = Figure(figsize=(9, 4.5))
    ax = fig.subplots()
    labels, data = [], []
    e = errors[0]
    for (c, ctrl), g in df.groupby(["trajectory", "controller"], sort=False):
        labels.append(f"{c}\n{ctrl}")
        data.append(g[f"{e}_MAE_cm"].to_numpy())
    ax.boxplot(data, tick_labels=labels, whis=(5, 95))
    ax.set(yscale="log", ylabel=f"MAE [cm], {e} error", title="friction +-50 %: MAE distribution")
    fig.tight_layout()
    fig.savefig(tmp / "friction_boxplot.png", dpi=100)
    return md


def write_outputs(out, coupling_rows, friction_rows, meta):
    """Write the studies' directory ``out`` atomically."""
    from matplotlib.figure import Figure
    with atomic_dir(out, "studies") as tmp:
        md = ["# Studies beyond the paper", "",
              "Generated by `python -m orchestrator studies`; every verdict is computed from "
              "the numbers beside it.", ""]
        if coupling_rows:
            md += _coupling_section(tmp, coupling_rows, Figure)
        if friction_rows:
            md += _friction_section(tmp, friction_rows, meta, Figure)
        md += [f"Settings: {json.dumps(meta['options'], sort_keys=True)}. Wall time: "
               f"{meta['wall_s']:.0f} s. Commit {meta['versions']['git_commit']} "
               f"(tree {'dirty' if meta['versions']['git_dirty'] else 'clean'}).", ""]
        (tmp / "STUDIES.md").write_text("\n".join(md))
        (tmp / "study.json").write_text(json.dumps(jsonable(meta), indent=1, sort_keys=True,
                                                   allow_nan=False) + "\n")
