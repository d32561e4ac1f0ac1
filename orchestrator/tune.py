"""GA tuning of the PID tracker gains (fitness (44)) and the PI wheel-speed gains (19).

``python -m orchestrator tune pid --trajectory lemniscate`` and ``tune pi``.

GA library: DEAP. It exposes the operators one by one (tournament selection,
bounded SBX crossover, bounded polynomial mutation), so the paper's MATLAB-style
configuration (elite count, crossover fraction, mutation rate) is a short explicit
loop that is easy to checkpoint after every generation and to resume exactly
(the whole GA state is a population, a ``random`` state and a history);
pymoo's algorithms own their loop and its state.

One generation (defaults are the paper's):
  * the ``ceil(elite*N)`` best individuals pass unchanged (elite 5 % -> 3 of 50);
  * the other ``N - elite`` are tournament-selected (size 3), paired and crossed
    with probability ``crossover`` (0.8, SBX bounded, eta 15), then each mutated
    with probability ``mutation`` (0.2, polynomial bounded, eta 15, each gene with
    probability 0.5) -- DEAP's ``varAnd``;
  * the initial population is uniform random inside the bounds.
Only changed individuals are simulated, and a gene vector already simulated in
this tuning reuses its fitness (the simulation is deterministic). The same seed
gives the same result on any number of workers: every random draw happens in
this process, in the same order, and each fitness depends only on its genes.

Evaluations run through Dask distributed: by default a LocalCluster with one
single-threaded worker process per core, started and stopped by the command;
``--scheduler tcp://HOST:PORT`` uses an existing cluster. The FMU files travel
to the workers as bytes through Dask (scattered once), and each worker writes
them to a private temp dir once. After every generation the state is written
atomically to ``checkpoint.pkl``; ``--resume`` continues from it.

Gains files (TOML) hold ``[pi] Kp, Ki`` and ``[pid.<trajectory>] Kp, Ki, Kd``;
``run --gains tuned`` (default) reads ``gains/tuned.toml``, ``--gains paper``
reads ``gains/paper.toml`` (Table 2; the paper gives no PI gains).
"""

import argparse
import contextlib
import csv
import io
import json
import math
import os
import pickle
import random
import sys
import time
from pathlib import Path

from .errors import AgvCosimError, ConfigError
from .system import RESULTS_DIR, ROOT, TRAJECTORIES

GAINS_DIR = ROOT / "gains"
GAINS_PRESETS = {"tuned": GAINS_DIR / "tuned.toml", "paper": GAINS_DIR / "paper.toml"}
# Default gain bounds [low, high]. PID: Table 2 lies well inside. PI: the sampled yaw
# loop of the wheel-speed PI has the pole 1 - h/tau with tau = 2 I_h R_h/(Kp L_h^2)
# (MODEL.md); Kp <= 150 keeps it at >= -0.02 for h = 1 ms (stable with margin), while
# a free GA drifts to Kp ~ 290 (pole -0.95, on the edge of instability).
DEFAULT_BOUNDS = {
    "pid": {"Kp": (0.0, 200.0), "Ki": (0.0, 500.0), "Kd": (0.0, 10.0)},
    "pi": {"Kp": (1.0, 150.0), "Ki": (0.0, 5000.0)},
}
DEFAULT_GENERATIONS = 10  # one 40 s, population-50 tuning of one curve: ~12 min on 2 workers
DEFAULT_SEED = 1
CONNECT_TIMEOUT = 10.0  # [s] to reach an existing scheduler
ETA = 15.0  # distribution index of SBX crossover and polynomial mutation
GENE_MUTATION = 0.5  # probability that a mutated individual has a given gene perturbed
TOURNAMENT = 3


class ClusterError(AgvCosimError):
    """The Dask cluster could not be reached or lost the work of a generation."""


# --- gains files -----------------------------------------------------------------------

def load_gains(spec):
    """Gains from ``paper``, ``tuned`` or a TOML file path; ConfigError if unreadable."""
    from .system import read_toml
    path = Path(GAINS_PRESETS.get(spec, spec))
    data = read_toml(path, "gains file", " (expected paper, tuned or a TOML file)")
    for key in data:
        if key not in ("pi", "pid"):
            raise ConfigError(f"gains file {path}: unknown table [{key}]; expected [pi] and [pid.<trajectory>]")
    return {"path": str(path), "pi": data.get("pi"), "pid": data.get("pid", {})}


def _numbers(table, names, where):
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table with {', '.join(names)}")
    out = {}
    for n in names:
        v = table.get(n)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{where}.{n} must be a finite number, got {v!r}")
        out[n] = float(v)
    return out


def gains_for_run(args, system, trajectory, controller):
    """The CLI hook: ``--gains`` (default ``tuned``) fills the gains that the scenario and
    ``--set`` left unset. A ``tune pid`` run sets the tracker gains itself."""
    apply_gains(system, getattr(args, "gains", None) or "tuned", trajectory, controller,
                need_pid=getattr(args, "kind", None) != "pid")


def apply_gains(system, spec, trajectory, controller, need_pid=True):
    """Set the tracker (PID) and PI gains of ``system`` from gains ``spec`` (see load_gains),
    keeping any value already set on a component."""
    gains = load_gains(spec)
    path = gains["path"]
    if gains["pi"] is not None:
        pi = _numbers(gains["pi"], ("Kp", "Ki"), f"{path}: [pi]")
        for comp in ("pi_left", "pi_right"):
            if comp in system.components:
                for k, v in pi.items():
                    system.components[comp].parameters.setdefault(k, v)
    if controller != "pid":
        return
    params = system.components["tracker"].parameters
    table = gains["pid"].get(trajectory) if isinstance(gains["pid"], dict) else None
    if table is None:
        if not need_pid or all(k in params for k in ("Kp", "Ki", "Kd")):
            return
        raise ConfigError(f"gains file {path} has no [pid.{trajectory}] table "
                          f"(expected Kp, Ki, Kd for the PID on the {trajectory})")
    for k, v in _numbers(table, ("Kp", "Ki", "Kd"), f"{path}: [pid.{trajectory}]").items():
        params.setdefault(k, v)


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    return json.dumps(str(v))


def format_gains(data, header):
    """TOML text of ``{"pi": {...}, "pid": {curve: {...}}}`` (deterministic order)."""
    lines = [f"# {h}" if h else "#" for h in header] + [""]
    if data.get("pi"):
        lines.append("[pi]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in data["pi"].items()]
        lines.append("")
    for curve in sorted(data.get("pid", {})):
        lines.append(f"[pid.{curve}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in data["pid"][curve].items()]
        lines.append("")
    return "\n".join(lines)


GAINS_HEADER = (
    "Gains tuned by this project's GA (python -m orchestrator tune ...); read by",
    "`python -m orchestrator run` by default (--gains tuned).",
    "[pi]: PI wheel-speed gains Kp [N.m.s/m], Ki [N.m/m], tuned with fitness (19).",
    "[pid.<curve>]: PID tracker (43) gains on e_lat, Kp [rad/(s.m)], Ki [rad/(s2.m)],",
    "Kd [rad/m], tuned with fitness (44). Other keys record how each was obtained.",
)


def merge_gains(path, kind, trajectory, values):
    """Write ``values`` into gains file ``path`` ([pi] or [pid.<trajectory>]), atomically."""
    path = Path(path)
    data = {"pi": None, "pid": {}}
    if path.exists():
        g = load_gains(str(path))
        data["pi"], data["pid"] = g["pi"], dict(g["pid"])
    if kind == "pi":
        data["pi"] = values
    else:
        data["pid"][trajectory] = values
    atomic_write(path, format_gains(data, GAINS_HEADER).encode())


def atomic_write(path, data):
    """Write bytes to ``path`` through a temp file in the same directory and os.replace."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}"
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


# --- GA configuration ------------------------------------------------------------------

def parse_bounds(kind, items):
    """Default bounds updated by ``NAME=LOW:HIGH`` items; ConfigError on bad input."""
    bounds = dict(DEFAULT_BOUNDS[kind])
    for item in items:
        name, eq, rng = item.partition("=")
        name = name.strip()
        lo, colon, hi = rng.partition(":")
        if not eq or not colon:
            raise ConfigError(f"--bounds expects NAME=LOW:HIGH, e.g. Kp=0:100, got {item!r}")
        if name not in bounds:
            raise ConfigError(f"--bounds: unknown gain {name!r} for {kind}; expected one of {', '.join(bounds)}")
        try:
            low, high = float(lo), float(hi)
        except ValueError:
            raise ConfigError(f"--bounds {name}: LOW and HIGH must be numbers, got {rng!r}") from None
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ConfigError(f"--bounds {name}: LOW and HIGH must be finite, got {rng!r}")
        if not low < high:
            raise ConfigError(f"--bounds {name}: expected LOW < HIGH, got low {low:g} and high {high:g}")
        bounds[name] = (low, high)
    return bounds


def ga_config(kind, bounds, population, generations, crossover, mutation, elite, seed):
    """Checked GA settings as a plain dict (stored in the checkpoint)."""
    if isinstance(population, bool) or not isinstance(population, int) or population < 2:
        raise ConfigError(f"population must be an integer >= 2, got {population!r}")
    if isinstance(generations, bool) or not isinstance(generations, int) or generations < 0:
        raise ConfigError(f"generations must be an integer >= 0, got {generations!r}")
    for name, p in (("crossover", crossover), ("mutation", mutation), ("elite", elite)):
        if not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
            raise ConfigError(f"{name} must be a fraction in [0, 1], got {p!r}")
    n_elite = min(population - 1, math.ceil(elite * population - 1e-9))
    return {"kind": kind, "names": list(bounds), "bounds": [list(bounds[n]) for n in bounds],
            "population": population, "generations": generations, "crossover": float(crossover),
            "mutation": float(mutation), "elite": float(elite), "n_elite": n_elite, "seed": seed}


# --- the GA loop -----------------------------------------------------------------------

@contextlib.contextmanager
def _deap_random(rng):
    """Make DEAP's operators draw from ``rng`` for the duration of the GA.

    DEAP calls the ``random`` module's functions; the Dask client's threads draw from
    the same global generator at unpredictable moments, which would make the result
    depend on the cluster. Pointing DEAP's module references at a private
    ``random.Random`` (same API) keeps every GA draw in one seeded stream.
    """
    from deap import algorithms
    from deap.tools import crossover, mutation, selection
    modules = (algorithms, crossover, mutation, selection)
    saved = [m.random for m in modules]
    for m in modules:
        m.random = rng
    try:
        yield
    finally:
        for m, r in zip(modules, saved):
            m.random = r


def _deap():
    from deap import algorithms, base, tools

    class Fitness(base.Fitness):
        weights = (-1.0,)

    class Individual(list):
        def __init__(self, genes):
            super().__init__(genes)
            self.fitness = Fitness()

    return algorithms, base, tools, Individual


def _key(genes):
    return tuple(float(g) for g in genes)


def _stats(fits):
    n = len(fits)
    mean = sum(fits) / n
    return min(fits), mean, math.sqrt(sum((f - mean) ** 2 for f in fits) / n), max(fits)


def run_ga(config, problem, evaluate_batch, checkpoint, resume=False, on_generation=None):
    """Run (or resume) the GA; return the final state dict.

    ``evaluate_batch(list_of_gene_lists) -> list of (fitness, reason, t_end)``.
    ``problem`` (what is simulated) and ``config`` (less ``generations``) must match a
    checkpoint being resumed. The state is written to ``checkpoint`` after every
    generation, including generation 0 (the initial population).
    """
    algorithms, base, tools, Individual = _deap()
    lows = [b[0] for b in config["bounds"]]
    highs = [b[1] for b in config["bounds"]]
    toolbox = base.Toolbox()
    toolbox.register("mate", tools.cxSimulatedBinaryBounded, eta=ETA, low=lows, up=highs)
    toolbox.register("mutate", tools.mutPolynomialBounded, eta=ETA, low=lows, up=highs,
                     indpb=GENE_MUTATION)
    fixed = {k: v for k, v in config.items() if k != "generations"}
    checkpoint = Path(checkpoint)
    rng = random.Random(config["seed"])
    state = {"config": fixed, "problem": problem, "generation": 0, "evaluations": 0,
             "cache": {}, "history": [], "population": []}
    if resume:
        state = load_checkpoint(checkpoint)
        check_resume(state, config, problem, checkpoint)
        rng.setstate(state["random_state"])

    def evaluate(individuals):
        cache = state["cache"]
        todo, seen = [], set()
        for ind in individuals:
            k = _key(ind)
            if k not in cache and k not in seen:
                todo.append(k)
                seen.add(k)
        if todo:
            for k, r in zip(todo, evaluate_batch([list(k) for k in todo])):
                cache[k] = tuple(r)
        state["evaluations"] += len(todo)
        for ind in individuals:
            ind.fitness.values = (cache[_key(ind)][0],)
        return len(todo)

    def record(pop, n_new):
        fits = [ind.fitness.values[0] for ind in pop]
        best = min(range(len(pop)), key=lambda i: (fits[i], i))
        lo, mean, std, hi = _stats(fits)
        row = {"generation": state["generation"], "evaluations": n_new,
               "total_evaluations": state["evaluations"], "best": lo, "mean": mean, "std": std,
               "worst": hi, "completed": sum(1 for ind in pop if state["cache"][_key(ind)][1] == "finished")}
        row.update({f"best_{n}": pop[best][i] for i, n in enumerate(config["names"])})
        state["history"].append(row)
        state["population"] = [list(ind) for ind in pop]
        state["random_state"] = rng.getstate()
        save_checkpoint(checkpoint, state)
        if on_generation:
            on_generation(state)

    with _deap_random(rng):
        _generations(config, state, resume, rng, toolbox, tools, algorithms, Individual,
                     lows, highs, evaluate, record, on_generation)
    return state


def _generations(config, state, resume, rng, toolbox, tools, algorithms, Individual,
                 lows, highs, evaluate, record, on_generation):
    if not resume:
        pop = [Individual([rng.uniform(lo, hi) for lo, hi in zip(lows, highs)])
               for _ in range(config["population"])]
        n_new = evaluate(pop)
        record(pop, n_new)
    else:
        pop = [Individual(g) for g in state["population"]]
        evaluate(pop)  # all cached: restores the fitness values
        if on_generation:
            on_generation(state)
    n, n_elite = config["population"], config["n_elite"]
    while state["generation"] < config["generations"]:
        order = sorted(range(n), key=lambda i: (pop[i].fitness.values[0], i))
        elite = [Individual(pop[i]) for i in order[:n_elite]]
        for e, i in zip(elite, order[:n_elite]):
            e.fitness.values = pop[i].fitness.values
        chosen = tools.selTournament(pop, n - n_elite, tournsize=TOURNAMENT)
        offspring = []
        for ind in chosen:
            c = Individual(ind)
            c.fitness.values = ind.fitness.values
            offspring.append(c)
        offspring = algorithms.varAnd(offspring, toolbox, config["crossover"], config["mutation"])
        changed = [ind for ind in offspring if not ind.fitness.valid]
        state["generation"] += 1
        n_new = evaluate(changed) if changed else 0
        pop = elite + offspring
        record(pop, n_new)


def check_resume(state, config, problem, checkpoint):
    """ConfigError unless the checkpoint was made with the same settings (generations may grow)."""
    fixed = {k: v for k, v in config.items() if k != "generations"}
    if state["config"] != fixed or state["problem"] != problem:
        diff = sorted(k for k in set(fixed) | set(state["config"])
                      if fixed.get(k) != state["config"].get(k))
        diff += sorted(k for k in set(problem) | set(state["problem"])
                       if problem.get(k) != state["problem"].get(k))
        raise ConfigError(f"--resume: checkpoint {checkpoint} was made with other settings "
                          f"({', '.join(diff)} differ); use the same options or drop --resume")


def best_of(state):
    """``(genes_dict, fitness, reason, t_end)`` of the best individual in the final population."""
    cache = state["cache"]
    pop = state["population"]
    i = min(range(len(pop)), key=lambda j: (cache[_key(pop[j])][0], j))
    f, reason, t_end = cache[_key(pop[i])]
    names = state["config"]["names"]
    return dict(zip(names, pop[i])), f, reason, t_end


def save_checkpoint(path, state):
    atomic_write(path, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))


def load_checkpoint(path):
    try:
        with open(path, "rb") as f:
            state = pickle.load(f)
    except FileNotFoundError:
        raise ConfigError(f"--resume: no checkpoint at {path} (run once without --resume)") from None
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ValueError) as exc:
        raise ConfigError(f"--resume: checkpoint {path} is unreadable: {exc}") from None
    if not isinstance(state, dict) or "population" not in state or "random_state" not in state:
        raise ConfigError(f"--resume: {path} is not a tuning checkpoint")
    return state


# --- outputs ---------------------------------------------------------------------------

def history_csv(state):
    rows = state["history"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = list(rows[0])
    w.writerow(cols)
    for r in rows:
        w.writerow([f"{r[c]:.10g}" if isinstance(r[c], float) else r[c] for c in cols])
    return buf.getvalue()


def convergence_plot(state, path, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = state["history"]
    g = [r["generation"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(g, [r["best"] for r in rows], "o-", label="best")
    ax.plot(g, [r["mean"] for r in rows], "s--", label="mean")
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (lower is better)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write(path, buf.getvalue())


# --- evaluation backends ---------------------------------------------------------------

class LocalEvaluator:
    """Evaluations in this process, one after the other (``--workers 0``: tests, debugging)."""

    def __init__(self, shipped, blobs, kind):
        self.shipped, self.blobs, self.kind = shipped, blobs, kind

    def __call__(self, batch):
        from .fitness import evaluate
        return [evaluate(self.shipped, self.blobs, self.kind, g) for g in batch]

    def close(self):
        pass


class DaskEvaluator:
    """Evaluations as Dask tasks, one simulation each, on a local or an existing cluster."""

    RETRIES = 3

    def __init__(self, shipped, blobs, kind, workers=None, scheduler=None,
                 connect_timeout=CONNECT_TIMEOUT):
        import logging
        from distributed import Client, LocalCluster
        self.shipped, self.kind, self.cluster = shipped, kind, None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout=connect_timeout,
                                     set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise ClusterError(f"cannot reach the Dask scheduler at {scheduler} within "
                                   f"{connect_timeout:g} s ({first}); expected a running "
                                   "`dask scheduler` at tcp://HOST:PORT") from None
        else:
            n = workers or os.cpu_count() or 1
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster, set_as_default=False)
        self.n_workers = len(self.client.scheduler_info().get("workers", {}))
        # the FMU files, once, to every worker (no shared filesystem assumed)
        self._raw = blobs
        [self.blobs] = self.client.scatter([blobs], broadcast=True, hash=False)

    def __call__(self, batch):
        """Results of ``batch`` in order. A worker that dies takes its running tasks and
        possibly its copy of the FMU bytes with it: the FMU bytes are scattered again and
        the unfinished evaluations resubmitted (``RETRIES`` times) on the workers left."""
        from .fitness import evaluate
        results = [None] * len(batch)
        todo = list(range(len(batch)))
        for attempt in range(self.RETRIES + 1):
            futures = self.client.map(evaluate, [self.shipped] * len(todo), [self.blobs] * len(todo),
                                      [self.kind] * len(todo), [batch[i] for i in todo], pure=False)
            try:
                for i, r in zip(todo, self.client.gather(futures)):
                    results[i] = r
                return results
            except KeyboardInterrupt:
                self.client.cancel(futures)
                raise
            except Exception as exc:
                left = []
                for i, f in zip(todo, futures):
                    if f.status == "finished":
                        results[i] = f.result()
                    else:
                        left.append(i)
                self.client.cancel(futures)
                text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                if attempt == self.RETRIES or not self._workers():
                    raise ClusterError(f"the cluster lost an evaluation ({len(left)} of "
                                       f"{len(batch)} unfinished, {attempt + 1} attempt(s)): "
                                       f"{type(exc).__name__}: {text}") from None
                print(f"\nwarning: {type(exc).__name__} on the cluster ({text}); resubmitting "
                      f"{len(left)} evaluation(s) on {self._workers()} worker(s)", file=sys.stderr)
                [self.blobs] = self.client.scatter([self._raw], broadcast=True, hash=False)
                todo = left
        raise AssertionError("unreachable")

    def _workers(self):
        try:
            return len(self.client.scheduler_info().get("workers", {}))
        except Exception:
            return 0

    def close(self):
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


# --- the command -----------------------------------------------------------------------

def _problem(system, kind, trajectory, controller, gains):
    """What is simulated, as plain data (stored in the checkpoint, checked on --resume)."""
    return {"kind": kind, "trajectory": trajectory, "controller": controller, "gains": gains,
            "stop": system.stop, "step": system.step, "coupling": system.coupling,
            "parameters": {n: dict(c.parameters) for n, c in system.components.items()},
            "every": {n: c.every for n, c in system.components.items()},
            "fmus": {n: os.path.basename(c.fmu) for n, c in system.components.items()}}


def tune_system(args):
    """The System to tune for parsed ``tune`` options, validated."""
    from . import build as B
    from .cli import _uses_project_fmus, build_system
    from .system import validate
    if args.trajectory not in TRAJECTORIES:
        raise ConfigError(f"unknown trajectory {args.trajectory!r}; allowed: {', '.join(TRAJECTORIES)}")
    if args.kind == "pid":
        if args.controller not in (None, "pid"):
            raise ConfigError(f"tune pid tunes the PID tracker; got --controller {args.controller}")
        args.controller = "pid"
    system = build_system(args, args.trajectory)
    if _uses_project_fmus(system):
        B.ensure_built(log=lambda m: print(m, file=sys.stderr))
    with B.fmu_lock(shared=True):
        validate(system)
    return system


def cmd_tune(args):
    from . import build as B
    from .fitness import pack_fmus
    bounds = parse_bounds(args.kind, args.bounds)
    config = ga_config(args.kind, bounds, args.population, args.generations, args.crossover,
                       args.mutation, args.elite, args.seed)
    system = tune_system(args)
    controller = args.controller or "lpc"
    problem = _problem(system, args.kind, args.trajectory, controller, args.gains)
    label = f"tune-{args.kind}-{args.trajectory}" + ("" if args.kind == "pid" else f"-{controller}")
    out = Path(args.out) if args.out else RESULTS_DIR / label
    checkpoint = out / "checkpoint.pkl"
    if args.resume:  # fail early, before a cluster is started
        check_resume(load_checkpoint(checkpoint), config, problem, checkpoint)
    elif checkpoint.exists() and not args.force:
        raise ConfigError(f"{checkpoint} exists: continue it with --resume or start over with --force")
    if args.workers is not None and args.workers < 0:
        raise ConfigError(f"--workers must be >= 0 (0 = in this process), got {args.workers}")
    with B.fmu_lock(shared=True):
        shipped, blobs = pack_fmus(system)
    t0 = time.perf_counter()
    if args.workers == 0 and not args.scheduler:
        evaluator = LocalEvaluator(shipped, blobs, args.kind)
        where = "this process (no Dask)"
    else:
        evaluator = DaskEvaluator(shipped, blobs, args.kind, args.workers, args.scheduler,
                                  args.connect_timeout)
        where = f"{evaluator.n_workers} Dask worker(s)" + (f" at {args.scheduler}" if args.scheduler else "")
    print(f"{label}: {', '.join(f'{n} in [{lo:g}, {hi:g}]' for n, (lo, hi) in bounds.items())}; "
          f"population {config['population']}, {config['generations']} generations, "
          f"seed {config['seed']}; {system.stop:g} s per run on {where}", file=sys.stderr)
    bar = _progress(config, label)
    try:
        state = run_ga(config, problem, evaluator, checkpoint, resume=args.resume,
                       on_generation=lambda s: _tick(bar, s))
    except KeyboardInterrupt:
        done = _checkpointed(checkpoint)
        print(f"\ninterrupted; {done} checkpointed in {checkpoint}; continue with --resume",
              file=sys.stderr)
        raise
    except ClusterError as exc:
        raise ClusterError(f"{exc}; {_checkpointed(checkpoint)} checkpointed in {checkpoint}, "
                           "continue with --resume") from None
    finally:
        bar.close()
        evaluator.close()
    wall = time.perf_counter() - t0
    genes, f, reason, t_end = best_of(state)
    values = dict(genes)
    values.update({"fitness": f, "reason": reason, "generations": state["generation"],
                   "population": config["population"], "seed": config["seed"],
                   "stop": system.stop, "evaluations": state["evaluations"]})
    atomic_write(out / "history.csv", history_csv(state).encode())
    convergence_plot(state, out / "convergence.png",
                     f"GA {args.kind}, fitness {'(44)' if args.kind == 'pid' else '(19)'}, {args.trajectory}")
    section = "pi" if args.kind == "pi" else f"pid.{args.trajectory}"
    atomic_write(out / "best.toml", format_gains(
        {"pi": values} if args.kind == "pi" else {"pid": {args.trajectory: values}},
        (f"best gains of {label}",)).encode())
    summary = {"label": label, "best": genes, "fitness": f, "reason": reason, "t_end": t_end,
               "wall_time_s": wall, "workers": where, "config": config, "command": sys.argv}
    atomic_write(out / "tune.json", (json.dumps(summary, indent=2, sort_keys=True) + "\n").encode())
    if args.gains_out != "none":
        merge_gains(args.gains_out, args.kind, args.trajectory, values)
    print(f"{label}: best {', '.join(f'{k} = {v:.6g}' for k, v in genes.items())}: fitness {f:.6g} "
          f"({reason} at t = {t_end:g} s); {state['evaluations']} simulations in {wall:.1f} s")
    print(f"  [{section}] written to {args.gains_out if args.gains_out != 'none' else '(not written)'}; "
          f"history, convergence plot and checkpoint in {out}")
    return 0


def _checkpointed(checkpoint):
    try:
        return f"generations 0..{load_checkpoint(checkpoint)['generation']}"
    except ConfigError:
        return "no generation"


def _progress(config, label):
    from tqdm import tqdm
    return tqdm(total=config["generations"] + 1, desc=label, unit="gen", file=sys.stderr,
                dynamic_ncols=True, leave=True)


def _tick(bar, state):
    row = state["history"][-1]
    bar.n = state["generation"] + 1
    bar.set_postfix_str(f"best {row['best']:.4g} mean {row['mean']:.4g}", refresh=False)
    bar.refresh()


def _int(text):
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def _float(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def cmd_bench(args):
    """Fitness evaluations per minute with 1 and 2 (or --workers) Dask workers."""
    from .fitness import pack_fmus
    if args.evaluations < 1 or any(n < 1 for n in args.workers):
        raise ConfigError(f"tune-bench needs --evaluations >= 1 and --workers >= 1, got "
                          f"{args.evaluations} and {args.workers}")
    args.kind, args.controller = "pid", "pid"
    system = tune_system(args)
    from . import build as B
    with B.fmu_lock(shared=True):
        shipped, blobs = pack_fmus(system)
    rng = random.Random(0)
    lows, highs = zip(*DEFAULT_BOUNDS["pid"].values())
    # gains near the tuned ones so that every run completes its full stop time
    base = load_gains(args.gains)["pid"].get(args.trajectory) or {"Kp": 60.0, "Ki": 100.0, "Kd": 1.0}
    batch = [[base["Kp"] * rng.uniform(0.9, 1.1), base["Ki"] * rng.uniform(0.9, 1.1),
              base["Kd"] * rng.uniform(0.9, 1.1)] for _ in range(args.evaluations)]
    rates = {}
    for n in args.workers:
        ev = DaskEvaluator(shipped, blobs, "pid", workers=n)
        try:
            ev(batch[:n])  # warm-up: FMUs written and loaded once per worker
            t0 = time.perf_counter()
            res = ev(batch)
            wall = time.perf_counter() - t0
        finally:
            ev.close()
        done = sum(1 for r in res if r[1] == "finished")
        rates[n] = len(batch) / wall * 60.0
        print(f"{n} worker(s): {len(batch)} evaluations of {system.stop:g} s ({done} completed) "
              f"in {wall:.1f} s: {rates[n]:.1f} evaluations/min")
    if len(rates) > 1:
        lo, hi = min(rates), max(rates)
        print(f"speed-up {hi} vs {lo} worker(s): {rates[hi] / rates[lo]:.2f}x")
    return 0


def register(subparsers):
    from .cli import _add_system_options
    b = subparsers.add_parser(
        "tune-bench", help="fitness evaluations per minute with 1 and 2 Dask workers",
        description="Time a batch of PID fitness evaluations (one closed-loop simulation each) "
                    "on a local Dask cluster with each worker count.")
    b.add_argument("--trajectory", default="lemniscate", help="curve (default lemniscate)")
    b.add_argument("--evaluations", type=_int, default=8, help="evaluations per worker count (default 8)")
    b.add_argument("--workers", type=_int, nargs="+", default=[1, 2], help="worker counts (default 1 2)")
    _add_system_options(b)
    b.set_defaults(func=cmd_bench)
    p = subparsers.add_parser(
        "tune", help="GA tuning of the PID tracker (fitness (44)) or the PI gains (19)",
        description="Tune the PID tracker gains Kp, Ki, Kd on one trajectory with fitness (44), "
                    "or the PI wheel-speed gains Kp, Ki with fitness (19), by a genetic algorithm "
                    "(DEAP) whose fitness evaluations run on Dask workers.")
    p.add_argument("kind", choices=("pid", "pi"), help="pid: tracker gains, (44); pi: wheel-speed gains, (19)")
    p.add_argument("--trajectory", default="lemniscate",
                   help=f"one of {', '.join(TRAJECTORIES)} (default lemniscate)")
    p.add_argument("--generations", type=_int, default=DEFAULT_GENERATIONS,
                   help=f"generations after the initial population (default {DEFAULT_GENERATIONS}: "
                        "about 12 min for one curve with 2 workers)")
    p.add_argument("--population", type=_int, default=50, help="individuals (default 50, the paper's)")
    p.add_argument("--crossover", type=_float, default=0.8, help="crossover fraction (default 0.8)")
    p.add_argument("--mutation", type=_float, default=0.2, help="mutation rate (default 0.2)")
    p.add_argument("--elite", type=_float, default=0.05, help="elite fraction (default 0.05 = 5 %%)")
    p.add_argument("--seed", type=_int, default=DEFAULT_SEED, help=f"random seed (default {DEFAULT_SEED})")
    p.add_argument("--bounds", action="append", default=[], metavar="NAME=LOW:HIGH",
                   help="gain bounds (repeatable); defaults: pid Kp=0:200 Ki=0:500 Kd=0:10, "
                        "pi Kp=1:150 Ki=0:5000")
    p.add_argument("--workers", type=_int, default=None,
                   help="worker processes of the local Dask cluster (default: one per core; "
                        "0 = evaluate in this process without Dask)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="use this existing Dask scheduler")
    p.add_argument("--connect-timeout", type=_float, default=CONNECT_TIMEOUT,
                   help=f"seconds to reach --scheduler (default {CONNECT_TIMEOUT:g})")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pkl")
    p.add_argument("--force", action="store_true", help="start over even if a checkpoint exists")
    p.add_argument("--out", metavar="DIR", help="output directory (default results/tune-<kind>-<trajectory>)")
    p.add_argument("--gains-out", default=str(GAINS_PRESETS["tuned"]), metavar="FILE|none",
                   help="gains file to update with the best gains (default gains/tuned.toml)")
    _add_system_options(p)
    p.set_defaults(func=cmd_tune)
