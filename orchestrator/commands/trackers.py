"""``trackers``: Table 3 with every controller (the built-in ones and the user's own,
``--add LABEL=PATH.fmu``) -> results/trackers/."""

import sys
from pathlib import Path

from orchestrator.commands.options import EXIT_INCOMPLETE, EXIT_OK
from orchestrator.paths import relative
from orchestrator.reports.trackers import TRACKERS_DIR, run_trackers


def cmd_trackers(args):
    out = Path(args.out) if args.out else TRACKERS_DIR
    rows = run_trackers(out=out, fmus=args.fmus, gains=args.gains or "tuned",
                        log=lambda m: print(m, file=sys.stderr))
    print(f"wrote {relative(out)} ({len(rows)} runs: TRACKERS.md, trackers.csv, "
          "trackers_paths.png)")
    return EXIT_OK if all(r["completed"] for r in rows) else EXIT_INCOMPLETE


def register(sub):
    """Add ``trackers`` to the subparsers ``sub``."""
    t = sub.add_parser("trackers", help="Table 3 with four controllers: LPC, PID, pure pursuit, "
                                        "Stanley -> results/trackers/",
                       description="Run the LPC, the PID, pure pursuit and Stanley on all three "
                                   "curves (default reading, tuned gains) and write TRACKERS.md "
                                   "(both error definitions, computed verdicts), trackers.csv and "
                                   "trackers_paths.png.")
    t.add_argument("--fmus", choices=("python", "native"), default="native",
                   help="FMU set (default native: bitwise the python set's runs)")
    t.add_argument("--gains", metavar="paper|tuned|FILE", help="gains file (default tuned)")
    t.add_argument("--out", metavar="DIR", help="results directory (default results/trackers)")
    t.set_defaults(func=cmd_trackers)
