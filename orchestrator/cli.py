"""Command line: ``python -m orchestrator {run,build,...}``.

Exit codes: 0 run finished (or command succeeded); 1 the run did not complete
(track lost, diverged, FMU fault) or a build failed; 2 bad input (nothing
simulated, nothing written); 130 interrupted (what was finished is saved).
"""

import argparse
import importlib
import os
import signal
import sys
import time
from pathlib import Path

from .errors import AgvCosimError, BuildError, ConfigError

EXIT_OK, EXIT_INCOMPLETE, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
# Modules that add subcommands: each has register(subparsers) setting func=.
COMMAND_MODULES = ["tune", "ssp", "paper", "studies", "bench"]


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit code 2."""

    def error(self, message):
        raise ConfigError(message)


def _add_system_options(p):
    from .system import COUPLINGS
    p.add_argument("--controller", default=None, choices=("lpc", "pid"),
                   help="trajectory tracker: lpc (Lyapunov, default) or pid")
    p.add_argument("--gains", default="tuned", metavar="paper|tuned|FILE",
                   help="PID tracker and PI gains: tuned (gains/tuned.toml, default), paper "
                        "(Table 2, gains/paper.toml) or a TOML file; --set and scenarios override")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="COMP.VAR=VALUE",
                   help="override a parameter, e.g. --set plant.L_b=1.2 --set tracker.K=1.0 (repeatable)")
    p.add_argument("--replace", action="append", default=[], metavar="COMP=PATH.fmu",
                   help="use another FMU file for a component, e.g. --replace pi_left=my_pi.fmu")
    p.add_argument("--scenario", metavar="FILE.toml",
                   help="TOML file with trajectory, controller, stop, step, coupling, "
                        "[parameters.COMP], [fmus], [every] (see README)")
    p.add_argument("--stop", type=float, default=None, help="stop time [s] (default 40)")
    p.add_argument("--step", type=float, default=None, help="communication step [s] (default 0.001)")
    p.add_argument("--coupling", choices=COUPLINGS, default=None,
                   help="gs: Gauss-Seidel in Figure 2 order (default); jacobi: all on previous outputs")
    p.add_argument("--step-timeout", type=float, default=None, metavar="SECONDS",
                   help="stop with a fault when one FMU call takes longer than this wall time")
    p.add_argument("--every", action="append", default=[], metavar="COMP=N",
                   help="step COMP every N base steps (multi-rate), e.g. --every planner=10")


def apply_overrides(system, args):
    """Apply --replace, --set, --every, --stop, --step, --coupling, --step-timeout."""
    from . import system as S
    for r in getattr(args, "replace", None) or []:
        S.apply_replace(system, r)
    for a in getattr(args, "sets", None) or []:
        S.apply_set(system, a)
    for a in getattr(args, "every", None) or []:
        comp, _, n = a.partition("=")
        try:
            k = int(n)
        except ValueError:
            raise ConfigError(f"--every expects COMP=N with an integer N >= 1, got {a!r}") from None
        S._component(system, comp.strip()).every = k
    for attr in ("stop", "step", "coupling", "step_timeout"):
        if getattr(args, attr, None) is not None:
            setattr(system, attr, getattr(args, attr))


def build_system(args, trajectory):
    """The System for parsed CLI options (validated later by the master)."""
    from . import system as S
    if getattr(args, "system", None):  # run --system PATH: an SSD/SSP (orchestrator.ssp)
        from .ssp import system_from_args
        return system_from_args(args)
    scenario = S.load_scenario(args.scenario) if args.scenario else {}
    trajectory = trajectory or scenario.get("trajectory")
    if trajectory is None:
        raise ConfigError(f"no trajectory given; allowed: {', '.join(S.TRAJECTORIES)}")
    controller = args.controller or scenario.get("controller", "lpc")
    sysm = S.figure2_system(trajectory, controller)
    base = os.path.dirname(os.path.abspath(args.scenario)) if args.scenario else "."
    S.apply_scenario(sysm, scenario, base)
    apply_overrides(sysm, args)
    from .tune import gains_for_run  # gains fill what the scenario and --set leave unset
    gains_for_run(args, sysm, trajectory, controller)
    return sysm


def _uses_project_fmus(system):
    from .system import FMU_DIR
    return any(Path(c.fmu).resolve().parent == FMU_DIR.resolve() for c in system.components.values())


def cmd_run(args):
    from . import build as B
    from .master import simulate
    from .metrics import result_metrics
    from .results import write_run
    from .system import RESULTS_DIR
    system = build_system(args, args.trajectory)
    if _uses_project_fmus(system):
        built = B.ensure_built(log=lambda m: print(m, file=sys.stderr))
        if built:
            print(f"built {len(built)} FMU(s) into fmus/", file=sys.stderr)
    out = Path(args.out) if args.out else RESULTS_DIR / system.label
    announced = []

    def progress(done, total):  # first call: every FMU instantiated and initialised
        if not announced:
            announced.append(done)
            print(f"simulating {system.label}: {system.stop:g} s in steps of {system.step:g} s",
                  file=sys.stderr, flush=True)

    result = simulate(system, lock=lambda: B.fmu_lock(shared=True), progress=progress,
                      loop=args.loop)
    if result.loop == "python" and args.loop == "auto":
        from .kernel import unavailable
        print(f"note: stepped with the Python loop (same results, slower): {unavailable()}",
              file=sys.stderr)
    result.label = system.label
    metrics = result_metrics(result)
    write_run(out, result, metrics, plot=not args.no_plot, command=sys.argv)
    _summary(result, metrics, out)
    if result.reason == "interrupted":
        return EXIT_INTERRUPTED
    return EXIT_OK if result.completed else EXIT_INCOMPLETE


def _summary(result, metrics, out):
    rtf = result.t_end / result.wall_loop if result.wall_loop > 0 else float("inf")
    print(f"{result.label}: {result.reason} at t = {result.t_end:g} s"
          + (f" ({result.message})" if result.message else ""))
    if metrics:
        print("  " + "  ".join(f"{k} {metrics[k]:.5g}" for k in ("MAE", "RMSE", "ME", "STD", "MAX"))
              + f" [m]  YAR {metrics['YAR']:.5g} [rad/s]")
    print(f"  loop wall time {result.wall_loop:.3f} s ({result.loop} loop), real-time factor {rtf:.1f}; "
          f"results in {out}")


def cmd_build(args):
    from . import build as B
    names = B.build(log=lambda m: print(m))
    print(f"{len(names)} FMU(s) in {B.FMU_DIR}")
    return EXIT_OK


def make_parser():
    from .system import TRAJECTORIES
    p = _Parser(prog="python -m orchestrator",
                description="FMI co-simulation of AGV trajectory-tracking control "
                            "(Lyapunov and PID trackers, PI wheel-speed loops, hybrid AGV plant).",
                epilog="exit codes: 0 done; 1 run not completed (track lost, diverged, FMU "
                       "fault) or build failed; 2 bad input (nothing run or written); "
                       "130 interrupted (finished work saved)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    r = sub.add_parser("run", help="simulate one trajectory and write results/<trajectory>-<controller>/",
                       description="Simulate the Figure 2 system and write timeseries.csv, "
                                   "metrics.json and plots.")
    r.add_argument("trajectory", nargs="?", metavar="TRAJECTORY",
                   help=f"one of: {', '.join(TRAJECTORIES)} (or given by --scenario)")
    _add_system_options(r)
    r.add_argument("--system", metavar="PATH",
                   help="run an SSP system instead of TRAJECTORY: SystemStructure.ssd, its folder "
                        "or a .ssp (see export-ssp); --set/--replace/--stop/--step/--coupling apply")
    r.add_argument("--out", metavar="DIR", help="results directory (default results/<trajectory>-<controller>)")
    r.add_argument("--no-plot", action="store_true", help="skip the PNG plots")
    r.add_argument("--loop", choices=("auto", "c", "python"), default="auto",
                   help="stepping loop: the C kernel (c), the Python loop (python), or the kernel "
                        "when a C compiler is available (auto, default); the results are the same")
    r.set_defaults(func=cmd_run)
    b = sub.add_parser("build", help="build all FMUs from sources/ into fmus/",
                       description="Build every FMU from sources/ into fmus/ (each in a subprocess).")
    b.set_defaults(func=cmd_build)
    for name in COMMAND_MODULES:
        importlib.import_module(f"orchestrator.{name}").register(sub)
    return p


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    """Entry point; returns the exit code."""
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    t0 = time.perf_counter()
    try:
        args = make_parser().parse_args(argv)
        return args.func(args)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BuildError as exc:
        print(f"build error: {exc}", file=sys.stderr)
        return EXIT_INCOMPLETE
    except AgvCosimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INCOMPLETE
    except KeyboardInterrupt:
        print(f"interrupted after {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
