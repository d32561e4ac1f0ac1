"""``python -m orchestrator dev bench``: speed and memory of the master against the FMI floor.

Prints, in one run on this machine:

- the 40 s lemniscate run at the default settings (Figure 2 system, every block every
  1 ms, the C stepping loop, the FMUs' default gains so that the MAE is a fixed
  reference): stepping-loop wall time, real-time factor, microseconds per communication
  step, and each FMU's share (timed inside the kernel in a separate pass, so the timed
  loop carries no timers); the same with the Python loop; the same with the outer loop
  (planner, tracker, inverse kinematics) every 10 ms, with both MAEs;
- the whole ``python -m orchestrator run lemniscate --no-plot`` process time;
- the FMI floor: a bare loop of fmi2SetReal/fmi2DoStep/fmi2GetReal on trivial FMUs with
  the same interfaces whose do_step does nothing (built from ``bench_models/null_slave.py``),
  run from C (the kernel's ``agv_floor``), our master's loop on those FMUs as a ratio to
  it, and the real step as a multiple of it; the same pair for a loop written in Python;
- peak RSS of a 40 s run and of a one-hour simulated run (recorded and written);
- the render time of a 1000-frame animation (:mod:`orchestrator.benchmarking.bench_animate`);
- the native FMUs beside these (:mod:`orchestrator.benchmarking.bench_native`): the same run, its
  process, the monolithic plain-Python reference, libcosim and Ecos on the same FMUs.

The worker functions import what they measure inside themselves, on purpose: each runs in
a fresh subprocess whose memory and time it measures.

(Over 400 lines: the workers and the one report that prints every figure in order; the
native-FMU measurements live in :mod:`orchestrator.benchmarking.bench_native`.)

Every measurement runs in a fresh subprocess (``python -m orchestrator.benchmarking.bench --worker``),
so runs do not share loaded FMUs, caches or memory high-water marks. Timings are the best
of ``--repeat`` runs (the machine is shared; the best is the least disturbed).
"""

import hashlib
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from orchestrator.benchmarking import bench_animate, bench_native
from orchestrator.benchmarking.floor import floor_loop, mark, process_time
from orchestrator.building import build as fmu_build
from orchestrator.files import atomic_write
from orchestrator.outputs.results import command_line, git_commit, versions
from orchestrator.errors import BuildError, ConfigError
from orchestrator.paths import BUILD_DIR, FMU_DIR, ROOT

BENCH_DIR = BUILD_DIR / "bench"  # generated null-FMU scripts and their FMUs (cached)
TEMPLATE = ROOT / "bench_models" / "null_slave.py"
LAWS = ROOT / "sources" / "agv_laws"
REAL_FMUS = ("TrajectoryPlanner", "LpcTracker", "InverseKinematics", "PiSpeedController",
             "AgvPlant")
OUTER = ("planner", "tracker", "ik")  # the blocks that may step slower (multi-rate)
TARGETS = {"loop_s": 1.0, "process_s": 2.5, "master_ratio": 1.3, "rss_mb": 300.0}


# ---------------------------------------------------------------- null FMUs

def _snake(name):
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


def null_script(fmu_path, stock=False):
    """(module name, source text) of the trivial FMU with the interface of ``fmu_path``."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path), validate=False)
    rows = []
    for v in md.modelVariables:
        if v.causality not in ("parameter", "input", "output"):
            continue
        if v.type == "Integer":
            start = int(v.start) if v.start is not None else 0
        else:
            start = float(v.start) if v.start is not None else 0.0
            start = start if math.isfinite(start) else 0.0
        rows.append((v.name, v.causality, v.type, start))
    model = md.coSimulation.modelIdentifier
    text = TEMPLATE.read_text()
    placeholder = "VARIABLES = ()  # (name, causality, type, start) rows; filled in by the bench"
    text = text.replace(placeholder, "VARIABLES = " + repr(tuple(rows)))
    text = text.replace("class NullSlave(Fmi2Slave):", f"class Null{model}(Fmi2Slave):")
    if stock:
        text = text.replace("from agv_laws.fmi_adapter import fast_get_real, fast_set_real\n", "")
        text = text.replace("    get_real = fast_get_real\n    set_real = fast_set_real\n", "")
    return f"null_{_snake(model)}", text


def build_null_fmus(stock=False, fmu_dir=FMU_DIR, log=None):
    """Build (or reuse) the trivial FMUs; return ``{model: path}``. Each build is a subprocess."""
    scripts = {m: null_script(Path(fmu_dir) / f"{m}.fmu", stock) for m in REAL_FMUS}
    h = hashlib.sha256()
    for m in REAL_FMUS:
        h.update(scripts[m][1].encode())
    if not stock:
        for p in sorted(LAWS.glob("*.py")):
            h.update(p.read_bytes())
    out = BENCH_DIR / f"{'stock' if stock else 'null'}-{h.hexdigest()[:16]}"
    paths = {m: out / f"Null{m}.fmu" for m in REAL_FMUS}
    if all(p.is_file() for p in paths.values()):
        return paths
    from orchestrator.files import private_tmpdir
    tmp = Path(private_tmpdir("null"))
    try:
        for m, (module, text) in scripts.items():
            src = tmp / f"{module}.py"
            src.write_text(text)
            cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(src)]
            if not stock:
                cmd.append(str(LAWS))
            cmd += ["-d", str(tmp), "--no-external-tool"]
            env = dict(os.environ)  # building imports the script, which imports agv_laws
            extra = env.get("PYTHONPATH")
            env["PYTHONPATH"] = str(LAWS.parent) + (os.pathsep + extra if extra else "")
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp, env=env)
            if proc.returncode != 0 or not (tmp / f"Null{m}.fmu").is_file():
                last = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
                raise BuildError(f"building the trivial FMU for {m} failed: {last[0]}")
            if log:
                log(f"built trivial Null{m}.fmu")
        out.mkdir(parents=True, exist_ok=True)
        for m in REAL_FMUS:  # moved, or copied where TMPDIR is another file system
            shutil.move(tmp / f"Null{m}.fmu", paths[m])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return paths


def _null_system(paths):
    from orchestrator.cosim.figure2 import figure2_system
    system = figure2_system("lemniscate")
    for comp in system.components.values():
        comp.fmu = str(paths[Path(comp.fmu).stem])
    return system


# ---------------------------------------------------------------- workers (subprocess side)

def _work_real(args):
    from orchestrator.cosim.master import simulate
    from orchestrator.cosim.figure2 import figure2_system
    from orchestrator.outputs.metrics import result_metrics
    out = {"loop": [], "python_loop": [], "multirate_loop": []}
    for _ in range(args["repeat"]):
        r = simulate(figure2_system("lemniscate"), loop="c")
        out["loop"].append(r.wall_loop)
        out["mae"], out["n_steps"], out["t_end"] = result_metrics(r)["MAE"], len(r.data), r.t_end
        out["reason"] = r.reason
        r = simulate(figure2_system("lemniscate"), loop="python")
        out["python_loop"].append(r.wall_loop)
        out["python_mae"] = result_metrics(r)["MAE"]
    s = figure2_system("lemniscate")
    s.stop = args["instrument_stop"]
    r = simulate(s, instrument=True, loop="c")
    out["instrumented_steps"] = round(s.stop / s.step)
    out["instrumented_loop"] = r.wall_loop
    out["components"] = r.component_times
    for _ in range(args["repeat"]):
        s = figure2_system("lemniscate")
        for c in OUTER:
            s.components[c].every = args["every"]
        r = simulate(s, loop="c")
        out["multirate_loop"].append(r.wall_loop)
        out["multirate_mae"], out["multirate_reason"] = result_metrics(r)["MAE"], r.reason
    return out


def _work_floor(args):
    from orchestrator.cosim.master import simulate
    paths = {m: Path(p) for m, p in args["paths"].items()}
    out = {"floor": [], "master": [], "py_floor": [], "py_master": []}
    for _ in range(args["repeat"]):
        for in_c, floor_key, master_key in ((True, "floor", "master"),
                                             (False, "py_floor", "py_master")):
            if not in_c and not args.get("python", True):
                continue
            s = _null_system(paths)
            s.stop = args["stop"]
            out[floor_key].append(floor_loop(s, round(s.stop / s.step), in_c))
            s = _null_system(paths)
            s.stop = args["stop"]
            r = simulate(s, loop="c" if in_c else "python")
            out[master_key].append(r.wall_loop)
            out["n_steps"] = round(s.stop / s.step)
    return out


def _work_rss(args):
    import resource

    from orchestrator.cosim.master import simulate
    from orchestrator.cosim.figure2 import figure2_system
    from orchestrator.outputs.metrics import result_metrics
    from orchestrator.outputs.results import write_run
    s = figure2_system("lemniscate")
    s.stop = args["stop"]
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    r = simulate(s)
    metrics = result_metrics(r)
    from orchestrator.files import private_tmpdir
    tmp = Path(private_tmpdir("bench"))
    try:
        t0 = time.perf_counter()
        write_run(tmp / "run", r, metrics, plot=False)
        csv_bytes = (tmp / "run" / "timeseries.csv").stat().st_size
        t_write = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if r.recording is not None:
            r.recording.close()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    return {"rss_before_mb": before / 1024, "rss_peak_mb": peak / 1024, "t_end": r.t_end,
            "reason": r.reason, "loop": r.wall_loop, "rows": len(r.recording or []),
            "csv_mb": csv_bytes / 1e6, "write_s": t_write}


def _work_animate(args):
    from orchestrator.benchmarking.bench_animate import work
    return work(args)


WORKERS = {"real": _work_real, "floor": _work_floor, "rss": _work_rss, "animate": _work_animate}


def _worker_main(argv):
    task, payload = argv[0], json.loads(argv[1])
    print(json.dumps(WORKERS[task](payload)))
    return 0


def _run_worker(task, payload):
    proc = subprocess.run([sys.executable, "-m", "orchestrator.benchmarking.bench", "--worker", task,
                           json.dumps(payload)], capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        raise BuildError(f"bench worker {task} failed: {tail[0]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------- report

def run_bench(*, quick=False, repeat=None, hour=3600.0, no_hour=False, no_stock=False, every=10,
              fmus="both", animation=False, json_path=None):
    """Measure and print every figure (``python -m orchestrator dev bench``); returns 0.

    ``quick``: a smoke run (1 repeat, 5 s simulated, no stock floor, no process timing, no
    one-hour run); ``repeat``: repeats per timing (default 3, 1 with ``quick``); ``hour``:
    simulated seconds of the long memory run, skipped with ``no_hour``; ``no_stock``: skip
    the floor with pythonfmu's own get/set; ``every``: the outer loop's multiple in the
    multi-rate comparison; ``fmus``: ``both``, ``python`` or ``native``; ``animation``: only
    the render time of an animation; ``json_path``: also write the figures there.
    """
    repeat = repeat or (1 if quick else 3)
    if repeat < 1:
        raise ConfigError(f"--repeat must be >= 1, got {repeat}")
    if every < 1:
        raise ConfigError(f"--every must be >= 1, got {every}")
    if not (math.isfinite(hour) and hour > 0):
        raise ConfigError(f"--hour must be finite and > 0, got {hour}")
    if json_path and not Path(json_path).resolve().parent.is_dir():
        raise ConfigError(f"--json: directory of {json_path} does not exist")
    floor_stop = 5.0 if quick else 40.0  # [s] simulated, floor and instrumented pass
    fmu_build.ensure_built(log=lambda m: print(m, file=sys.stderr))
    fig = {"repeat": repeat, "quick": quick, "cpus": os.cpu_count()}  # for --json
    print(f"bench: {os.cpu_count()} CPU(s), Python {sys.version.split()[0]}, best of {repeat}")
    if animation:
        bench_animate.report(_run_worker, repeat, quick, fig)
        if json_path:
            _write_json(json_path, fig)
        return 0
    if fmus == "native":
        bench_native.report(repeat, quick, fig)
        if json_path:
            _write_json(json_path, fig)
        return 0

    real = _report_real(repeat, every, floor_stop, fig)
    if not quick:
        pt = fig["process_s"] = process_time(repeat)
        print(f"whole process 'run lemniscate --no-plot': {pt:.2f} s "
              f"[{mark(pt <= TARGETS['process_s'])} <= {TARGETS['process_s']} s]")
    if fmus == "both":
        bench_native.report(repeat, quick, fig, real["mae"], real["us"])
    _report_floor(repeat, floor_stop, no_stock=quick or no_stock, us=real["us"], fig=fig)
    _report_rss(floor_stop if quick else 40.0, None if quick or no_hour else hour, fig)
    bench_animate.report(_run_worker, repeat, quick, fig)
    if json_path:
        _write_json(json_path, fig)
    return 0


def _report_real(repeat, every, floor_stop, fig):
    """The real system's figures (C and Python loop, per FMU, multi-rate) into ``fig``;
    returns the worker's answer with ``us`` (us/step of the C loop) added."""
    real = _run_worker("real", {"repeat": repeat, "every": every,
                                "instrument_stop": floor_stop})
    loop, n = min(real["loop"]), real["n_steps"]
    us = loop / n * 1e6
    print(f"40 s lemniscate, default (C loop, every 1 ms, FMU default gains): loop {loop:.3f} s, "
          f"real-time factor {real['t_end'] / loop:.1f}, {us:.1f} us/step, "
          f"MAE {real['mae'] * 1e3:.4f} mm "
          f"[{mark(loop <= TARGETS['loop_s'])} <= {TARGETS['loop_s']} s]")
    py = min(real["python_loop"])
    print(f"  the same with the Python loop (--loop python): loop {py:.3f} s, "
          f"{py / n * 1e6:.1f} us/step, MAE {real['python_mae'] * 1e3:.4f} mm")
    comps, ni = real["components"], real["instrumented_steps"]
    total = sum(comps.values())
    print(f"  per FMU, timed in the kernel over a separate pass of {floor_stop:g} s simulated "
          f"({total / ni * 1e6:.1f} us/step inside the FMU calls): us/step and share")
    for name, sec in sorted(comps.items(), key=lambda kv: -kv[1]):
        print(f"    {name:10s} {sec / ni * 1e6:6.1f} us  {100 * sec / total:5.1f} %")
    fig.update(loop_s=loop, us_per_step=us, mae_m=real["mae"], python_loop_s=py,
               components_us={k: v / ni * 1e6 for k, v in comps.items()})
    mr = min(real["multirate_loop"])
    fig.update(multirate_every=every, multirate_loop_s=mr, multirate_mae_m=real["multirate_mae"])
    print(f"  outer loop every {every} ms ({', '.join(OUTER)}): loop {mr:.3f} s, "
          f"real-time factor {real['t_end'] / mr:.1f}, MAE {real['multirate_mae'] * 1e3:.4f} mm "
          f"({real['multirate_reason']})")
    return dict(real, us=us)


def _report_floor(repeat, floor_stop, *, no_stock, us, fig):
    """The FMI floor (trivial FMUs) against the master and the real system's ``us`` per step
    into ``fig``; with pythonfmu's own get/set as well unless ``no_stock``."""
    paths = build_null_fmus(log=lambda m: print(m, file=sys.stderr))
    fl = _run_worker("floor", {"repeat": repeat, "stop": floor_stop,
                               "paths": {m: str(p) for m, p in paths.items()}})
    nf = fl["n_steps"]
    f_us, m_us = min(fl["floor"]) / nf * 1e6, min(fl["master"]) / nf * 1e6
    pf_us, pm_us = min(fl["py_floor"]) / nf * 1e6, min(fl["py_master"]) / nf * 1e6
    ratio = m_us / f_us
    fig.update(floor_us=f_us, master_us=m_us, master_ratio=ratio, python_floor_us=pf_us,
               python_master_us=pm_us)
    print(f"FMI floor (trivial FMUs, same interfaces, {floor_stop:g} s), raw calls from C: "
          f"{f_us:.1f} us/step = {f_us * 40000 / 1e6:.2f} s per 40 s run")
    print(f"  our master (C loop) on the trivial FMUs: {m_us:.1f} us/step = {ratio:.2f} x floor "
          f"[{mark(ratio <= TARGETS['master_ratio'])} <= {TARGETS['master_ratio']}]")
    print(f"  real system: {us:.1f} us/step = {us / f_us:.2f} x floor; the FMUs' own work "
          f"(model, control law, outputs) is the {us - m_us:.1f} us/step above the master")
    print(f"  Python: raw ctypes calls from a Python loop {pf_us:.1f} us/step; our Python "
          f"loop {pm_us:.1f} us/step = {pm_us / pf_us:.2f} x that")
    if not no_stock:
        sp = build_null_fmus(stock=True, log=lambda m: print(m, file=sys.stderr))
        st = _run_worker("floor", {"repeat": repeat, "stop": floor_stop, "python": False,
                                   "paths": {m: str(p) for m, p in sp.items()}})
        fig["stock_floor_us"] = min(st['floor']) / st['n_steps'] * 1e6
        print(f"  reference: floor from C with pythonfmu's own get_real/set_real "
              f"{fig['stock_floor_us']:.1f} us/step")


def _report_rss(short, hour, fig):
    """Peak RSS of a ``short`` run and, unless ``hour`` is None, of an ``hour`` s run, into ``fig``."""
    rss40 = _run_worker("rss", {"stop": short})
    fig.update(rss_short_stop_s=short, rss_short_mb=rss40["rss_peak_mb"])
    print(f"peak RSS, {short:g} s run (simulate, metrics, write): {rss40['rss_peak_mb']:.0f} MB "
          f"(after imports {rss40['rss_before_mb']:.0f} MB)")
    if hour is not None:
        hr = _run_worker("rss", {"stop": hour})
        fig.update(rss_long_stop_s=hour, rss_long_mb=hr["rss_peak_mb"])
        print(f"peak RSS, {hour:g} s run ({hr['rows']} rows, CSV {hr['csv_mb']:.0f} MB, "
              f"loop {hr['loop']:.0f} s, write {hr['write_s']:.0f} s): {hr['rss_peak_mb']:.0f} MB "
              f"[{mark(hr['rss_peak_mb'] <= TARGETS['rss_mb'])} <= {TARGETS['rss_mb']:g} MB]")


def _write_json(path, fig):
    """The figures with the targets, whether each is met, versions and commit (atomic)."""
    met = {key: fig[key] <= TARGETS[key]
           for key in ("loop_s", "master_ratio", "process_s") if key in fig}
    if "rss_long_mb" in fig:
        met["rss_mb"] = fig["rss_long_mb"] <= TARGETS["rss_mb"]
    if "animation_render_s" in fig:
        met["animation_s"] = fig["animation_render_s"] / fig["animation_frames"] * 1000 <= bench_animate.TARGET_S
    for key in bench_native.TARGETS:
        if key in fig:
            met[key] = fig[key] <= bench_native.TARGETS[key]
    record = {"figures": fig, "targets": {**TARGETS, **bench_native.TARGETS}, "met": met, "versions": versions(),
              "git_commit": git_commit(), "command": command_line()}
    atomic_write(path, json.dumps(record, indent=1, sort_keys=True).encode())
    print(f"figures written to {path}")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        from orchestrator.cosim.fmi import exit_process
        exit_process(_worker_main(sys.argv[2:]))
    sys.exit("usage: python -m orchestrator dev bench (this module's --worker is internal)")
