"""``dev fmi-check``: the built FMUs in the FMU Compliance Checker and fmusim (both
external); :mod:`.dev` registers it. ``--fmi 3`` (the ``fmi`` setting's row of
:data:`orchestrator.defaults.OPTIONS`) checks ``fmus/fmi3/`` in fmusim."""

import os
from pathlib import Path

from orchestrator.building.fmi_tools import CHECKER_FMI, TIMEOUT, check_fmus, report
from orchestrator.commands.options import add_setting
from orchestrator.paths import FMU_DIR


def cmd_fmi_check(args):
    """Print the table of :func:`orchestrator.building.fmi_tools.check_fmus`; exit 0 only if
    every run passed and every native twin wrote its pythonfmu twin's CSV."""
    fmu_dir = args.fmu_dir or (Path(FMU_DIR) / "fmi3" if args.fmi == 3 else FMU_DIR)
    text, ok = report(check_fmus(fmu_dir, checker=args.checker, fmusim=args.fmusim,
                                 state=args.state, timeout=args.timeout, fmi=args.fmi))
    print(text)
    return 0 if ok else 1


HELP = "run the FMU Compliance Checker and fmusim on every FMU"
DESCRIPTION = ("Run the FMU Compliance Checker (fmuCheck) and/or fmusim, built outside this "
               "project (docs/fmi-notes.md), on every FMU of the FMU directory over its "
               "DefaultExperiment, and compare each native twin's output with its pythonfmu "
               "FMU's and each CSV (columns, finite values) with the project's own run of the "
               "FMU; print the table with computed verdicts; exit 1 unless all passed.")


def add_arguments(p):
    """Add ``fmi-check``'s options to its parser ``p``."""
    p.add_argument("--checker", default=os.environ.get("AGV_FMUCHECK") or None, metavar="PATH",
                   help="the checker's executable (default $AGV_FMUCHECK)")
    p.add_argument("--fmusim", default=os.environ.get("AGV_FMUSIM") or None, metavar="PATH",
                   help="fmusim's executable (default $AGV_FMUSIM)")
    p.add_argument("--state", action="store_true",
                   help="also a state round trip through fmusim on every FMU (save at 1 s, "
                        "restore in a new process, compare with one run to 2 s)")
    p.add_argument("--timeout", type=float, default=TIMEOUT, metavar="SECONDS",
                   help=f"most one tool run on one FMU may take (default {TIMEOUT}); a tool still "
                        "running then is killed with every process it started, and the command "
                        "stops with a one-line error naming the tool and the FMU")
    add_setting(p, "fmi", default=2,
                help="the FMI version of the FMUs to check: 2 (default; fmus/) or 3 (fmus/fmi3/, "
                     "in fmusim only, as co-simulation and, for an FMU that declares Model "
                     f"Exchange, the plant, also as Model Exchange on CVODE; {CHECKER_FMI}, so "
                     "a --checker is skipped with that reason)")
    p.add_argument("--fmu-dir", default=None, metavar="DIR",
                   help="the FMUs to check (default fmus/, or fmus/fmi3/ with --fmi 3, as `build` "
                        "writes them)")
    p.set_defaults(func=cmd_fmi_check)
