"""A user's own pythonfmu FMU built on the project's helper package, under a name of its own.

A user's tracker (docs/extending.md) may use the project's helper package ``agv_laws`` (the
variable declarations, the tracker interface, the control laws). pythonfmu imports a module
name once per process, so an FMU that bundles ``agv_laws`` itself would clash with the
project's own FMUs as soon as the project's ``agv_laws`` changes (the master refuses two
FMUs that bring different code under one module name:
:func:`orchestrator.cosim.binaries.check_module_clashes`). :func:`build_user_fmu` therefore
bundles a copy of the package under the name ``<script>_laws`` and rewrites the imports of
the script and of the copy to it, so the user's FMU keeps running next to any later version
of the project's FMUs. The package is taken from the project's sources, in a checkout and in
a wheel alike (:data:`orchestrator.paths.SOURCES_DIR`).
"""

import os
import re
import subprocess
import sys
from pathlib import Path

from orchestrator.errors import BuildError, ConfigError
from orchestrator.files import private_temporary
from orchestrator.paths import SOURCES_DIR

HELPERS = "agv_laws"  # the project's helper package
_IMPORT = re.compile(rf"^(\s*)(from|import)(\s+){HELPERS}\b", re.M)  # its import statements
BUILD_TIMEOUT = 600  # [s] one pythonfmu build


def renamed(text, name):
    """``text`` (Python source) with every ``import agv_laws...`` / ``from agv_laws... import``
    statement naming the package ``name`` instead (strings and comments are left alone)."""
    return _IMPORT.sub(lambda m: f"{m.group(1)}{m.group(2)}{m.group(3)}{name}", text)


def build_user_fmu(script, out=".", helpers=None, log=None):
    """Build the pythonfmu FMU of ``script`` (a ``.py`` file with one ``Fmi2Slave`` class)
    into the directory ``out``, bundling the project's helper package as ``<stem>_laws``;
    return the FMU's path.

    Parameters
    ----------
    script : path
        The FMU's script; its module name (file stem) must be a Python identifier that no
        other FMU uses.
    out : path
        An existing directory for the FMU (pythonfmu names it after the slave class).
    helpers : path, optional
        The helper package to bundle (default the project's ``sources/agv_laws``).
    log : callable, optional
        Receives one-line messages.

    Returns
    -------
    pathlib.Path
        The built ``.fmu`` file.
    """
    script, out = Path(script), Path(out)
    helpers = Path(helpers) if helpers is not None else SOURCES_DIR / HELPERS
    if not script.is_file() or script.suffix != ".py":
        raise ConfigError(f"{script}: not a Python script (.py) to build an FMU from")
    if not script.stem.isidentifier() or script.stem == HELPERS:
        raise ConfigError(f"{script}: its name {script.stem!r} must be a Python identifier other "
                          f"than {HELPERS!r} (it is the FMU's module name)")
    if not out.is_dir():
        raise ConfigError(f"{out}: not a directory to build the FMU into")
    if not (helpers / "__init__.py").is_file():
        raise ConfigError(f"{helpers}: not the helper package (no __init__.py)")
    name = f"{script.stem}_laws"
    with private_temporary("user-fmu") as tmp:
        tmp = Path(tmp)
        package = tmp / name
        package.mkdir()
        for f in sorted(helpers.glob("*.py")):
            (package / f.name).write_text(renamed(f.read_text(), name))
        (tmp / script.name).write_text(renamed(script.read_text(), name))
        before = set(out.glob("*.fmu"))
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", script.name, name,
               "-d", str(out.resolve()), "--no-external-tool"]
        env = {**os.environ, "PYTHONPATH": str(tmp)}  # pythonfmu imports the script to read it
        try:
            proc = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True,
                                  timeout=BUILD_TIMEOUT)
        except subprocess.TimeoutExpired:
            raise BuildError(f"building {script.name} took longer than {BUILD_TIMEOUT} s") from None
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
            raise BuildError(f"building {script.name} failed: {last[:300]}")
        made = sorted(set(out.glob("*.fmu")) - before) or sorted(
            out.glob("*.fmu"), key=lambda p: p.stat().st_mtime)[-1:]
    if not made:
        raise BuildError(f"building {script.name} wrote no FMU into {out}")
    if log:
        log(f"built {made[0].name} with the helper package as {name}")
    return made[0]

