"""``trackers``: Table 3 with every controller (the built-in ones and the user's own,
``--add LABEL=PATH.fmu``) -> results/trackers/."""

import sys
from pathlib import Path

from orchestrator.commands.options import EXIT_INCOMPLETE, EXIT_OK, add_setting, integer
from orchestrator.config import parse_assignments
from orchestrator.cosim.system import TRAJECTORIES
from orchestrator.errors import ConfigError
from orchestrator.paths import relative
from orchestrator.reports.trackers import TRACKERS_DIR, run_trackers


def tune_bounds(items):
    """``["LABEL.param=LOW:HIGH", ...]`` as ``{LABEL: {param: (LOW, HIGH)}}``."""
    out = {}
    for item in items or ():
        name, eq, rng = item.partition("=")
        label, dot, param = name.strip().rpartition(".")
        lo, colon, hi = rng.partition(":")
        if not (eq and dot and label and param and colon):
            raise ConfigError(f"--tune expects LABEL.param=LOW:HIGH, e.g. mine.K=0.1:10, got {item!r}")
        try:
            out.setdefault(label, {})[param] = (float(lo), float(hi))
        except ValueError:
            raise ConfigError(f"--tune {name.strip()}: LOW and HIGH must be numbers, "
                              f"got {rng!r}") from None
    return out


def cmd_trackers(args):
    out = Path(args.out) if args.out else TRACKERS_DIR
    rows = run_trackers(curves=args.curves or tuple(TRAJECTORIES), out=out, fmus=args.fmus,
                        gains=args.gains or "tuned", log=lambda m: print(m, file=sys.stderr),
                        add=parse_assignments(args.add, "--add", str),
                        tune=tune_bounds(args.tune), scenario=args.scenario,
                        seeds=args.seeds, workers=args.workers)
    print(f"wrote {relative(out)} ({len(rows)} runs: TRACKERS.md, trackers.csv, "
          "trackers_paths.png)")
    return EXIT_OK if all(r["completed"] for r in rows) else EXIT_INCOMPLETE


def register(sub):
    """Add ``trackers`` to the subparsers ``sub``."""
    t = sub.add_parser("trackers", help="Table 3 with every controller (LPC, PID, pure pursuit, "
                                        "Stanley, yours) -> results/trackers/",
                       description="Run the LPC, the PID, pure pursuit, Stanley and any tracker "
                                   "added with --add on the curves (default reading, tuned "
                                   "gains) and write TRACKERS.md (every error definition, "
                                   "computed verdicts), trackers.csv and trackers_paths.png.")
    t.add_argument("--add", action="append", default=[], metavar="LABEL=PATH.fmu",
                   help="a tracker FMU of your own, in place of the LPC's tracker (wired by "
                        "name), as the row LABEL (repeatable)")
    t.add_argument("--tune", action="append", default=[], metavar="LABEL.param=LOW:HIGH",
                   help="tune that parameter of the tracker added as LABEL within [LOW, HIGH] "
                        "per curve first, by fitness (44) with the built-in rows' GA budget "
                        "(repeatable)")
    t.add_argument("--curves", nargs="+", choices=tuple(TRAJECTORIES), metavar="TRAJECTORY",
                   help=f"the curves (default all: {', '.join(TRAJECTORIES)})")
    t.add_argument("--scenario", metavar="FILE.toml", help="a scenario file for every run")
    t.add_argument("--seeds", type=integer, nargs="+", metavar="SEED",
                   help="run every row once per sensor.seed and report the means over them")
    add_setting(t, "fmus", default="native",
                help="FMU set (default native: bitwise the python set's runs)")
    add_setting(t, "gains", help="gains file (default tuned)")
    t.add_argument("--out", metavar="DIR", help="results directory (default results/trackers)")
    t.add_argument("--workers", type=integer, default=None,
                   help="--tune: local Dask worker processes (default one per core; 0 = in "
                        "this process)")
    t.set_defaults(func=cmd_trackers)
