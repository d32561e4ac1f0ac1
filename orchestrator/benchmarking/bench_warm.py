"""``dev bench-warm``: what warm starts from saved FMU states gain for ``tune`` and ``studies``.

Each evaluation twice, cold (every run instantiates and initialises every FMU) and warm
(``simulate(..., warm=True)``: every component whose FMU, parameters and stop time are those
of the previous warm run is restored from its saved initialised state,
:mod:`orchestrator.cosim.warm`), alternating in one fresh subprocess. The evaluations are a
tune's: the PID fitness (44) of ``n`` gain sets drawn around the default gains (the
tracker re-initialised each time, the rest restored), a study's: ``n`` runs of the same
system (everything restored), and runs of ten steps (the setup a restore replaces). Prints the
wall time per evaluation of each, the
speed-up, and whether every warm run's data is bitwise its cold twin's (it must be: the
verdict and the exit code are computed from the compared bytes).
"""

import json
import subprocess
import sys
import time

from orchestrator.building import build
from orchestrator.errors import ConfigError
from orchestrator.paths import ROOT


def _worker(fmus, n, stop):
    """Cold and warm evaluations alternating in this process (the same load on both: a
    shared machine drifts between two sequential measurements); median times per
    evaluation, and whether every warm run's data is bitwise its cold twin's."""
    # imported here: this runs in the fresh subprocess that is measured, the report does not
    import statistics

    import numpy as np
    from fmpy import read_model_description

    from orchestrator.cosim.master import simulate
    from orchestrator.cosim.figure2 import figure2_system
    from orchestrator.tuning.fitness import set_genes

    system = figure2_system("lemniscate", "pid", fmus=fmus)
    system.stop = stop
    tracker = system.components["tracker"]
    start = {v.name: float(v.start) for v in read_model_description(tracker.fmu).modelVariables
             if v.causality == "parameter"}  # the FMU's default gains
    base = [tracker.parameters.get(k, start[k]) for k in ("Kp", "Ki", "Kd")]
    genes = [[g * f for g, f in zip(base, row)] for row in
             np.random.default_rng(19).uniform(0.8, 1.2, (n, 3))]
    simulate(system.copy(), record=False)  # libraries loaded
    simulate(system.copy(), warm=True, record=False)  # pool filled
    times = {(what, mode): [] for what in ("tune", "study", "setup") for mode in ("cold", "warm")}
    same = True
    short = system.copy()
    short.stop = 10 * system.step  # ten steps: what a restore replaces, nearly alone
    tuned = []
    for g in genes:  # tune: the tracker changes, the rest is restored
        tuned.append(system.copy())
        set_genes(tuned[-1], "pid", g)
    # one scenario after the other (the pool holds one state per component: interleaving
    # scenarios with other parameters or stop times would make every warm run a miss)
    for what, runs in (("tune", tuned), ("study", [system] * n), ("setup", [short] * n)):
        for s in runs:
            data = {}
            for mode in ("cold", "warm"):
                t0 = time.perf_counter()
                data[mode] = simulate(s.copy(), warm=mode == "warm").data.tobytes()
                times[what, mode].append(time.perf_counter() - t0)
            same = same and data["cold"] == data["warm"]
    out = {f"{what}_{mode}_s": statistics.median(v) for (what, mode), v in times.items()}
    out["same"] = same
    return out


def measure(fmus="native", n=10, stop=10.0):
    """The figures of ``_worker``, run in a fresh subprocess."""
    proc = subprocess.run([sys.executable, "-m", "orchestrator.benchmarking.bench_warm",
                           "--worker", fmus, str(n), repr(stop)],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise RuntimeError(f"bench-warm worker failed: {proc.stderr[-500:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def report(fmus, n, stop, f):
    lines = [f"bench-warm: {n} evaluations of the {stop:g} s lemniscate PID run, {fmus} FMUs, "
             "cold and warm alternating (median per evaluation)"]
    for what, label in (("tune", "tune  (tracker gains change)"), ("study", "study (same system)         "),
                        ("setup", "setup (a run of ten steps)  ")):
        cold, warm = f[f"{what}_cold_s"], f[f"{what}_warm_s"]
        lines.append(f"  {label}: cold {cold * 1e3:8.1f} ms, warm {warm * 1e3:8.1f} ms: "
                     f"speed-up {cold / warm:.2f}x")
    lines.append(f"  every warm run bitwise its cold twin: {'yes' if f['same'] else 'NO'}")
    return "\n".join(lines), f["same"]


def bench_warm(fmus="native", evaluations=10, stop=10.0):
    """Print cold against warm evaluations (``python -m orchestrator dev bench-warm``);
    returns 0 if every warm run was bitwise its cold twin, else 1."""
    if evaluations < 1 or not (0.0 < stop < 1e6):
        raise ConfigError("bench-warm: --evaluations must be >= 1 and --stop in (0, 1e6) s, "
                          f"got {evaluations} and {stop}")
    build.ensure_built()
    text, same = report(fmus, evaluations, stop, measure(fmus, evaluations, stop))
    print(text)
    return 0 if same else 1


if __name__ == "__main__" and sys.argv[1:2] == ["--worker"]:
    _fmus, _n, _stop = sys.argv[2:5]
    print(json.dumps(_worker(_fmus, int(_n), float(_stop))))
