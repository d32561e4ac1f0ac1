"""``run``: simulate one trajectory (or an SSP system) and write ``results/<label>/``;
``run --dry-run`` prints the system's wiring instead (:mod:`.wiring`)."""

import argparse
import sys
from pathlib import Path

from orchestrator.api import Run
from orchestrator.bounds import GB, MAX_OUTPUT, check_recording
from orchestrator.building import build as fmu_build
from orchestrator.commands.options import (EXIT_INCOMPLETE, EXIT_INTERRUPTED, EXIT_OK,
                                           add_system_options, number, system_options)
from orchestrator.commands.wiring import print_wiring
from orchestrator.config import make_system
from orchestrator.cosim import fmu_store
from orchestrator.cosim.kernel import unavailable
from orchestrator.cosim.master import simulate
from orchestrator.cosim.system import validate
from orchestrator.errors import ConfigError
from orchestrator.files import check_output_dir
from orchestrator.outputs.results import command_line, git_state
from orchestrator.paths import FMU_DIR, RESULTS_DIR, relative, shown
from orchestrator.signals import deferred_signals, shielded


def register(sub):
    """Add ``run`` to the subparsers ``sub``."""
    r = sub.add_parser("run", help="simulate one trajectory and write results/<label>/",
                       description="Simulate the Figure 2 system (or an SSP system) and write "
                                   "timeseries.csv, metrics.json and plots.")
    add_system_options(r)
    r.add_argument("--system", metavar="PATH",
                   help="run an SSP system instead of TRAJECTORY: SystemStructure.ssd, its folder "
                        "or a .ssp (see export-ssp); --set/--replace/--stop/--step/--coupling apply")
    r.add_argument("--out", metavar="DIR",
                   help="results directory: new, empty or an earlier result (default results/<label>: "
                        "<trajectory>-<controller>, the scenario's or the system's name, +replacements)")
    r.add_argument("--no-plot", action="store_true", help="skip the PNG plots")
    r.add_argument("--max-output", dest="max_output", type=number, default=MAX_OUTPUT / GB,
                   metavar="GB", help="refuse a run whose timeseries.csv would exceed this many "
                                      f"GB (default {MAX_OUTPUT / GB:g}; the free disk space "
                                      "is checked too)")
    r.add_argument("--dry-run", action="store_true",
                   help="check the system against its FMUs and print its wiring (every "
                        "connection, held input and linked parameter); simulate nothing")
    # a developer's option, hidden from the help: both loops give bitwise the same results
    r.add_argument("--loop", choices=("auto", "c", "python"), default="auto",
                   help=argparse.SUPPRESS)
    r.set_defaults(func=cmd_run)


def cmd_run(args):
    git_state()  # the commit and the tree's state as the run starts
    system = make_system(args.trajectory, **system_options(args))
    if args.dry_run:
        return print_wiring(system)
    out = Path(args.out) if args.out else RESULTS_DIR / system.label
    check_output_dir(out, kind="run")  # before anything is simulated
    if fmu_store.uses_project_fmus(system):
        built = fmu_build.ensure_built(log=lambda m: print(m, file=sys.stderr))
        if built:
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
    if not (max_output > 0 and max_output < float("inf")):
        raise ConfigError(f"--max-output must be a finite number of GB > 0, got {max_output:g}")
    with fmu_store.fmu_lock(shared=True):
        files = validate(system)
    columns = 1 + sum(1 for f in files.values() for v in f.md.modelVariables
                      if v.causality == "output" and v.type == "Real")
    check_recording(system.stop, system.step, columns, out, cap=max_output * GB)


def _run_and_save(system, args, out, stop):
    announced = []

    def progress(done, total):  # first call (done = 0): every FMU initialised, no step yet
        if not announced:
            announced.append(done)
            print(f"simulating {system.label}: {system.stop:g} s in steps of {system.step:g} s",
                  file=sys.stderr, flush=True)

    result = simulate(system, lock=lambda: fmu_store.fmu_lock(shared=True), progress=progress,
                      loop=args.loop, stop=stop)
    if result.loop == "python" and args.loop == "auto":
        me = any(c.interface == "me" for c in system.components.values())  # the kernel may be there
        why = "a Model Exchange plant is stepped by the Python loop only" if me else unavailable()
        print(f"note: stepped with the Python loop (same results, slower): {why}", file=sys.stderr)
    result.label = system.label
    run = Run(system, result)
    with shielded(stop):  # signals, a second one too, wait until the results are written
        run.save(out, plot=not args.no_plot, command=command_line())
    _summary(run, out)
    if result.reason == "interrupted":
        return EXIT_INTERRUPTED
    return EXIT_OK if result.completed else EXIT_INCOMPLETE


def _summary(run, out):
    r = run.result
    rtf = r.t_end / r.wall_loop if r.wall_loop > 0 else float("inf")
    print(f"{run.system.label}: {r.reason} at t = {r.t_end:g} s" + (f" ({r.message})" if r.message else ""))
    for name, m in run.errors.items():
        print(f"  {name} error: " + "  ".join(f"{k} {m[k]:.5g}" for k in ("MAE", "RMSE", "ME", "STD", "MAX"))
              + f" [m]  YAR {m['YAR']:.5g} [rad/s]")
    print(f"  loop wall time {r.wall_loop:.3f} s ({r.loop} loop), real-time factor {rtf:.1f}; "
          f"results in {shown(out)}")
