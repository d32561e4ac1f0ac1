"""GA tuning of the PID tracker gains (fitness (44)) and the PI wheel-speed gains (19).

``tune(kind, trajectory, ...)`` is the library function behind ``python -m orchestrator
tune pid|pi``: it configures the system with :func:`orchestrator.config.make_system`, runs
the GA of :mod:`orchestrator.tuning.ga` with its evaluations on :mod:`orchestrator.tuning.evaluators`
(Dask workers by default), and writes into ``out`` (default ``results/tune-<kind>-<curve>``):
``checkpoint.json`` after every generation, then ``history.csv``, ``convergence.png``,
``best.toml`` and ``tune.json``.

Committed gains are never replaced by surprise: the gains file is written only when
``gains_out`` names one, and then only if the new gains are better (lower fitness) than
the gains already in its table, evaluated on the same problem; ``accept_worse=True``
writes them anyway, saying so. Every output location is checked before the first
evaluation.
"""

import json
import math
import os
import random
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from orchestrator.building import build as fmu_build
from orchestrator.config import make_system
from orchestrator.cosim import fmu_store
from orchestrator.cosim.system import TRAJECTORIES, validate
from orchestrator.errors import ConfigError
from orchestrator.files import atomic_write, check_output_dir, mark, sha256
from orchestrator.outputs.results import command_line, jsonable, versions
from orchestrator.paths import RESULTS_DIR, relative
from orchestrator.signals import deferred_signals
from orchestrator.tuning import ga
from orchestrator.tuning.evaluators import (CONNECT_TIMEOUT, ClusterError, DaskEvaluator,
                                            check_scheduler, evaluator)
from orchestrator.tuning import fitness  # fitness.evaluate_genes: looked up at each call
from orchestrator.tuning.gains import (format_gains, gains_path, load_gains, merge_gains, numbers,
                                       section)

KINDS = ("pid", "pi", "pure-pursuit", "stanley", "lpc", "lpc-tricycle")  # pi: the PI gains;
# else a tracker's, by (44)
TRACKER = "tracker"  # the system's tracker as it is (a replaced one): the parameters bounds names
TRACKER_NAMES = {"pid": "PID", "pure-pursuit": "pure pursuit", "stanley": "Stanley",
                 "lpc": "Lyapunov (differential)", "lpc-tricycle": "Lyapunov (tricycle)"}
OUTPUTS = ("checkpoint.json", "history.csv", "convergence.png", "best.toml", "tune.json")


def _problem(system, kind, trajectory):
    """What is simulated, as plain data (stored in the checkpoint, checked on resume): the
    settings, every parameter, and each FMU file by name and SHA-256."""
    return {"kind": kind, "trajectory": trajectory, "settings": _jsonable(system.settings),
            "stop": system.stop, "step": system.step, "coupling": system.coupling,
            "monitor": list(_jsonable(system.monitor)),
            "parameters": {n: _jsonable(dict(c.parameters)) for n, c in system.components.items()},
            "every": {n: c.every for n, c in system.components.items()},
            "fmus": {n: [os.path.basename(c.fmu), sha256(c.fmu)]
                     for n, c in system.components.items()}}


def _jsonable(x):
    return json.loads(json.dumps(jsonable(x)))


def _check_gains_out(path):
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"--gains-out {path}: is a directory; expected a gains file (TOML)")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"--gains-out {path}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise ConfigError(f"--gains-out {path}: not writable")
    if p.exists():
        load_gains(str(p))  # a file that is not a gains file is refused before any work


def _check_out(out):
    out = check_output_dir(out, kind="tune")
    parent = out.parent
    probe = out if out.is_dir() else parent
    if not probe.exists():
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--out {out}: cannot create it ({exc.strerror})") from None
    if not os.access(probe, os.W_OK):
        raise ConfigError(f"--out {out}: not writable")
    return out


def tune(kind, trajectory="lemniscate", *, out=None, gains_out=None, accept_worse=False,
         resume=False, force=False, workers=None, scheduler=None,
         connect_timeout=None, security=None, bounds=None, population=None, generations=None,
         crossover=None, mutation=None, elite=None, seed=None, progress=True, log=None,
         **system_options):
    """Tune the PID tracker gains (``kind="pid"``, fitness (44)) or the PI gains (``"pi"``,
    fitness (19)) on ``trajectory`` with the GA; return a summary dict.

    Parameters
    ----------
    kind : str
        ``pi`` or a tracker of :data:`KINDS`; or ``tracker``: the parameters ``bounds`` names
        of the system's tracker as configured (e.g. ``replace={"tracker": "my.fmu"}``), by
        fitness (44) with the same GA budget.
    trajectory : str
        ``circle``, ``ellipse`` or ``lemniscate``.
    out : path, optional
        Output directory (default ``results/tune-<kind>-<trajectory>``).
    gains_out : path, optional
        Gains file to update with the best gains if they beat the gains already there:
        ``tuned`` or ``paper`` (the committed files, as for ``gains``) or a path (default:
        write no gains file).
    accept_worse : bool
        Write ``gains_out`` even if the new gains are worse than the ones there.
    resume, force : bool
        Continue from ``out/checkpoint.json``; start over although it exists.
    workers : int, optional
        Local Dask workers (default one per core; 0 = in this process).
    scheduler : str, optional
        ``tcp://`` or ``tls://`` address of an existing Dask scheduler.
    connect_timeout : float, optional
        Seconds to reach ``scheduler`` (default 10).
    security : distributed.Security, optional
        Dask's TLS settings for a ``tls://`` scheduler.
    bounds : mapping, optional
        ``{gain: (low, high)}`` overriding :data:`orchestrator.tuning.ga.DEFAULT_BOUNDS`.
    population, generations, crossover, mutation, elite, seed : optional
        GA settings (defaults :data:`orchestrator.tuning.ga.DEFAULTS`, the paper's where it gives them).
    progress : bool
        Show a progress bar on stderr.
    log : callable, optional
        Receives one-line messages (default: print to stderr).
    **system_options
        Keywords of :func:`orchestrator.config.make_system` (``gains``, ``parameters``,
        ``stop``, ``coupling``, ``e_max``, ...).

    Returns
    -------
    dict
        ``best`` (gain values), ``fitness``, ``reason``, ``t_end``, ``out``,
        ``gains_written`` and the GA ``config``.
    """
    log = log or (lambda m: print(m, file=sys.stderr))
    provenance = _versions()  # the code and tree as the tuning starts
    if kind not in KINDS and kind != TRACKER:
        raise ConfigError(f"unknown tuning kind {kind!r}; allowed: {', '.join(KINDS)}, {TRACKER}")
    if trajectory not in TRAJECTORIES:
        raise ConfigError(f"unknown trajectory {trajectory!r}; allowed: {', '.join(TRAJECTORIES)}")
    s = dict(ga.DEFAULTS)
    s.update({k: v for k, v in (("population", population), ("generations", generations),
                                ("crossover", crossover), ("mutation", mutation),
                                ("elite", elite), ("seed", seed)) if v is not None})
    config = ga.ga_config(kind, ga.parse_bounds(kind, bounds), **s)
    connect_timeout = CONNECT_TIMEOUT if connect_timeout is None else connect_timeout
    check_scheduler(scheduler, connect_timeout, security)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise ConfigError(f"workers must be an integer >= 0 (0 = in this process), got {workers!r}")
    t = _tuning(kind, trajectory, config, out, system_options, log)
    if gains_out is not None:
        gains_out = gains_path(gains_out)  # "tuned", "paper": the committed files, as --gains
        _check_gains_out(gains_out)
    if resume:  # fail early, before a cluster is started
        ga.check_resume(ga.load_checkpoint(t.checkpoint), config, t.problem, t.checkpoint)
    elif t.checkpoint.exists() and not force:
        raise ConfigError(f"{relative(t.checkpoint)} exists: continue it with --resume or start "
                          "over with --force")
    task = _Task(kind, None if kind in ga.DEFAULT_BOUNDS else config["names"])
    t0 = time.perf_counter()
    t.ev = evaluator(t.system, task, workers, scheduler, connect_timeout, security)
    ranges = ", ".join(f"{n} in [{lo:g}, {hi:g}]" for n, (lo, hi) in zip(config["names"], config["bounds"]))
    log(f"{t.label}: {ranges}; "
        f"population {config['population']}, {config['generations']} generations, "
        f"seed {config['seed']}; {t.system.stop:g} s per run on {t.ev.where}")
    best, written = _run(t, resume=resume, progress=progress, gains_out=gains_out,
                         accept_worse=accept_worse)
    with deferred_signals() as stop:  # a signal while the outputs are written waits until
        # they are complete (a second one interrupts them: the checkpoint holds everything)
        summary = _write_outputs(t, best, wall=time.perf_counter() - t0, extra={
            "gains_out": gains_out and relative(gains_out), "gains_written": written,
            "command": command_line(), "versions": provenance})
    if stop[0]:
        log(f"interrupted while writing; {relative(t.out)} was completed first")
        raise KeyboardInterrupt
    return dict(summary, out=t.out, evaluations=best.state["evaluations"])


@dataclass
class _Tuning:
    """What travels together through one tuning: the problem, where it is written, the
    evaluator (once started) and the log."""
    kind: str
    trajectory: str
    label: str
    config: dict
    system: object
    problem: dict
    out: Path
    log: object
    ev: object = None

    @property
    def checkpoint(self):
        return self.out / "checkpoint.json"


@dataclass
class _Best:
    """The GA's best individual (:func:`orchestrator.tuning.ga.best_of`) and its final state."""
    genes: dict
    f: float
    reason: str
    t_end: float
    state: dict


def _tuning(kind, trajectory, config, out, system_options, log):
    """The system to tune (the tracker's genes at the middle of their bounds until the first
    evaluation sets them), built and validated, and its output directory checked."""
    if kind != "pi":
        if kind != TRACKER and system_options.get("controller") not in (None, kind):
            raise ConfigError(f"tune {kind} tunes the {TRACKER_NAMES[kind]} tracker; got controller "
                              f"{system_options['controller']!r}")
        if kind != TRACKER:
            system_options["controller"] = kind
        # every evaluation sets the genes; until then they hold the middle of their bounds
        # (so a gains file without a [pid.<trajectory>] table is no error here)
        start = {f"tracker.{n}": 0.5 * (lo + hi) for n, (lo, hi) in zip(config["names"], config["bounds"])}
        system_options["parameters"] = {**start, **(system_options.get("parameters") or {})}
    system = make_system(trajectory, **system_options)
    if kind != "pi" and not math.isfinite(system.monitor[2]):
        raise ConfigError(f"tune {kind} needs a finite e_max: fitness (44) is MAE/e_MAX")
    _prepare(system, log)
    label = f"tune-{kind}-{trajectory}" + ("" if kind != "pi" else f"-{system.settings['controller']}")
    out = _check_out(Path(out) if out else RESULTS_DIR / label)
    return _Tuning(kind=kind, trajectory=trajectory, label=label, config=config, system=system,
                   problem=_problem(system, kind, trajectory), out=out, log=log)


def _run(t, *, resume, progress, gains_out, accept_worse):
    """Run the GA of ``t`` (checkpointed) and write ``gains_out`` if asked; return the
    :class:`_Best` and what happened to the gains file. The evaluator is closed in any case."""
    bar = _progress(t.config, t.label, progress)
    try:
        t.out.mkdir(parents=True, exist_ok=True)
        mark(t.out, OUTPUTS, "tune")  # a tuning directory: the files below, nothing else
        state = ga.run_ga(t.config, t.problem, t.ev, t.checkpoint, resume=resume,
                          on_generation=lambda st: _tick(bar, st))
        best = _Best(*ga.best_of(state), state)
        written = None
        if gains_out is not None:
            written = _write_gains(t, best, gains_out, accept_worse)
    except KeyboardInterrupt:
        t.log(f"\ninterrupted; {_checkpointed(t.checkpoint)} checkpointed in {relative(t.checkpoint)}; "
              "continue with --resume")
        raise
    except ClusterError as exc:
        raise ClusterError(f"{exc}; {_checkpointed(t.checkpoint)} checkpointed in "
                           f"{relative(t.checkpoint)}, continue with --resume") from None
    finally:
        bar.close()
        t.ev.close()
    return best, written


def _write_outputs(t, best, wall, extra):
    """Write history.csv, convergence.png, best.toml and tune.json; return the summary
    (tune.json's content, ``extra`` included)."""
    values = _record(t, best)
    atomic_write(t.out / "history.csv", ga.history_csv(best.state).encode())
    atomic_write(t.out / "convergence.png", ga.convergence_png(
        best.state, f"GA {t.kind}, fitness {'(19)' if t.kind == 'pi' else '(44)'}, {t.trajectory}"))
    atomic_write(t.out / "best.toml", format_gains(
        {"pi": values} if t.kind == "pi" else {t.kind: {t.trajectory: values}},
        (f"best gains of {t.label}",)).encode())
    summary = {"label": t.label, "best": best.genes, "fitness": best.f, "reason": best.reason,
               "t_end": best.t_end, "wall_time_s": wall, "workers": t.ev.where, "config": t.config,
               "settings": t.problem["settings"], **extra}
    atomic_write(t.out / "tune.json", (json.dumps(jsonable(summary), indent=2, sort_keys=True,
                                                  allow_nan=False) + "\n").encode())
    return summary


class _Task:
    """The evaluation task of one tuning: ``kind`` (and the genes' ``names`` of a kind
    without default bounds) fixed, the genes per item (picklable)."""

    def __init__(self, kind, names=None):
        self.kind, self.names = kind, names

    def __call__(self, system, genes):
        item = (self.kind, genes) if self.names is None else (self.kind, genes, self.names)
        return fitness.evaluate_genes(system, item)


def _prepare(system, log):
    """Build the project's FMUs if the system uses them, and validate it."""
    if fmu_store.uses_project_fmus(system):
        fmu_build.ensure_built(log=log)
    with fmu_store.fmu_lock(shared=True):
        validate(system.copy())  # a copy: links resolved here would pin a linked gene


def _record(t, best):
    values = dict(best.genes)
    values.update({"fitness": best.f, "reason": best.reason, "generations": best.state["generation"],
                   "population": t.config["population"], "seed": t.config["seed"],
                   "stop": t.system.stop, "coupling": t.system.coupling,
                   "bounds": " ".join(f"{n}={lo:g}:{hi:g}" for n, (lo, hi) in
                                      zip(t.config["names"], t.config["bounds"])),
                   "evaluations": best.state["evaluations"]})
    for key in ("start", "error"):
        if key in t.system.settings:
            values[key] = t.system.settings[key]
    return values


def _write_gains(t, best, path, accept_worse):
    """Write the best gains into ``path`` unless the gains there are better on this problem
    (evaluated with the same evaluator); return what happened, for tune.json."""
    old = None
    if gains_path(path).exists():
        table = section(load_gains(str(path)), t.kind, t.trajectory)
        if table is not None:
            old = numbers(table, t.config["names"], f"{path}: [{t.kind}]")
    f = best.f
    if old is not None:
        old_f = t.ev([list(old.values())])[0][0]
        if old_f <= f and not accept_worse:
            t.log(f"kept the gains in {relative(path)}: fitness {old_f:.6g} there vs {f:.6g} "
                  "found now (lower is better); --accept-worse writes the new ones")
            return {"written": False, "old_fitness": old_f, "new_fitness": f}
        if old_f <= f:
            t.log(f"warning: writing gains worse than those in {relative(path)} (fitness "
                  f"{f:.6g} vs {old_f:.6g}), as --accept-worse asks")
    merge_gains(path, t.kind, t.trajectory, _record(t, best))
    return {"written": True, "old_fitness": None if old is None else old_f, "new_fitness": f}


def _versions():
    return versions()


def _checkpointed(checkpoint):
    try:
        return f"generations 0..{ga.load_checkpoint(checkpoint)['generation']}"
    except ConfigError:
        return "no generation"


class _NoBar:
    def close(self):
        pass


def _progress(config, label, show):
    if not show:
        return _NoBar()
    from tqdm import tqdm  # only with a progress bar
    return tqdm(total=config["generations"] + 1, desc=label, unit="gen", file=sys.stderr,
                dynamic_ncols=True, leave=True)


def _tick(bar, state):
    if isinstance(bar, _NoBar):
        return
    row = state["history"][-1]
    bar.n = state["generation"] + 1
    bar.set_postfix_str(f"best {row['best']:.4g} mean {row['mean']:.4g}", refresh=False)
    bar.refresh()


def tune_bench(trajectory="lemniscate", evaluations=8, workers=(1, 2), log=print,
               **system_options):
    """Fitness evaluations per minute of the PID tuning with each number of Dask workers;
    returns ``{workers: evaluations per minute}``."""
    if isinstance(evaluations, bool) or not isinstance(evaluations, int) or evaluations < 1 \
            or not workers or any(isinstance(n, bool) or not isinstance(n, int) or n < 1
                                  for n in workers):
        raise ConfigError(f"tune-bench needs evaluations >= 1 and workers >= 1, got "
                          f"{evaluations} and {list(workers)}")
    system_options["controller"] = "pid"
    system = _make(trajectory, system_options)
    _prepare(system, log)
    rng = random.Random(0)
    # gains near the tuned ones so that every run completes its full stop time
    base = load_gains(system.settings["gains"])["pid"].get(trajectory) or \
        {"Kp": 60.0, "Ki": 100.0, "Kd": 1.0}
    batch = [[base["Kp"] * rng.uniform(0.9, 1.1), base["Ki"] * rng.uniform(0.9, 1.1),
              base["Kd"] * rng.uniform(0.9, 1.1)] for _ in range(evaluations)]
    rates = {}
    for n in workers:
        ev = DaskEvaluator(system, _Task("pid"), workers=n)
        try:
            ev(batch[:n])  # warm-up: FMUs written and loaded once per worker
            t0 = time.perf_counter()
            res = ev(batch)
            wall = time.perf_counter() - t0
        finally:
            ev.close()
        done = sum(1 for r in res if r[1] == "finished")
        rates[n] = len(batch) / wall * 60.0
        log(f"{n} worker(s): {len(batch)} evaluations of {system.stop:g} s ({done} completed) "
            f"in {wall:.1f} s: {rates[n]:.1f} evaluations/min")
    if len(rates) > 1:
        lo, hi = min(rates), max(rates)
        log(f"speed-up {hi} vs {lo} worker(s): {rates[hi] / rates[lo]:.2f}x")
    return rates


def _make(trajectory, system_options):
    return make_system(trajectory, **system_options)
