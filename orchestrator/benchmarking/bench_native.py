"""The native-FMU part of ``python -m orchestrator dev bench`` (called by :mod:`orchestrator.benchmarking.bench`).

Prints, beside the pythonfmu system's figures:

- the same 40 s lemniscate (FMU default gains) with the native twin of every FMU
  (``build_c.NATIVE_TWINS``): stepping-loop wall time, real-time factor, us per step, each
  FMU's share, and whether its MAE is the pythonfmu system's (it must be: bit-identical);
- the FMI floor on the native FMUs (raw set/doStep/get from C) and this master against it;
- the monolithic reference: the same laws as one plain Python loop
  (``bench_models/monolithic.py``), checked to give the same tracking errors;
- the whole ``run lemniscate --no-plot`` process with the native FMUs;
- the per-step cost of this master, libcosim and Ecos on the same native FMUs, from the
  same exported SSP (Jacobi coupling, which is what both of them do).

Every measurement runs in a fresh subprocess (``python -m orchestrator.benchmarking.bench_native --worker``).
"""

import json
import subprocess
import sys
import time
from pathlib import Path

from orchestrator.benchmarking.floor import mark, process_time
from orchestrator.errors import BuildError
from orchestrator.paths import FMU_DIR, ROOT

TARGETS = {"native_loop_s": 0.04, "native_process_s": 0.6}
MONOLITHIC = ROOT / "bench_models" / "monolithic.py"


def native_system(trajectory="lemniscate", controller="lpc"):
    """The Figure 2 system with the native twin of every FMU (``--fmus native``)."""
    from orchestrator.cosim.figure2 import figure2_system
    return figure2_system(trajectory, controller, fmus="native")


def _work_native(args):
    from orchestrator.benchmarking.floor import floor_loop
    from orchestrator.cosim.master import simulate
    from orchestrator.outputs.metrics import result_metrics
    out = {"loop": [], "floor": [], "master": [], "monolithic": []}
    for _ in range(args["repeat"]):
        r = simulate(native_system(), loop="c")
        out["loop"].append(r.wall_loop)
    out["mae"], out["n_steps"], out["t_end"], out["reason"] = (result_metrics(r)["MAE"], len(r.data),
                                                             r.t_end, r.reason)
    e_native = r.column("tracker.e").tolist()
    s = native_system()
    r = simulate(s, instrument=True, loop="c")
    out["components"] = r.component_times
    for _ in range(args["repeat"]):
        s = native_system()
        out["floor"].append(floor_loop(s, round(s.stop / s.step), True))
        out["master"].append(simulate(native_system(), loop="c", record=False).wall_loop)
    sys.path.insert(0, str(MONOLITHIC.parent))
    from monolithic import monolithic_run
    for _ in range(args["repeat"]):
        wall, errors = monolithic_run(40.0)
        out["monolithic"].append(wall)
    out["monolithic_equal"] = errors == e_native
    return out


def _work_jacobi(args):
    from orchestrator.cosim.master import simulate
    from orchestrator.ssp.read import read_system
    times = []
    for _ in range(args["repeat"]):
        system = read_system(args["ssp"])
        system.coupling = "jacobi"
        r = simulate(system, record=False, loop="c")
        times.append(r.wall_loop)
    return {"loop": times, "steps": round(system.stop / system.step)}


def _load_tbb():
    import ctypes
    lib = Path(sys.prefix) / "lib" / "libtbb.so.12"  # the tbb wheel (test extras)
    if lib.is_file():
        ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)


def _work_libcosim(args):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    times = []
    for _ in range(args["repeat"]):
        execution = CosimExecution.from_ssp_file(ssp_path=args["ssp"])
        execution.step(1)  # initialisation happens in the first step
        t0 = time.perf_counter()
        if not execution.step(args["steps"] - 1):
            raise SystemExit("libcosim step failed")
        times.append(time.perf_counter() - t0)
    return {"loop": times, "steps": args["steps"] - 1}


def _work_ecos(args):
    _load_tbb()
    from ecospy import EcosSimulation
    times = []
    for _ in range(args["repeat"]):
        sim = EcosSimulation(ssp_path=args["ssp"], step_size=1e-3)
        try:
            if not sim.init(0.0, parameter_set=args["label"]):
                raise SystemExit("ecos init failed")
            t0 = time.perf_counter()
            sim.step(args["steps"])
            times.append(time.perf_counter() - t0)
            sim.terminate()
        finally:
            sim.free()
    return {"loop": times, "steps": args["steps"]}


WORKERS = {"native": _work_native, "jacobi": _work_jacobi, "libcosim": _work_libcosim,
           "ecos": _work_ecos}


def _run_worker(task, payload, missing_ok=False):
    proc = subprocess.run([sys.executable, "-m", "orchestrator.benchmarking.bench_native", "--worker", task,
                           json.dumps(payload)], capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        if missing_ok and ("ModuleNotFoundError" in tail[0] or "OSError" in tail[0]):
            return {"missing": tail[0]}
        raise BuildError(f"bench worker {task} failed: {tail[0]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------- report

def report(repeat, quick, fig, python_mae=None, python_us=None):
    """Measure and print the native figures into ``fig`` (bench's --json record); beside the
    pythonfmu system's MAE [m] and µs/step when given (``bench --fmus both``)."""
    from orchestrator.building import build_c
    missing = [n for n in build_c.available() if not (FMU_DIR / n).is_file()]
    if missing:
        print(f"native FMUs: not built ({', '.join(missing)}; needs a C compiler)")
        return
    nat = _run_worker("native", {"repeat": repeat})
    loop, n = min(nat["loop"]), nat["n_steps"]
    us = loop / n * 1e6
    fig.update(native_loop_s=loop, native_us_per_step=us, native_mae_m=nat["mae"],
               native_components_us={k: v / n * 1e6 for k, v in nat["components"].items()})
    faster = same = ""
    if python_mae is not None:
        faster = f" ({python_us / us:.0f} x faster)"
        same = (", identical to" if nat["mae"] == python_mae else ", DIFFERENT from") + \
            " the pythonfmu system's"
    print(f"40 s lemniscate, native FMUs (C loop): loop {loop:.4f} s, real-time factor "
          f"{nat['t_end'] / loop:.0f}, {us:.2f} us/step{faster}, MAE "
          f"{nat['mae'] * 1e3:.4f} mm{same} "
          f"[{mark(loop <= TARGETS['native_loop_s'])} <= {TARGETS['native_loop_s']} s]")
    shares = ", ".join(f"{k} {v / n * 1e9:.0f}" for k, v in
                       sorted(nat["components"].items(), key=lambda kv: -kv[1]))
    print(f"  per FMU (ns/step, instrumented pass): {shares}")
    f_us, m_us = min(nat["floor"]) / n * 1e6, min(nat["master"]) / n * 1e6
    fig.update(native_floor_us=f_us, native_master_us=m_us)
    print(f"  FMI floor on the native FMUs (raw set/doStep/get from C, model work included): "
          f"{f_us:.2f} us/step; this master, not recording: {m_us:.2f} us/step = {m_us / f_us:.2f} x")
    mono = min(nat["monolithic"])
    fig.update(monolithic_s=mono, monolithic_equal=nat["monolithic_equal"])
    print(f"monolithic reference (the same laws as one plain Python loop, bench_models/monolithic.py):"
          f" {mono:.3f} s = {mono / n * 1e6:.1f} us/step; tracking errors "
          f"{'identical to' if nat['monolithic_equal'] else 'DIFFERENT from'} the FMU system's")
    if quick:
        return
    pt = fig["native_process_s"] = process_time(repeat, ["--fmus", "native"],
                                                "run lemniscate --fmus native")
    print(f"whole process 'run lemniscate --fmus native --no-plot': {pt:.2f} s "
          f"[{mark(pt <= TARGETS['native_process_s'])} <= {TARGETS['native_process_s']} s]")
    _other_masters(repeat, fig)


def _other_masters(repeat, fig):
    from orchestrator.files import private_temporary
    with private_temporary("bench-ssp") as tmp:
        out = Path(tmp) / "lemniscate"
        proc = subprocess.run([sys.executable, "-m", "orchestrator", "export-ssp", "lemniscate",
                               "--out", str(out), "--fmus", "native"],
                              capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            raise BuildError(f"export-ssp (native) failed: {proc.stderr.strip()[-200:]}")
        ssp = str(next(out.glob("*.ssp")))  # named after the system's label
        ours = _run_worker("jacobi", {"repeat": repeat, "ssp": str(out)})
        steps = ours["steps"]
        line = [f"this master {min(ours['loop']) / steps * 1e6:.2f}"]
        fig["masters_us"] = {"this master": min(ours["loop"]) / steps * 1e6}
        for name, task, payload in (
                ("libcosim", "libcosim", {"ssp": ssp, "steps": steps, "repeat": repeat}),
                ("Ecos", "ecos", {"ssp": ssp, "steps": steps, "repeat": repeat,
                                  "label": Path(ssp).stem})):
            res = _run_worker(task, payload, missing_ok=True)
            if "missing" in res:
                line.append(f"{name} not available ({res['missing'][:60]})")
                continue
            us = min(res["loop"]) / res["steps"] * 1e6
            fig["masters_us"][name] = us
            line.append(f"{name} {us:.2f}")
        print("per communication step on the native FMUs, exported SSP, Jacobi (us/step): "
              + ", ".join(line))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        from orchestrator.cosim.fmi import exit_process
        task, payload = sys.argv[2], json.loads(sys.argv[3])
        print(json.dumps(WORKERS[task](payload)))
        exit_process(0)
    sys.exit("usage: python -m orchestrator dev bench (this module's --worker is internal)")
