"""The genetic algorithm of ``tune``: configuration, the generation loop, its checkpoint.

GA library: DEAP. It exposes the operators one by one (tournament selection, bounded SBX
crossover, bounded polynomial mutation), so the paper's MATLAB-style configuration (elite
count, crossover fraction, mutation rate) is a short explicit loop that is easy to
checkpoint after every generation and to resume exactly (the whole GA state is a
population, a ``random`` state and a history); pymoo's algorithms own their loop and state.

One generation (defaults are the paper's: population 50, crossover 0.8, mutation 0.2, elite
5 %, random initial population; the paper gives no number of generations):
  * the ``ceil(elite*N)`` best individuals pass unchanged (elite 5 % -> 3 of 50);
  * the other ``N - elite`` are tournament-selected (size 3), paired and crossed with
    probability ``crossover`` (SBX bounded, eta 15), then each mutated with probability
    ``mutation`` (polynomial bounded, eta 15, each gene with probability 0.5) -- DEAP's
    ``varAnd``;
  * the initial population is uniform random inside the bounds.
Only changed individuals are simulated, and a gene vector already simulated in this tuning
reuses its fitness (the simulation is deterministic). The same seed gives the same result
on any number of workers: every random draw happens in this process, in the same order.

The checkpoint is JSON (data only: loading it cannot run code), written atomically after
every generation; it records the GA settings and the problem, including the SHA-256 of
every FMU file, and a resume with anything different is refused.
"""

import contextlib
import csv
import io
import json
import math
import random
from pathlib import Path

from orchestrator.errors import ConfigError
from orchestrator.files import atomic_write

# Default gain bounds [low, high]. PID: Table 2 lies well inside. PI: the sampled yaw
# loop of the wheel-speed PI has the pole 1 - h/tau with tau = 2 I_h R_h/(Kp L_h^2)
# (docs/choices.md, "Coupling and the PI gains"); Kp <= 150 keeps it at >= -0.02 for h = 1 ms in
# Gauss-Seidel coupling, while a free GA drifts to Kp ~ 290 (pole -0.95, on the edge).
DEFAULT_BOUNDS = {
    # widened (issue #29) from Kp 0:200, Ki 0:500, Kd 0:10, on whose upper edges the tuned
    # gains ended: on the noise-free model (44) improves with the gains up to about 4-8 x those
    "pid": {"Kp": (0.0, 3000.0), "Ki": (0.0, 10000.0), "Kd": (0.0, 100.0)},
    "pi": {"Kp": (1.0, 150.0), "Ki": (0.0, 5000.0)},
    # the geometric trackers (not in the paper): look-ahead 5 cm to 1 m; Stanley's gain up to
    # 200 1/s and its softening speed from 0.1 mm/s (widened, issue #29, from k 0:20 and
    # k_soft 0.01:1, on whose edges the tuned gains ended)
    "pure-pursuit": {"L_ahead": (0.05, 1.0)},
    "stanley": {"k": (0.0, 200.0), "k_soft": (0.0001, 1.0)},
    # the Lyapunov trackers (issue #29: tuned with the PID's budget): the paper's K = 0.5-1.5
    # and the realism study's best nominal 12 lie well inside; the tricycle form's steering
    # loop K_gamma (not in the paper) 3-1000 as in results/paper/tricycle.md
    "lpc": {"K": (0.1, 50.0)},
    "lpc-tricycle": {"K": (0.1, 50.0), "K_gamma": (1.0, 2000.0)},
}
DEFAULTS = {"population": 50, "generations": 10, "crossover": 0.8, "mutation": 0.2,
            "elite": 0.05, "seed": 1}
ETA = 15.0  # distribution index of SBX crossover and polynomial mutation
GENE_MUTATION = 0.5  # probability that a mutated individual has a given gene perturbed
TOURNAMENT = 3
CHECKPOINT_FORMAT = "agv-cosim GA checkpoint 1"


def parse_bounds(kind, items):
    """Default bounds of ``kind`` updated by ``{name: (low, high)}``; ConfigError on bad input.
    A kind without defaults (``tracker``: the parameters of a tracker of the user's own)
    takes the names and bounds of ``items`` as they are, and needs at least one."""
    known = kind in DEFAULT_BOUNDS
    bounds = dict(DEFAULT_BOUNDS.get(kind, {}))
    if not known and not items:
        raise ConfigError(f"tune {kind} needs the bounds of every parameter it tunes, e.g. "
                          "bounds={'K': (0.1, 10)} (--bounds K=0.1:10)")
    for name, rng in (items or {}).items():
        if known and name not in bounds:
            raise ConfigError(f"bounds: unknown gain {name!r} for {kind}; expected one of "
                              f"{', '.join(bounds)}")
        try:
            low, high = (float(x) for x in rng)
        except (TypeError, ValueError):
            raise ConfigError(f"bounds {name}: expected two numbers LOW, HIGH, got {rng!r}") from None
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ConfigError(f"bounds {name}: LOW and HIGH must be finite, got {rng!r}")
        if not low < high:
            raise ConfigError(f"bounds {name}: expected LOW < HIGH, got low {low:g} and high {high:g}")
        bounds[name] = (low, high)
    return bounds


def ga_config(kind, bounds, *, population, generations, crossover, mutation, elite, seed):
    """Checked GA settings as a plain dict (stored in the checkpoint)."""
    for name, v, low in (("population", population, 2), ("generations", generations, 0),
                         ("seed", seed, None)):
        if isinstance(v, bool) or not isinstance(v, int) or (low is not None and v < low):
            raise ConfigError(f"{name} must be an integer" + (f" >= {low}" if low is not None
                                                             else "") + f", got {v!r}")
    for name, p in (("crossover", crossover), ("mutation", mutation), ("elite", elite)):
        if isinstance(p, bool) or not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
            raise ConfigError(f"{name} must be a fraction in [0, 1], got {p!r}")
    n_elite = min(population - 1, math.ceil(elite * population - 1e-9))
    return {"kind": kind, "names": list(bounds), "bounds": [list(bounds[n]) for n in bounds],
            "population": population, "generations": generations, "crossover": float(crossover),
            "mutation": float(mutation), "elite": float(elite), "n_elite": n_elite, "seed": seed}


@contextlib.contextmanager
def _deap_random(rng):
    """Make DEAP's operators draw from ``rng`` for the duration of the GA.

    DEAP calls the ``random`` module's functions; the Dask client's threads draw from the
    same global generator at unpredictable moments, which would make the result depend on
    the cluster. Pointing DEAP's module references at a private ``random.Random`` (same
    API) keeps every GA draw in one seeded stream.
    """
    from deap import algorithms  # DEAP only when a GA runs (start-up time of every command)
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
    from deap import algorithms, base, tools  # as in _deap_random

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
    mean = math.fsum(fits) / n  # correctly rounded: the same on every CPython (3.12 changed sum)
    return min(fits), mean, math.sqrt(math.fsum((f - mean) ** 2 for f in fits) / n), max(fits)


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
        if not resume:
            pop = [Individual([rng.uniform(lo, hi) for lo, hi in zip(lows, highs)])
                   for _ in range(config["population"])]
            record(pop, evaluate(pop))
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
            offspring = []
            for ind in tools.selTournament(pop, n - n_elite, tournsize=TOURNAMENT):
                c = Individual(ind)
                c.fitness.values = ind.fitness.values
                offspring.append(c)
            offspring = algorithms.varAnd(offspring, toolbox, config["crossover"], config["mutation"])
            changed = [ind for ind in offspring if not ind.fitness.valid]
            state["generation"] += 1
            n_new = evaluate(changed) if changed else 0
            pop = elite + offspring
            record(pop, n_new)
    return state


def check_resume(state, config, problem, checkpoint):
    """ConfigError unless the checkpoint was made with the same settings and FMU files
    (``generations`` may grow)."""
    fixed = {k: v for k, v in config.items() if k != "generations"}
    if state["config"] != fixed or state["problem"] != problem:
        diff = sorted(k for k in set(fixed) | set(state["config"])
                      if fixed.get(k) != state["config"].get(k))
        diff += sorted(k for k in set(problem) | set(state["problem"])
                       if problem.get(k) != state["problem"].get(k))
        raise ConfigError(f"--resume: checkpoint {checkpoint} was made with other settings "
                          f"({', '.join(diff)} differ); use the same options or drop --resume")
    check_state(state, config, checkpoint)


def _real(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _count(x):
    return isinstance(x, int) and not isinstance(x, bool) and x >= 0


def check_state(state, config, checkpoint):
    """ConfigError naming the first bad field unless a checkpoint's state is one this GA can
    continue: field by field, types, sizes, bounds and finiteness (an edited checkpoint is
    refused, never resumed with genes outside the bounds or impossible fitness values)."""
    def bad(what):
        raise ConfigError(f"--resume: checkpoint {checkpoint}: {what}; "
                          "start over with --force")
    names, bounds = config["names"], config["bounds"]

    def genes_ok(g):
        return (isinstance(g, (list, tuple)) and len(g) == len(names) and all(map(_real, g))
                and all(lo <= x <= hi for x, (lo, hi) in zip(g, bounds)))
    gen, generations = state["generation"], config["generations"]
    if not _count(gen) or gen > generations:
        bad(f"generation must be an integer from 0 to --generations {generations}, got {gen!r}")
    if not _count(state["evaluations"]):
        bad(f"evaluations must be an integer >= 0, got {state['evaluations']!r}")
    pop = state["population"]
    if not isinstance(pop, list) or len(pop) != config["population"]:
        bad(f"the population must be a list of {config['population']} individuals")
    for g in pop:
        if not genes_ok(g):
            bad(f"individual {str(g)[:60]} is not {len(names)} finite genes inside the bounds "
                + ", ".join(f"{n}={lo:g}:{hi:g}" for n, (lo, hi) in zip(names, bounds)))
    for k, v in state["cache"].items():
        if not genes_ok(k) or len(v) != 3 or not _real(v[0]) or v[0] < 0 \
                or not isinstance(v[1], str) or not _real(v[2]) or v[2] < 0:
            bad(f"cache entry {str(list(k))[:60]} -> {str(list(v))[:60]} is not genes inside "
                "the bounds with (fitness >= 0, reason, t_end >= 0)")
    missing = [g for g in pop if _key(g) not in state["cache"]]
    if missing:
        bad(f"individual {str(missing[0])[:60]} has no fitness in the cache")
    hist = state["history"]
    if not isinstance(hist, list) or len(hist) != gen + 1 or \
            not all(isinstance(r, dict) for r in hist):
        bad(f"the history must hold one row per generation 0..{gen}")
    columns = HISTORY_COLUMNS + tuple(f"best_{n}" for n in names)
    for i, row in enumerate(hist):  # history.csv is written from these rows: numbers only
        if tuple(row) != columns:
            bad(f"history row {i} must have the columns {', '.join(columns)}")
        for c in columns:
            v = row[c]
            if c in HISTORY_COUNTS:
                ok = _count(v) and (c != "generation" or v == i)
            else:
                ok = isinstance(v, (int, float)) and not isinstance(v, bool) and not math.isnan(v)
            if not ok:
                want = (f"the generation {i}" if c == "generation" else
                        "an integer >= 0" if c in HISTORY_COUNTS else "a number")
                bad(f"history row {i}: {c} must be {want}, got {str(v)[:40]!r}")


# the columns of a history row (record in run_ga), then best_<gene> per gene
HISTORY_COLUMNS = ("generation", "evaluations", "total_evaluations", "best", "mean", "std",
                   "worst", "completed")
HISTORY_COUNTS = ("generation", "evaluations", "total_evaluations", "completed")


def best_of(state):
    """``(genes_dict, fitness, reason, t_end)`` of the best individual in the final population."""
    cache = state["cache"]
    pop = state["population"]
    i = min(range(len(pop)), key=lambda j: (cache[_key(pop[j])][0], j))
    f, reason, t_end = cache[_key(pop[i])]
    names = state["config"]["names"]
    return dict(zip(names, pop[i])), f, reason, t_end


def save_checkpoint(path, state):
    """The state as JSON: tuples as lists, the fitness cache as a list of [genes, result]."""
    data = dict(state, format=CHECKPOINT_FORMAT,
                cache=[[list(k), list(v)] for k, v in state["cache"].items()],
                random_state=[state["random_state"][0], list(state["random_state"][1]),
                              state["random_state"][2]])
    atomic_write(path, (json.dumps(data, indent=0) + "\n").encode())  # key order kept: CSV columns


def load_checkpoint(path):
    """The state :func:`save_checkpoint` wrote (ConfigError if missing or not one)."""
    from orchestrator.bounds import read_bounded
    if not Path(path).exists() and not Path(path).is_symlink():
        raise ConfigError(f"--resume: no checkpoint at {path} (run once without --resume)")
    raw = read_bounded(path, "checkpoint")  # a regular file, at most READ_LIMITS["checkpoint"]
    try:
        data = json.loads(raw.decode("utf-8"))
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise ConfigError(f"--resume: checkpoint {path} is unreadable: "
                          f"{str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__}") from None
    try:
        if data.get("format") != CHECKPOINT_FORMAT:
            raise ValueError("format")
        version, internal, gauss = data["random_state"]
        # Mersenne Twister: 624 32-bit words and a position (an int beyond 2**32 made
        # random.setstate raise OverflowError); gauss: None or a finite float
        if (not isinstance(internal, list) or len(internal) != 625
                or not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 1 << 32
                           for x in internal) or internal[-1] > 624
                or not (gauss is None or _real(gauss))):
            raise ValueError("random_state")
        if not all(isinstance(k, list) and all(map(_real, k)) for k, _ in data["cache"]):
            raise TypeError("cache genes")
        state = dict(data, cache={_key(k): tuple(v) for k, v in data["cache"]},
                     random_state=(int(version), tuple(int(x) for x in internal), gauss))
        state.pop("format")
        for key in ("config", "problem", "population", "history", "generation", "evaluations"):
            state[key]
        random.Random().setstate(state["random_state"])
    except (AttributeError, KeyError, TypeError, ValueError):
        raise ConfigError(f"--resume: {path} is not a tuning checkpoint of this version") from None
    return state


def history_csv(state):
    """One row per generation: evaluations, best/mean/std/worst fitness, completed, best genes."""
    rows = state["history"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = list(rows[0])
    w.writerow(cols)
    for r in rows:
        w.writerow([f"{r[c]:.10g}" if isinstance(r[c], float) else r[c] for c in cols])
    return buf.getvalue()


def convergence_png(state, title):
    """PNG bytes: best and mean fitness per generation (log scale)."""
    import matplotlib.figure  # matplotlib only for the plot (start-up time)
    rows = state["history"]
    g = [r["generation"] for r in rows]
    fig = matplotlib.figure.Figure(figsize=(6, 4))
    ax = fig.subplots()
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
    return buf.getvalue()
