"""Where the project keeps its files: the checkout's root and the folders below it.

Every other module takes these paths from here. Files the project writes name project files
relative to ``ROOT`` (:func:`relative`), never by a path of the machine that made them.
"""

import os
from pathlib import Path

from .errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent
# built FMUs (not committed); AGV_COSIM_FMU_DIR puts them elsewhere (the tests use a
# temporary directory, so a test session never touches the checkout's fmus/)
FMU_DIR = Path(os.environ.get("AGV_COSIM_FMU_DIR") or ROOT / "fmus").resolve()
RESULTS_DIR = ROOT / "results"  # default home of every result the project writes
GAINS_DIR = ROOT / "gains"  # committed gains files
SOURCES_DIR = ROOT / "sources"  # FMU sources (never imported by the orchestrator)
BUILD_DIR = ROOT / "build"  # compiled kernel, bench FMUs (not committed)


def relative(path):
    """``path`` relative to the project root when it lies inside it (as a POSIX string), else
    the path as given: what the project writes into its outputs."""
    p = Path(os.path.abspath(path))
    try:
        return p.relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def require_checkout(what):
    """Raise :class:`ConfigError` unless the project's own files (``sources/`` and
    ``gains/``) lie beside the orchestrator package: ``what`` needs them. They do in a clone
    installed with ``pip install -e``; a plain ``pip install`` copies only the package."""
    if not ((SOURCES_DIR / "agv_laws").is_dir() and GAINS_DIR.is_dir()):
        raise ConfigError(f"{what} needs the project's checkout (sources/ and gains/ beside the "
                          f"orchestrator package, not found in {ROOT}); install from a clone "
                          "with pip install -e <clone> (a plain pip install copies only the "
                          "package), or run an SSD/SSP of your own FMUs with --system")
