"""``python -m orchestrator studies``: the studies the paper leaves for future work.

- coupling: communication step 0.5, 1, 2, 5, 10 ms, Gauss-Seidel vs Jacobi, LPC on the
  three curves: the error and whether the loop stays stable;
- friction: Monte-Carlo over F_sw, F_vw, C_roll, F_sh, F_vh within +-50 % of their nominal
  values (Table 1, read from the plant FMU's model description), uniform, fixed seed, the
  same samples for both controllers: LPC vs PID error distributions, run through
  :mod:`orchestrator.tuning.evaluators` (Dask, like the GA tuning).

:func:`run_studies` computes the rows; :mod:`orchestrator.reports.studies_report` turns them into
``results/studies/`` (STUDIES.md with verdicts computed from the numbers, CSV, plots,
study.json), written atomically.
"""

import time

import numpy as np

from orchestrator.cosim.system import COUPLINGS, TRAJECTORIES, check_trajectories
from orchestrator.errors import ConfigError
from orchestrator.paths import RESULTS_DIR

STUDIES_DIR = RESULTS_DIR / "studies"
STUDIES = ("coupling", "friction")
STEPS_MS = (0.5, 1.0, 2.0, 5.0, 10.0)  # [ms]
FRICTION = ("F_sw", "F_vw", "C_roll", "F_sh", "F_vh")  # plant parameters varied
SPREAD = 0.5  # +-50 %
DEFAULT_SAMPLES = 200
DEFAULT_SEED = 2024


def nominal_friction(system):
    """The plant's nominal friction coefficients: its parameters as configured, else the
    FMU's start values (Table 1)."""
    from orchestrator.cosim.fmi import FmuFile
    from orchestrator.cosim.system import parameter_value
    plant = system.components["plant"]
    files = {"plant": FmuFile(plant.fmu)}
    return {k: float(parameter_value(system, files, f"plant.{k}")) for k in FRICTION}


def friction_samples(nominal, n, seed=DEFAULT_SEED):
    """``n`` parameter sets, each coefficient uniform in nominal*(1 +- SPREAD)."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(1.0 - SPREAD, 1.0 + SPREAD, size=(n, len(nominal)))
    return [{k: float(v * f) for (k, v), f in zip(nominal.items(), row)} for row in u]


def mc_task(system, overrides):
    """One Monte-Carlo sample (an evaluator task): the run with plant parameter
    ``overrides``; returns its metrics for each error definition, over the whole run and
    after the start-up (``<definition>-late``: t > metrics.STARTUP), and its outcome."""
    from orchestrator.cosim.master import simulate
    from orchestrator.outputs.metrics import all_metrics, late_metrics
    system.components["plant"].parameters.update(overrides)
    r = simulate(system, warm=True)  # restored initialised FMUs: orchestrator.cosim.warm
    if r.reason == "interrupted":
        raise KeyboardInterrupt
    errors = all_metrics(r)
    errors.update({f"{name}-late": late_metrics(r, name) for name in list(errors)})
    return {"errors": errors, "reason": r.reason, "t_end": r.t_end}


def _metrics_cm(metrics):
    return {f"{k}_cm" if k != "YAR" else k: (100 * v if k != "YAR" else v)
            for k, v in metrics.items()}


def coupling_study(curves, options, progress, rows=None):
    from orchestrator.api import simulate
    from orchestrator.outputs.metrics import error_of, late_metrics
    from orchestrator.reports.studies_report import yaw_time_constant
    rows = [] if rows is None else rows  # filled in place: an interruption keeps each run
    for c in curves:
        for coupling in COUPLINGS:
            for ms in STEPS_MS:
                run = simulate(c, controller="lpc", step=ms * 1e-3, coupling=coupling, build=False,
                               **options)
                if run.reason == "interrupted":
                    raise KeyboardInterrupt
                rows.append({"trajectory": c, "coupling": coupling, "step_ms": ms,
                             "completed": run.completed, "reason": run.reason, "t_end": run.t_end,
                             "error": error_of(run.result),
                             "tau_ms": 1e3 * yaw_time_constant(run.parameters),
                             **_metrics_cm({k: run.metrics[k] for k in ("MAE", "MAX")}),
                             "late_MAE_cm": 100 * late_metrics(run.result)["MAE"],
                             "wall_s": run.result.wall_loop})
                progress()
    return rows


def friction_study(curves, options, samples, seed, *, workers, scheduler, progress, security=None,
                   rows=None):
    from orchestrator.config import make_system
    from orchestrator.defaults import ERRORS
    from orchestrator.tuning.evaluators import evaluator
    rows = [] if rows is None else rows  # filled in place, one finished batch at a time
    for c in curves:
        for ctrl in ("lpc", "pid"):
            system = make_system(c, controller=ctrl, **options)
            params = friction_samples(nominal_friction(system), samples, seed)
            ev = evaluator(system, mc_task, workers, scheduler, security=security)
            try:
                outs = ev(params)
            finally:
                ev.close()
            for i, out in enumerate(outs):
                row = {"trajectory": c, "controller": ctrl, "sample": i, **params[i],
                       "reason": out["reason"], "t_end": out["t_end"]}
                for name in (*ERRORS, *(f"{e}-late" for e in ERRORS)):
                    for k, v in _metrics_cm(out["errors"].get(name, {})).items():
                        row[f"{name}_{k}"] = v
                rows.append(row)
            progress(samples)
    return rows


def studies_command(curves, studies, samples, seed, options, out):
    """The command line that runs these studies again (what PARTIAL.md advises)."""
    from orchestrator.reports.studies_partial import rerun_command
    args = []
    if set(studies) != set(STUDIES):
        args += [w for s in STUDIES if s in studies for w in ("--study", s)]
    if list(curves) != list(TRAJECTORIES):
        args += [w for c in curves for w in ("--only", c)]
    if samples != DEFAULT_SAMPLES:
        args += ["--samples", str(samples)]
    if seed != DEFAULT_SEED:
        args += ["--seed", str(seed)]
    args += [w for k in ("gains", "fmus") if options.get(k) for w in (f"--{k}", options[k])]
    return rerun_command(args, out, STUDIES_DIR)


def run_studies(curves=tuple(TRAJECTORIES), studies=STUDIES, samples=DEFAULT_SAMPLES,
                seed=DEFAULT_SEED, workers=None, scheduler=None, *, security=None, out=None,
                progress=True, **options):
    """Run the studies and write ``out`` (default ``results/studies``); return the meta dict.

    Parameters
    ----------
    curves : sequence of str
        Trajectories (default all three).
    studies : sequence of str
        ``coupling`` and/or ``friction``.
    samples : int
        Monte-Carlo samples per controller and curve.
    seed : int
        Seed of the friction samples.
    workers : int, optional
        Local Dask workers for the Monte-Carlo (default one per core; 0 = in this process).
    scheduler : str, optional
        ``tcp://`` or ``tls://`` address of an existing Dask scheduler.
    security : distributed.Security, optional
        Dask's TLS settings for a ``tls://`` scheduler.
    out : path, optional
        Output directory (new, empty or an earlier result; default ``results/studies``).
    progress : bool
        Show a progress bar on stderr.
    **options
        Keywords of :func:`orchestrator.config.make_system` (``gains``, ``start``, ...)
        applied to every run.

    Returns
    -------
    dict
        What ``study.json`` records: settings, wall time, versions.
    """
    from orchestrator.building import build as fmu_build
    from orchestrator.files import check_output_dir
    from orchestrator.outputs.results import versions
    from orchestrator.paths import relative
    from orchestrator.reports.studies_report import write_outputs
    versions()  # the commit and the tree's state as the studies start (cached for the process)
    curves = check_trajectories(curves)
    for s in studies:
        if s not in STUDIES:
            raise ConfigError(f"unknown study {s!r}; allowed: {', '.join(STUDIES)}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"samples must be an integer >= 1, got {samples!r}")
    from orchestrator.tuning.evaluators import check_scheduler
    check_scheduler(scheduler, security=security)
    out = check_output_dir(out if out is not None else STUDIES_DIR, kind="studies")
    from orchestrator.reports.studies_partial import keeping_finished, partial_dir
    partial = partial_dir(out)  # where an interruption keeps the finished runs
    fmu_build.ensure_built()
    t0 = time.perf_counter()
    total = (len(curves) * len(COUPLINGS) * len(STEPS_MS) if "coupling" in studies else 0) + \
            (len(curves) * 2 * samples if "friction" in studies else 0)
    import sys

    from tqdm import tqdm
    bar = tqdm(total=total, desc="studies", unit="run", file=sys.stderr, disable=not progress)
    pieces = {s: [] for s in STUDIES if s in studies}
    coupling_rows, friction_rows = pieces.get("coupling", []), pieces.get("friction", [])
    with keeping_finished(out, partial, pieces, total,
                          studies_command(curves, studies, samples, seed, options, out)) as keeper:
        try:
            if "coupling" in studies:
                coupling_study(curves, options, bar.update, rows=coupling_rows)
            if "friction" in studies:
                friction_study(curves, options, samples, seed, workers=workers, scheduler=scheduler,
                               progress=bar.update, security=security, rows=friction_rows)
        finally:
            bar.close()
        meta = {"curves": list(curves), "samples": samples, "seed": seed,
                "options": {k: relative(v) if k == "gains" else v for k, v in options.items()},
                "studies": sorted(studies), "spread": SPREAD, "friction": list(FRICTION),
                "wall_s": time.perf_counter() - t0, "versions": versions()}
        keeper.write(write_outputs, out, coupling_rows, friction_rows, meta)
    return meta
