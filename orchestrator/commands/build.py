"""``build``: every FMU from sources/ into fmus/, or a user's own FMU from its script."""

from orchestrator.building import build as fmu_build
from orchestrator.building.user import build_user_fmu
from orchestrator.commands.options import EXIT_OK
from orchestrator.paths import shown


def cmd_build(args):
    if args.script:
        fmu = build_user_fmu(args.script, args.out or ".", log=print)
        print(f"wrote {shown(fmu)}")
        return EXIT_OK
    names = fmu_build.build(log=lambda m: print(m))
    print(f"{len(names)} FMU(s) in fmus/")
    return EXIT_OK


def register(sub):
    """Add ``build`` to the subparsers ``sub``."""
    b = sub.add_parser("build", help="build all FMUs from sources/ into fmus/, or your own with --script",
                       description="Build every FMU from sources/ into fmus/ (each in a subprocess); "
                                   "with --script, build your own pythonfmu FMU from its script, "
                                   "bundling the project's helper package agv_laws under a name of "
                                   "the FMU's own (<script>_laws), so it keeps running beside later "
                                   "versions of the project's FMUs (docs/extending.md).")
    b.add_argument("--script", metavar="FILE.py", help="your FMU's script (one Fmi2Slave class)")
    b.add_argument("--out", metavar="DIR", help="with --script: the directory for the FMU (default .)")
    b.set_defaults(func=cmd_build)
