"""``build``: every FMU from sources/ into fmus/."""

from orchestrator.building import build as fmu_build
from orchestrator.commands.options import EXIT_OK


def cmd_build(args):
    names = fmu_build.build(log=lambda m: print(m))
    print(f"{len(names)} FMU(s) in fmus/")
    return EXIT_OK


def register(sub):
    """Add ``build`` to the subparsers ``sub``."""
    b = sub.add_parser("build", help="build all FMUs from sources/ into fmus/",
                       description="Build every FMU from sources/ into fmus/ (each in a subprocess).")
    b.set_defaults(func=cmd_build)
