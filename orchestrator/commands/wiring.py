"""``run --dry-run``: check a system against its FMUs and print every connection; the
hidden ``wiring`` command is its old spelling (an alias of ``run --dry-run``)."""

import sys

from orchestrator.building import build as fmu_build
from orchestrator.commands.options import EXIT_OK, add_system_options, system_options
from orchestrator.config import make_system
from orchestrator.cosim import fmu_store
from orchestrator.cosim.system import topological_order, validate
from orchestrator.cosim.wiring import wiring, wiring_text


def print_wiring(system):
    """Validate ``system`` against its FMUs and print every connection (nothing runs)."""
    if fmu_store.uses_project_fmus(system):
        fmu_build.ensure_built(log=lambda m: print(m, file=sys.stderr))
    with fmu_store.fmu_lock(shared=True):
        files = validate(system)
    print(f"{system.label}: order {', '.join(topological_order(system))}")
    print("\n".join(wiring_text(wiring(system, files))))
    return EXIT_OK


def cmd_wiring(args):
    return print_wiring(make_system(args.trajectory, **system_options(args)))


def register(sub):
    """Add the hidden ``wiring`` alias of ``run --dry-run`` (not listed in the help)."""
    w = sub.add_parser("wiring", description="The same as `run --dry-run`: check the system "
                                             "against its FMUs and print every connection.")
    add_system_options(w)
    w.add_argument("--system", metavar="PATH", help="an SSP system instead of TRAJECTORY")
    w.set_defaults(func=cmd_wiring)
