"""Where the project keeps its files: the checkout's root and the folders below it.

Every other module takes these paths from here. Files the project writes name project files
relative to ``ROOT`` (:func:`relative`), never by a path of the machine that made them.

Two layouts. In a checkout (``pip install -e <clone>``) ``ROOT`` is the clone: the FMU
sources, gains and scenarios are its folders, FMUs are built into ``fmus/``, results go to
``results/``. A wheel (``pip install <clone>``) carries the same project files inside the
package, in ``orchestrator/_project/`` (pyproject.toml), which is then ``ROOT``; as
site-packages is no place to write, FMUs and compiled helpers go to a per-user cache
(``$XDG_CACHE_HOME/agv-cosim``, default ``~/.cache/agv-cosim``) and results to ``results/``
in the working directory.
"""

import os
from pathlib import Path

from orchestrator.errors import ConfigError

PACKAGE = Path(__file__).resolve().parent
CHECKOUT = PACKAGE.parent
WHEEL_DATA = PACKAGE / "_project"  # a wheel's copy of sources/, gains/, scenarios/, bench_models/
# one stat each when the package is imported: which of the two layouts this is
INSTALLED = not (CHECKOUT / "sources" / "agv_laws").is_dir() and (WHEEL_DATA / "gains").is_dir()
ROOT = WHEEL_DATA if INSTALLED else CHECKOUT
CACHE_DIR = Path(os.environ.get("XDG_CACHE_HOME") or Path("~/.cache").expanduser()) / "agv-cosim"
# built FMUs (not committed); AGV_COSIM_FMU_DIR puts them elsewhere (the tests use a
# temporary directory, so a test session never touches the checkout's fmus/)
FMU_DIR = Path(os.environ.get("AGV_COSIM_FMU_DIR")
               or (CACHE_DIR / "fmus" if INSTALLED else ROOT / "fmus")).resolve()
# default home of every result the project writes (a wheel: relative, so the working directory)
RESULTS_DIR = Path("results") if INSTALLED else ROOT / "results"
GAINS_DIR = ROOT / "gains"  # committed gains files
SOURCES_DIR = ROOT / "sources"  # FMU sources (never imported by the orchestrator)
BUILD_DIR = CACHE_DIR / "build" if INSTALLED else ROOT / "build"  # compiled kernel, bench FMUs


def relative(path):
    """``path`` relative to the project root when it lies inside it (as a POSIX string), in a
    wheel ``<cache>/...`` inside the cache, else the path as given: what the project writes
    into its outputs."""
    p = Path(os.path.abspath(path))
    try:
        return p.relative_to(ROOT).as_posix()
    except ValueError:
        pass
    if INSTALLED:  # a wheel's FMUs and helpers live in the user's cache: named from there
        try:
            return "<cache>/" + p.relative_to(CACHE_DIR).as_posix()
        except ValueError:
            pass
    return str(path)


def shown(path):
    """``path`` as a message to the user names it: relative to the working directory when it
    lies inside it, else absolute (a checkout's ``results/`` seen from elsewhere)."""
    p = Path(os.path.abspath(path))
    try:
        return p.relative_to(Path.cwd()).as_posix() or "."
    except ValueError:
        return str(p)


def require_checkout(what):
    """Raise :class:`ConfigError` unless the project's own files (``sources/`` and ``gains/``)
    are where ``ROOT`` says: ``what`` needs them. A clone and a wheel both have them; the
    package directory copied alone (or a wheel built without them) does not."""
    if not ((SOURCES_DIR / "agv_laws").is_dir() and GAINS_DIR.is_dir()):
        raise ConfigError(f"{what} needs the project's files (sources/ and gains/, not found in "
                          f"{ROOT}); install the project from its clone (pip install <clone>, "
                          "or pip install -e <clone> to work on it), or run an SSD/SSP of your "
                          "own FMUs with --system")
