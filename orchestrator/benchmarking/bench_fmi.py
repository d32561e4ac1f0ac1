"""``dev fmi-bench``: the stepping loop on the FMI 2.0 and the FMI 3.0 FMUs, side by side.

For each FMU set (the pythonfmu FMUs and the native twins), the 40 s lemniscate run with the
LPC (or another tracker, and the pose sensor: ``controller``, ``sensor``) is run on the FMI
2.0 FMUs (``fmus/``) and on the FMI 3.0 FMUs (``fmus/fmi3/``, issue #32), the two versions
alternating in one fresh subprocess so that both see the same load of a shared machine: the
C kernel's loop wall time and the Python loop's (best of ``repeat``), then one instrumented
pass of the C kernel giving each FMU's microseconds per communication step. Every timed
run's data is digested: the two versions must give the same bytes, and the verdict and the
exit code are computed from the digests.
"""

import hashlib
import json
import subprocess
import sys

from orchestrator.building import build
from orchestrator.errors import ConfigError
from orchestrator.paths import ROOT

VERSIONS = (2, 3)
SETS = ("python", "native")


def _worker(fmus, repeat, stop, controller="lpc", sensor=False):
    """Both versions of one FMU set, alternating in this process; the figures as a dict."""
    # imported here: this runs in the fresh subprocess that is measured
    from orchestrator.config import make_system
    from orchestrator.cosim.master import simulate

    def system(fmi):
        return make_system("lemniscate", fmus=fmus, fmi=fmi, stop=stop, controller=controller,
                           sensor=sensor)

    out = {v: {"c": [], "python": [], "digests": set()} for v in VERSIONS}
    for v in VERSIONS:  # libraries loaded before anything is timed
        simulate(system(v), record=False, loop="c")
    for _ in range(repeat):
        for v in VERSIONS:
            for loop in ("c", "python"):
                r = simulate(system(v), loop=loop)
                out[v][loop].append(r.wall_loop)
                out[v]["digests"].add(hashlib.sha256(r.data.tobytes()).hexdigest())
                steps = len(r.data)  # rows t = h .. t_end: one per step
    for v in VERSIONS:
        r = simulate(system(v), instrument=True, loop="c")
        out[v]["components_us"] = {k: s / steps * 1e6 for k, s in r.component_times.items()}
        out[v]["digests"] = sorted(out[v]["digests"])
    out["steps"], out["controller"], out["sensor"] = steps, controller, sensor
    return {str(k): v for k, v in out.items()}


def measure(fmus, repeat, stop, controller="lpc", sensor=False):
    """The figures of :func:`_worker` for one FMU set, run in a fresh subprocess."""
    proc = subprocess.run([sys.executable, "-m", "orchestrator.benchmarking.bench_fmi",
                           "--worker", json.dumps([fmus, repeat, stop, controller, sensor])],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        raise ConfigError(f"fmi-bench worker ({fmus} FMUs) failed: {tail[0]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def report(fmus, f):
    """The lines printed for one FMU set's figures ``f``, and whether both versions gave
    the same bytes (one digest over every timed run of both)."""
    two, three = f["2"], f["3"]
    same = len(set(two["digests"]) | set(three["digests"])) == 1
    tracker = f.get("controller", "lpc") + (" and the pose sensor" if f.get("sensor") else "")
    lines = [f"{fmus} FMUs, {f['steps']} steps of the lemniscate with {tracker}:"]
    for loop, name in (("c", "C kernel   "), ("python", "Python loop")):
        a, b = min(two[loop]), min(three[loop])
        lines.append(f"  {name}: FMI 2.0 {a:7.3f} s, FMI 3.0 {b:7.3f} s, "
                     f"FMI 3.0 / FMI 2.0 {b / a:5.2f}")
    lines.append("  per FMU in the C kernel (one instrumented pass each): us/step "
                 "FMI 2.0, FMI 3.0, ratio")
    comps = two["components_us"]
    for name in sorted(comps, key=lambda k: -comps[k]):
        a, b = comps[name], three["components_us"][name]
        lines.append(f"    {name:10s} {a:8.2f} {b:8.2f} {b / a:6.2f}")
    lines.append(f"  every run of both versions the same bytes: {'yes' if same else 'NO'} "
                 f"({len(two['digests'])} + {len(three['digests'])} digests: "
                 f"{', '.join(d[:12] for d in sorted(set(two['digests']) | set(three['digests'])))})")
    return lines, same


def fmi_bench(fmus="both", repeat=3, stop=40.0, controller="lpc", sensor=False):
    """Print the FMI 2.0 and FMI 3.0 loops side by side (``python -m orchestrator dev
    fmi-bench``).

    Parameters
    ----------
    fmus : {"both", "python", "native"}
        The FMU sets to measure.
    repeat : int
        Timed runs per version and loop (the best is printed).
    stop : float
        Simulated seconds of each run.
    controller : str
        The tracker of the run (a ``controller`` of :data:`orchestrator.defaults.OPTIONS`).
    sensor : bool
        Put the pose sensor in the loop.

    Returns
    -------
    int
        0 if every run of both versions gave the same bytes, else 1.
    """
    if fmus not in ("both",) + SETS:
        raise ConfigError(f"fmi-bench: --fmus must be one of both, python, native, got {fmus!r}")
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise ConfigError(f"fmi-bench: --repeat must be an integer >= 1, got {repeat!r}")
    if not 0.0 < stop <= 3600.0:
        raise ConfigError(f"fmi-bench: --stop must be in (0, 3600] s, got {stop!r}")
    from orchestrator.config import make_system
    make_system("lemniscate", controller=controller, sensor=sensor)  # the settings' own checks
    build.ensure_built(log=lambda m: print(m, file=sys.stderr))
    print(f"fmi-bench: best of {repeat}, FMI 2.0 and FMI 3.0 alternating in one process per set")
    ok = True
    for s in SETS if fmus == "both" else (fmus,):
        lines, same = report(s, measure(s, repeat, stop, controller, sensor))
        print("\n".join(lines))
        ok = ok and same
    return 0 if ok else 1


if __name__ == "__main__" and sys.argv[1:2] == ["--worker"]:
    print(json.dumps(_worker(*json.loads(sys.argv[2]))))
