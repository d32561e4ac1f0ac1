"""``export-ssp``: the system as an SSP 1.0 folder and a zipped .ssp."""

from pathlib import Path

from orchestrator.building import build as fmu_build
from orchestrator.commands.options import EXIT_OK, add_system_options, system_options
from orchestrator.config import make_system
from orchestrator.cosim import fmu_store
from orchestrator.paths import RESULTS_DIR, relative
from orchestrator.ssp.export import export_ssp


def cmd_export(args):
    system = make_system(args.trajectory, **system_options(args))
    out = Path(args.out) if args.out else RESULTS_DIR / "ssp" / system.label
    if fmu_store.uses_project_fmus(system):
        fmu_build.ensure_built(log=lambda m: print(m))
    with fmu_store.fmu_lock(shared=True):
        paths = export_ssp(system, out)
    print(f"{system.label}: {relative(paths['ssd'])}")
    print(f"  archive {relative(paths['ssp'])}; run it with: python -m orchestrator run "
          f"--system {relative(paths['dir'])}")
    return EXIT_OK


def register(sub):
    """Add ``export-ssp`` to the subparsers ``sub``."""
    e = sub.add_parser(
        "export-ssp", help="write the system as SSP 1.0 (SystemStructure.ssd, FMUs, .ssv, .ssp)",
        description="Write the Figure 2 system as an SSP 1.0 folder (SystemStructure.ssd, "
                    "resources/*.fmu, one .ssv per component) and a zipped .ssp, loadable by "
                    "libcosim, Ecos, OMSimulator and `run --system`.")
    add_system_options(e)
    e.add_argument("--out", metavar="DIR", help="output folder: new, empty or an earlier export "
                                                "(default results/ssp/<label>)")
    e.set_defaults(func=cmd_export)
