"""Command line: ``python -m orchestrator {run,wiring,animate,build,export-ssp,tune,tune-bench,sweep,sweep-bench,paper,studies,bench,...}``.

argparse only: each command turns its arguments into a keyword call of a library function
(:func:`orchestrator.api.simulate`, :func:`orchestrator.tuning.tune.tune`,
:func:`orchestrator.reports.paper.run_paper`, ...) and prints the outcome; the defaults shown in
the help come from :data:`orchestrator.defaults.OPTIONS`. No library module imports this one.

Exit codes: 0 run finished (or command succeeded); 1 the run did not complete (track lost,
diverged, FMU fault), a build failed or a cluster was lost; 2 bad input (nothing simulated,
nothing written); 130 interrupted (what was finished is saved).

One module past 400 lines on purpose: it holds every command's parser and its thin call,
next to the option groups they share (``_add_system_options``, ``_add_cluster_options``), so
that one file shows the whole command line.
"""

import argparse
import signal
import sys
import time
from pathlib import Path

from orchestrator.commands import animate as cli_animate
from orchestrator.commands.animate import animate_runs, animation_options
from orchestrator.config import DEFAULTS, OPTION, help_text, parse_assignments
from orchestrator.errors import AgvCosimError, BuildError, ConfigError

EXIT_OK, EXIT_INCOMPLETE, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit code 2."""

    def error(self, message):
        raise ConfigError(message)


def _number(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _integer(text):
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def _add_system_options(p, trajectory=True):
    """The options of :func:`orchestrator.config.make_system`, shared by every command that
    configures a run."""
    if trajectory:
        from orchestrator.cosim.system import TRAJECTORIES
        p.add_argument("trajectory", nargs="?", metavar="TRAJECTORY",
                       help=f"one of: {', '.join(TRAJECTORIES)} (or given by --scenario)")
    p.add_argument("--controller", choices=OPTION["controller"].choices,
                   help=help_text("controller"))
    p.add_argument("--gains", metavar="paper|tuned|FILE", help=help_text("gains"))
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="COMP.VAR=VALUE",
                   help="override a parameter, e.g. --set plant.L_b=1.2 --set tracker.K=1.0 "
                        "(repeatable; highest precedence)")
    p.add_argument("--replace", action="append", default=[], metavar="COMP=PATH.fmu",
                   help="use another FMU file for a component, e.g. --replace pi_left=my_pi.fmu")
    p.add_argument("--scenario", metavar="FILE.toml",
                   help="TOML file with the run's settings, [parameters.COMP], [replace], [every] "
                        "(see README)")
    p.add_argument("--stop", type=_number, help=help_text("stop"))
    p.add_argument("--step", type=_number, help=help_text("step"))
    p.add_argument("--coupling", choices=OPTION["coupling"].choices, help=help_text("coupling"))
    p.add_argument("--e-max", dest="e_max", type=_number, metavar="METRES",
                   help=help_text("e_max"))
    p.add_argument("--start", choices=OPTION["start"].choices, help=help_text("start"))
    p.add_argument("--error", choices=OPTION["error"].choices, help=help_text("error"))
    p.add_argument("--fmus", choices=OPTION["fmus"].choices, help=help_text("fmus"))
    p.add_argument("--sensor", action="store_true", default=None, help=help_text("sensor"))
    p.add_argument("--step-timeout", dest="step_timeout", type=_number, metavar="SECONDS",
                   help=help_text("step_timeout"))
    p.add_argument("--every", action="append", default=[], metavar="COMP=N",
                   help="step COMP every N base steps (multi-rate), e.g. --every planner=10")


def _every(text):
    try:
        n = int(text)
    except ValueError:
        raise ConfigError(f"--every expects COMP=N with an integer N >= 1, got {text!r}") from None
    return n


def system_options(args, trajectory=True):
    """The keywords of make_system from the shared options (None = not given)."""
    out = {"controller": args.controller, "gains": args.gains, "scenario": args.scenario,
           "stop": args.stop, "step": args.step, "coupling": args.coupling, "e_max": args.e_max, "start": args.start,
           "error": args.error, "fmus": args.fmus, "sensor": args.sensor or None,
           "step_timeout": args.step_timeout,
           "parameters": parse_assignments(args.sets, "--set"),
           "replace": parse_assignments(args.replace, "--replace", str),
           "every": parse_assignments(args.every, "--every", _every)}
    if getattr(args, "system", None):
        out["system"] = args.system
    return out


def _summary(run, out):
    r = run.result
    rtf = r.t_end / r.wall_loop if r.wall_loop > 0 else float("inf")
    print(f"{run.system.label}: {r.reason} at t = {r.t_end:g} s" + (f" ({r.message})" if r.message else ""))
    for name, m in run.errors.items():
        print(f"  {name} error: " + "  ".join(f"{k} {m[k]:.5g}" for k in ("MAE", "RMSE", "ME", "STD", "MAX"))
              + f" [m]  YAR {m['YAR']:.5g} [rad/s]")
    from orchestrator.paths import shown
    print(f"  loop wall time {r.wall_loop:.3f} s ({r.loop} loop), real-time factor {rtf:.1f}; "
          f"results in {shown(out)}")


def cmd_run(args):
    from orchestrator.building import build as fmu_build
    from orchestrator.config import make_system
    from orchestrator.cosim import fmu_store
    from orchestrator.files import check_output_dir
    from orchestrator.outputs.results import git_state
    from orchestrator.paths import RESULTS_DIR
    from orchestrator.signals import deferred_signals
    git_state()  # the commit and the tree's state as the run starts
    system = make_system(args.trajectory, **system_options(args))
    if args.dry_run:
        return _print_wiring(system)
    out = Path(args.out) if args.out else RESULTS_DIR / system.label
    check_output_dir(out, kind="run")  # before anything is simulated
    if args.animate:
        from orchestrator.outputs.animate import check_options
        check_options(args.animate, **animation_options(args), option="--animate")
    if fmu_store.uses_project_fmus(system):
        built = fmu_build.ensure_built(log=lambda m: print(m, file=sys.stderr))
        if built:
            from orchestrator.paths import FMU_DIR, relative
            print(f"built {len(built)} FMU(s) into {relative(FMU_DIR)}", file=sys.stderr)
    _check_recording(system, out, args.max_output)  # before the first step
    with deferred_signals() as stop:  # from the first step to the last file written
        code = _run_and_save(system, args, out, stop)
    if stop[0] is True and code != EXIT_INTERRUPTED:  # a signal (not a step timeout)
        print("interrupted while saving; the results were completed first", file=sys.stderr)
        return EXIT_INTERRUPTED
    return code


def _check_recording(system, out, max_output):
    """ConfigError unless the rows the run records fit its cap and the free disk space
    (:func:`orchestrator.bounds.check_recording`); the columns are the FMUs' Real outputs."""
    from orchestrator.bounds import GB, check_recording
    from orchestrator.cosim import fmu_store
    from orchestrator.cosim.system import validate
    if not (max_output > 0 and max_output < float("inf")):
        raise ConfigError(f"--max-output must be a finite number of GB > 0, got {max_output:g}")
    with fmu_store.fmu_lock(shared=True):
        files = validate(system)
    columns = 1 + sum(1 for f in files.values() for v in f.md.modelVariables
                      if v.causality == "output" and v.type == "Real")
    check_recording(system.stop, system.step, columns, out, cap=max_output * GB)


def _print_wiring(system):
    """Validate ``system`` against its FMUs and print every connection (nothing runs)."""
    from orchestrator.building import build as B
    from orchestrator.cosim import fmu_store
    from orchestrator.cosim.system import topological_order, validate
    from orchestrator.cosim.wiring import wiring, wiring_text
    if fmu_store.uses_project_fmus(system):
        B.ensure_built(log=lambda m: print(m, file=sys.stderr))
    with fmu_store.fmu_lock(shared=True):
        files = validate(system)
    print(f"{system.label}: order {', '.join(topological_order(system))}")
    print("\n".join(wiring_text(wiring(system, files))))
    return EXIT_OK


def cmd_wiring(args):
    from orchestrator.config import make_system
    return _print_wiring(make_system(args.trajectory, **system_options(args)))


def _run_and_save(system, args, out, stop):
    from orchestrator.api import Run
    from orchestrator.cosim import fmu_store
    from orchestrator.cosim.master import simulate
    announced = []

    def progress(done, total):  # first call (done = 0): every FMU initialised, no step yet
        if not announced:
            announced.append(done)
            print(f"simulating {system.label}: {system.stop:g} s in steps of {system.step:g} s",
                  file=sys.stderr, flush=True)

    result = simulate(system, lock=lambda: fmu_store.fmu_lock(shared=True), progress=progress,
                      loop=args.loop, stop=stop)
    if result.loop == "python" and args.loop == "auto":
        from orchestrator.cosim.kernel import unavailable
        print(f"note: stepped with the Python loop (same results, slower): {unavailable()}",
              file=sys.stderr)
    result.label = system.label
    run = Run(system, result)
    from orchestrator.outputs.results import command_line
    from orchestrator.signals import shielded
    with shielded(stop):  # signals, a second one too, wait until the results are written
        run.save(out, plot=not args.no_plot, command=command_line())
    _summary(run, out)
    if args.animate and len(result.data):
        animate_runs([out], args.animate, args)
    if result.reason == "interrupted":
        return EXIT_INTERRUPTED
    return EXIT_OK if result.completed else EXIT_INCOMPLETE


def cmd_build(args):
    from orchestrator.building import build as fmu_build
    names = fmu_build.build(log=lambda m: print(m))
    print(f"{len(names)} FMU(s) in fmus/")
    return EXIT_OK


def cmd_export(args):
    from orchestrator.building import build as fmu_build
    from orchestrator.config import make_system
    from orchestrator.cosim import fmu_store
    from orchestrator.paths import RESULTS_DIR, relative
    from orchestrator.ssp.export import export_ssp
    system = make_system(args.trajectory, **system_options(args))
    out = Path(args.out) if args.out else RESULTS_DIR / "ssp" / system.label
    if fmu_store.uses_project_fmus(system):
        fmu_build.ensure_built(log=lambda m: print(m))
    with fmu_store.fmu_lock(shared=True):
        paths = export_ssp(system, out)
    print(f"{system.label}: {relative(paths['ssd'])}")
    print(f"  archive {relative(paths['ssp'])}; run it with: python -m orchestrator run "
          f"--system {relative(paths['dir'])}")
    return EXIT_OK


def _bounds(items):
    out = {}
    for item in items:
        name, eq, rng = item.partition("=")
        lo, colon, hi = rng.partition(":")
        if not eq or not colon:
            raise ConfigError(f"--bounds expects NAME=LOW:HIGH, e.g. Kp=0:100, got {item!r}")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ConfigError(f"--bounds {name.strip()}: LOW and HIGH must be numbers, "
                              f"got {rng!r}") from None
    return out


def _security(args):
    if not (args.tls_ca_file or args.tls_cert or args.tls_key):
        return None
    if not (args.tls_ca_file and args.tls_cert and args.tls_key):
        raise ConfigError("TLS needs --tls-ca-file, --tls-cert and --tls-key together")
    for f in (args.tls_ca_file, args.tls_cert, args.tls_key):
        if not Path(f).is_file():
            raise ConfigError(f"TLS file not found: {f}")
    from distributed.security import Security
    return Security(tls_ca_file=args.tls_ca_file, tls_client_cert=args.tls_cert,
                    tls_client_key=args.tls_key, require_encryption=True)


def cmd_tune(args):
    from orchestrator.paths import relative
    from orchestrator.tuning.tune import tune
    r = tune(args.kind, args.trajectory or "lemniscate", out=args.out,
             gains_out=None if args.gains_out in (None, "none") else args.gains_out,
             accept_worse=args.accept_worse, resume=args.resume, force=args.force,
             workers=args.workers, scheduler=args.scheduler,
             connect_timeout=args.connect_timeout, security=_security(args),
             bounds=_bounds(args.bounds), population=args.population,
             generations=args.generations, crossover=args.crossover, mutation=args.mutation,
             elite=args.elite, seed=args.seed, **system_options(args, trajectory=False))
    print(f"{r['label']}: best {', '.join(f'{k} = {v:.6g}' for k, v in r['best'].items())}: "
          f"fitness {r['fitness']:.6g} ({r['reason']} at t = {r['t_end']:g} s); "
          f"{r['evaluations']} simulations in {r['wall_time_s']:.1f} s")
    written = r["gains_written"]
    where = ("not written (no --gains-out)" if written is None else
             f"written to {relative(args.gains_out)}" if written["written"] else
             f"kept in {relative(args.gains_out)} (better there)")
    print(f"  gains {where}; history, convergence plot and checkpoint in {relative(r['out'])}")
    return EXIT_OK


def cmd_tune_bench(args):
    from orchestrator.tuning.tune import tune_bench
    tune_bench(args.trajectory or "lemniscate", args.evaluations, tuple(args.workers),
               **system_options(args, trajectory=False))
    return EXIT_OK


def cmd_paper(args):
    from orchestrator.paths import relative
    from orchestrator.reports.paper import run_paper
    rows, results, wall, out = run_paper(curves=args.only or None, gains=args.gains, out=args.out,
                                         progress=not args.no_progress, workers=args.workers,
                                         fmus=args.fmus)
    for r in rows:
        print(f"{r['trajectory']:>10}: MAE LPC {r['MAE_lpc_cm']:.3g} cm, PID {r['MAE_pid_cm']:.3g} cm "
              f"({r['MAE_improvement_pct']:+.1f} %)")
    print(f"wrote {relative(out)} in {wall:.1f} s")
    return EXIT_OK


def _add_cluster_options(p):
    from orchestrator.tuning.evaluators import CONNECT_TIMEOUT
    p.add_argument("--workers", type=_integer, default=None,
                   help="worker processes of the local Dask cluster (default: one per core; "
                        "0 = evaluate in this process without Dask)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT|tls://HOST:PORT",
                   help="use this existing Dask scheduler (it runs what its clients send: "
                        "trust it)")
    p.add_argument("--connect-timeout", type=_number, default=CONNECT_TIMEOUT,
                   help=f"seconds to reach --scheduler (default {CONNECT_TIMEOUT:g})")
    p.add_argument("--tls-ca-file", metavar="FILE", help="CA certificate for a tls:// scheduler")
    p.add_argument("--tls-cert", metavar="FILE", help="client certificate for a tls:// scheduler")
    p.add_argument("--tls-key", metavar="FILE", help="client key for a tls:// scheduler")


def _register_tune(sub):
    from orchestrator.cosim.system import TRAJECTORIES
    from orchestrator.tuning import ga
    d = ga.DEFAULTS
    p = sub.add_parser(
        "tune", help="GA tuning of the PID tracker (fitness (44)) or the PI gains (19)",
        description="Tune the PID tracker gains Kp, Ki, Kd on one trajectory with fitness (44), "
                    "or the PI wheel-speed gains Kp, Ki with fitness (19), by a genetic algorithm "
                    "(DEAP) whose fitness evaluations run on Dask workers.")
    from orchestrator.tuning.tune import KINDS
    p.add_argument("kind", choices=KINDS,
                   help="pi: wheel-speed gains, (19); any other: that tracker's gains, (44)")
    p.add_argument("--trajectory", help=f"one of {', '.join(TRAJECTORIES)} (default lemniscate)")
    p.add_argument("--generations", type=_integer, default=None,
                   help=f"generations after the initial population (default {d['generations']}; "
                        "the paper gives none)")
    p.add_argument("--population", type=_integer, help=f"individuals (default {d['population']}, the paper's)")
    p.add_argument("--crossover", type=_number, help=f"crossover fraction (default {d['crossover']})")
    p.add_argument("--mutation", type=_number, help=f"mutation rate (default {d['mutation']})")
    p.add_argument("--elite", type=_number, help=f"elite fraction (default {d['elite']} = 5 %%)")
    p.add_argument("--seed", type=_integer, help=f"random seed (default {d['seed']})")
    p.add_argument("--bounds", action="append", default=[], metavar="NAME=LOW:HIGH",
                   help="gain bounds (repeatable); defaults: " + "; ".join(
                       f"{k} " + " ".join(f"{n}={lo:g}:{hi:g}" for n, (lo, hi) in b.items())
                       for k, b in ga.DEFAULT_BOUNDS.items()))
    _add_cluster_options(p)
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.json")
    p.add_argument("--force", action="store_true", help="start over even if a checkpoint exists")
    p.add_argument("--out", metavar="DIR", help="output directory (default results/tune-<kind>-<trajectory>)")
    p.add_argument("--gains-out", metavar="FILE",
                   help="gains file to update with the best gains if they beat the ones there "
                        "(e.g. gains/tuned.toml; default: write none)")
    p.add_argument("--accept-worse", action="store_true",
                   help="with --gains-out: write the new gains even if worse than those there")
    _add_system_options(p, trajectory=False)
    p.set_defaults(func=cmd_tune)
    b = sub.add_parser(
        "tune-bench", help="fitness evaluations per minute with 1 and 2 Dask workers",
        description="Time a batch of PID fitness evaluations (one closed-loop simulation each) "
                    "on a local Dask cluster with each worker count.")
    b.add_argument("--trajectory", help="curve (default lemniscate)")
    b.add_argument("--evaluations", type=_integer, default=8, help="evaluations per worker count (default 8)")
    b.add_argument("--workers", type=_integer, nargs="+", default=[1, 2], help="worker counts (default 1 2)")
    _add_system_options(b, trajectory=False)
    b.set_defaults(func=cmd_tune_bench)


def make_parser():
    p = _Parser(prog="python -m orchestrator",
                description="FMI co-simulation of AGV trajectory-tracking control "
                            "(Lyapunov and PID trackers, PI wheel-speed loops, hybrid AGV plant).",
                epilog="exit codes: 0 done; 1 run not completed (track lost, diverged, FMU "
                       "fault), build failed or cluster lost; 2 bad input (nothing run or "
                       "written); 130 interrupted (finished work saved)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    r = sub.add_parser("run", help="simulate one trajectory and write results/<label>/",
                       description="Simulate the Figure 2 system (or an SSP system) and write "
                                   "timeseries.csv, metrics.json and plots.")
    _add_system_options(r)
    r.add_argument("--system", metavar="PATH",
                   help="run an SSP system instead of TRAJECTORY: SystemStructure.ssd, its folder "
                        "or a .ssp (see export-ssp); --set/--replace/--stop/--step/--coupling apply")
    r.add_argument("--out", metavar="DIR",
                   help="results directory: new, empty or an earlier result (default results/<label>: "
                        "<trajectory>-<controller>, the scenario's or the system's name, +replacements)")
    r.add_argument("--no-plot", action="store_true", help="skip the PNG plots")
    from orchestrator.bounds import GB, MAX_OUTPUT
    r.add_argument("--max-output", dest="max_output", type=_number, default=MAX_OUTPUT / GB,
                   metavar="GB", help="refuse a run whose timeseries.csv would exceed this many "
                                      f"GB (default {MAX_OUTPUT / GB:g}; the free disk space "
                                      "is checked too)")
    r.add_argument("--dry-run", action="store_true",
                   help="check the system against its FMUs and print its wiring (every "
                        "connection, held input and linked parameter); simulate nothing")
    r.add_argument("--loop", choices=("auto", "c", "python"), default="auto",
                   help="stepping loop: the C kernel (c), the Python loop (python), or the kernel "
                        "when a C compiler is available (auto, default); the results are the same")
    r.add_argument("--animate", metavar="FILE.gif|.mp4|.html",
                   help="also render the run into this animation (see `animate`)")
    cli_animate.add_animation_options(r, _number, prefix="animate-")
    r.set_defaults(func=cmd_run)
    cli_animate.register(sub, _number)
    from orchestrator.commands import fmi_check, sweep
    sweep.register(sub, _add_system_options, _add_cluster_options, _integer)
    fmi_check.register(sub)
    w = sub.add_parser("wiring", help="print every connection of a system (run --dry-run)",
                       description="Check the system against its FMUs and print every "
                                   "connection (declared or by name), held input and linked "
                                   "parameter; nothing is simulated or written.")
    _add_system_options(w)
    w.add_argument("--system", metavar="PATH", help="an SSP system instead of TRAJECTORY")
    w.set_defaults(func=cmd_wiring)
    b = sub.add_parser("build", help="build all FMUs from sources/ into fmus/",
                       description="Build every FMU from sources/ into fmus/ (each in a subprocess).")
    b.set_defaults(func=cmd_build)
    e = sub.add_parser(
        "export-ssp", help="write the system as SSP 1.0 (SystemStructure.ssd, FMUs, .ssv, .ssp)",
        description="Write the Figure 2 system as an SSP 1.0 folder (SystemStructure.ssd, "
                    "resources/*.fmu, one .ssv per component) and a zipped .ssp, loadable by "
                    "libcosim, Ecos, OMSimulator and `run --system`.")
    _add_system_options(e)
    e.add_argument("--out", metavar="DIR", help="output folder: new, empty or an earlier export "
                                                "(default results/ssp/<label>)")
    e.set_defaults(func=cmd_export)
    _register_tune(sub)
    pp = sub.add_parser("paper", help="reproduce the paper: Table 3, Figures 7-18, REPORT.md",
                        description="Regenerate results/paper/: Table 3 next to the paper's, "
                                    "figures in the spirit of Figures 7-18, REPORT.md.")
    pp.add_argument("--only", action="append", metavar="TRAJECTORY",
                    help="only these trajectories (repeatable; default all three)")
    pp.add_argument("--gains", default=DEFAULTS["gains"], metavar="paper|tuned|FILE",
                    help=help_text("gains"))
    pp.add_argument("--out", metavar="DIR", help="output directory (default results/paper)")
    pp.add_argument("--fmus", choices=OPTION["fmus"].choices, help=help_text("fmus"))
    pp.add_argument("--workers", type=_integer, default=None,
                    help="local worker processes for the runs (default: one per core; 0 = in "
                         "this process)")
    pp.add_argument("--no-progress", action="store_true", help="no progress bar")
    pp.set_defaults(func=cmd_paper)
    from orchestrator.commands import studies as cli_studies
    cli_studies.register(sub, _add_cluster_options, _integer, _security)
    from orchestrator.benchmarking import bench, bench_warm
    bench.register(sub)
    bench_warm.register(sub)
    return p


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    """Entry point; returns the exit code."""
    # SIGTERM and SIGHUP (the terminal closed) stop a command as Ctrl-C does: what is finished
    # is saved (a SIGHUP that the shell ignores, nohup, stays ignored)
    previous = {s: signal.signal(s, _on_sigterm) for s in (signal.SIGTERM, signal.SIGHUP)
                if signal.getsignal(s) is not signal.SIG_IGN}
    t0 = time.perf_counter()
    try:
        args = make_parser().parse_args(argv)
        return args.func(args)
    except ConfigError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except BuildError as exc:
        print(f"build error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_INCOMPLETE
    except AgvCosimError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_INCOMPLETE
    except KeyboardInterrupt:
        print(f"interrupted after {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


MAX_ERROR = 400  # characters of an error line


def _one_line(exc):
    """The exception's text on one bounded line."""
    text = " ".join(str(exc).split())
    return text if len(text) <= MAX_ERROR else text[:MAX_ERROR - 4] + " ..."

