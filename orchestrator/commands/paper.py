"""``paper``: regenerate results/paper/ (Table 3, Figures 7-18, REPORT.md)."""

from orchestrator.commands.options import EXIT_OK, add_setting, integer
from orchestrator.defaults import DEFAULTS
from orchestrator.paths import relative
from orchestrator.reports.paper.run import run_paper


def cmd_paper(args):
    rows, results, wall, out = run_paper(curves=args.only or None, gains=args.gains, out=args.out,
                                         progress=not args.no_progress, workers=args.workers,
                                         fmus=args.fmus)
    for r in rows:
        print(f"{r['trajectory']:>10}: MAE LPC {r['MAE_lpc_cm']:.3g} cm, PID {r['MAE_pid_cm']:.3g} cm "
              f"({r['MAE_improvement_pct']:+.1f} %)")
    print(f"wrote {relative(out)} in {wall:.1f} s")
    return EXIT_OK


def register(sub):
    """Add ``paper`` to the subparsers ``sub``."""
    pp = sub.add_parser("paper", help="reproduce the paper: Table 3, Figures 7-18, REPORT.md",
                        description="Regenerate results/paper/: Table 3 next to the paper's, "
                                    "figures in the spirit of Figures 7-18, REPORT.md.")
    pp.add_argument("--only", action="append", metavar="TRAJECTORY",
                    help="only these trajectories (repeatable; default all three)")
    add_setting(pp, "gains", default=DEFAULTS["gains"])
    pp.add_argument("--out", metavar="DIR", help="output directory (default results/paper)")
    add_setting(pp, "fmus")
    pp.add_argument("--workers", type=integer, default=None,
                    help="local worker processes for the runs (default: one per core; 0 = in "
                         "this process)")
    pp.add_argument("--no-progress", action="store_true", help="no progress bar")
    pp.set_defaults(func=cmd_paper)
