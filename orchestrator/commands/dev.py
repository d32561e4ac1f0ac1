"""``dev``: the developer's tools, one sub-command each (``python -m orchestrator dev bench``).

``bench`` (speed and memory against the FMI floor), ``tune-bench`` (fitness evaluations per
minute), ``bench-warm`` (evaluations restored from saved FMU states), ``sweep-bench`` (sweep
points per second), ``fmi-bench`` (the loop on FMI 2.0 against FMI 3.0 FMUs) and
``fmi-check`` (the FMUs in external FMI tools). Their old top-level
names (``python -m orchestrator bench``, ...) stay as aliases, hidden from the help.
"""

import argparse

from orchestrator.benchmarking.bench import run_bench
from orchestrator.benchmarking.bench_fmi import fmi_bench
from orchestrator.benchmarking.bench_warm import bench_warm
from orchestrator.tuning.sweep_bench import sweep_bench
from orchestrator.commands import fmi_check
from orchestrator.commands.options import EXIT_OK, add_system_options, integer, system_options
from orchestrator.tuning.tune import tune_bench


def cmd_bench(args):
    return run_bench(quick=args.quick, repeat=args.repeat, hour=args.hour, no_hour=args.no_hour,
                     no_stock=args.no_stock, every=args.every,
                     fmus="python" if args.no_native else args.fmus,
                     animation=args.animation, json_path=args.json)


def _bench(p):
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 1 repeat, instrumented pass, floor and memory over 5 s "
                        "simulated, no stock-floor line, no process timing, no one-hour run")
    p.add_argument("--repeat", type=int, default=None, help="repeats per timing (default 3)")
    p.add_argument("--hour", type=float, default=3600.0, metavar="SECONDS",
                   help="simulated time of the long memory run (default 3600)")
    p.add_argument("--no-hour", action="store_true", help="skip the long memory run")
    p.add_argument("--no-stock", action="store_true",
                   help="skip the floor with pythonfmu's own get/set (reference line)")
    p.add_argument("--every", type=int, default=10, metavar="N",
                   help="outer-loop multiple for the multi-rate comparison (default 10)")
    p.add_argument("--fmus", choices=("both", "python", "native"), default="both",
                   help="the FMU sets to measure: both side by side (default), only the "
                        "pythonfmu set, or only the native set (orchestrator/benchmarking/bench_native.py)")
    p.add_argument("--no-native", action="store_true",  # an alias of --fmus python, hidden
                   help=argparse.SUPPRESS)
    p.add_argument("--animation", action="store_true",
                   help="only the render time of a 1000-frame animation (bench_animate.py)")
    p.add_argument("--json", metavar="FILE",
                   help="also write every figure, the targets, versions and git commit to FILE")
    p.set_defaults(func=cmd_bench)


def cmd_tune_bench(args):
    tune_bench(args.trajectory or "lemniscate", args.evaluations, tuple(args.workers),
               **system_options(args, trajectory=False))
    return EXIT_OK


def _tune_bench(p):
    p.add_argument("--trajectory", help="curve (default lemniscate)")
    p.add_argument("--evaluations", type=integer, default=8, help="evaluations per worker count (default 8)")
    p.add_argument("--workers", type=integer, nargs="+", default=[1, 2], help="worker counts (default 1 2)")
    add_system_options(p, trajectory=False)
    p.set_defaults(func=cmd_tune_bench)


def cmd_bench_warm(args):
    return bench_warm(args.fmus, args.evaluations, args.stop)


def _bench_warm(p):
    p.add_argument("--fmus", choices=("native", "python"), default="native")
    p.add_argument("--evaluations", type=int, default=10, metavar="N")
    p.add_argument("--stop", type=float, default=10.0, metavar="SECONDS",
                   help="simulated time of each evaluation (default 10)")
    p.set_defaults(func=cmd_bench_warm)


def cmd_fmi_bench(args):
    return fmi_bench(args.fmus, args.repeat, args.stop, args.controller, args.sensor)


def _fmi_bench(p):
    p.add_argument("--fmus", choices=("both", "python", "native"), default="both",
                   help="the FMU sets to measure (default both)")
    p.add_argument("--repeat", type=integer, default=3, help="timed runs per version and loop (default 3)")
    p.add_argument("--stop", type=float, default=40.0, metavar="SECONDS",
                   help="simulated time of each run (default 40)")
    p.add_argument("--controller", default="lpc", metavar="NAME",
                   help="the tracker of the run (as run --controller; default lpc)")
    p.add_argument("--sensor", action="store_true", help="put the pose sensor in the loop")
    p.set_defaults(func=cmd_fmi_bench)


def cmd_sweep_bench(args):
    sweep_bench(points=args.points, workers=args.workers, fmus=args.fmus)
    return EXIT_OK


def _sweep_bench(p):
    p.add_argument("--points", type=integer, default=100, help="points (default 100)")
    p.add_argument("--workers", type=integer, default=2, help="Dask workers (default 2; 0 = "
                                                              "in this process)")
    p.add_argument("--fmus", choices=("python", "native"), default="native",
                   help="FMU set (default native)")
    p.set_defaults(func=cmd_sweep_bench)


# name -> (help, description, function adding the options)
TOOLS = {
    "bench": ("time the 40 s lemniscate run against the FMI floor; peak memory",
              "Speed and memory benchmark (see orchestrator/benchmarking/bench.py). Each part "
              "runs in its own subprocess; timings are the best of --repeat runs.", _bench),
    "tune-bench": ("fitness evaluations per minute with 1 and 2 Dask workers",
                   "Time a batch of PID fitness evaluations (one closed-loop simulation each) "
                   "on a local Dask cluster with each worker count.", _tune_bench),
    "bench-warm": ("speed-up of tune/studies evaluations started from saved FMU states",
                   "Cold versus warm evaluations (orchestrator/benchmarking/bench_warm.py).",
                   _bench_warm),
    "sweep-bench": ("points per second of a 100-point native sweep",
                    "Time a sweep of lemniscate points (tracker.K) and print points per second "
                    "against the goal of 20 (2 workers, native FMUs, 100 points).", _sweep_bench),
    "fmi-bench": ("the stepping loop on the FMI 2.0 and FMI 3.0 FMUs side by side",
                  "Time the 40 s lemniscate run on both FMI versions of each FMU set, per loop and "
                  "per FMU, and check both give the same bytes (orchestrator/benchmarking/bench_fmi.py).",
                  _fmi_bench),
    "fmi-check": (fmi_check.HELP, fmi_check.DESCRIPTION, fmi_check.add_arguments),
}


def register(sub):
    """Add ``dev`` with one sub-command per tool, and each tool's old top-level name as an
    alias that the help does not list (a parser added without ``help`` is not listed)."""
    d = sub.add_parser("dev", help="developer tools: bench, tune-bench, bench-warm, "
                                   "sweep-bench, fmi-bench, fmi-check",
                       description="The developer's tools: benchmarks and external FMI checks.")
    tools = d.add_subparsers(dest="tool", metavar="TOOL", parser_class=type(d))
    tools.required = True
    for name, (text, description, add) in TOOLS.items():
        add(tools.add_parser(name, help=text, description=description))
        add(sub.add_parser(name, description=description))  # the old name, hidden
