"""The FMU directory (``fmus/``): what is built there, its lock, its manifest.

``fmus/manifest.json`` records, for each FMU the build wrote, the hash of the sources it was
built from (``{file: source hash}``, read by :mod:`orchestrator.building.build` and
:mod:`orchestrator.building.build_c` to find what is stale) and, under ``"sha256"``, the SHA-256 of the
FMU file as installed. A project FMU whose file no longer has that checksum (truncated,
edited, half-copied) is stale for the build and refused by :func:`check_installed` before
anything loads it. Installs happen under an exclusive lock and with ``os.replace``, so a
reader never sees a partial file.
"""

import fcntl
import json
import os
from contextlib import contextmanager
from pathlib import Path

from orchestrator import files
from orchestrator.errors import ConfigError, FmuFileError
from orchestrator.files import atomic_write, sha256
from orchestrator.paths import FMU_DIR, SOURCES_DIR, relative

LAWS = SOURCES_DIR / "agv_laws"
# FMU file name -> slave script in sources/
PYTHON_FMUS = {
    "TrajectoryPlanner.fmu": "trajectory_planner.py",
    "LpcTracker.fmu": "lpc_tracker.py",
    "PidTracker.fmu": "pid_tracker.py",
    "LpcTricycleTracker.fmu": "lpc_tricycle_tracker.py",
    "PurePursuitTracker.fmu": "pure_pursuit_tracker.py",
    "StanleyTracker.fmu": "stanley_tracker.py",
    "InverseKinematics.fmu": "inverse_kinematics.py",
    "PiSpeedController.fmu": "pi_speed_controller.py",
    "AgvPlant.fmu": "agv_plant.py",
    "PoseSensor.fmu": "pose_sensor.py",
}
CHECKSUMS = "sha256"  # the manifest's table of installed files' checksums


KIND = "fmus"  # the kind of the FMU directory's marker (claim_dir)
LOCK = ".lock"


def _where(fmu_dir):
    """How a message names ``fmu_dir``: by the variable that chose it, if it did."""
    chosen = os.environ.get("AGV_COSIM_FMU_DIR")
    if chosen and Path(chosen).resolve() == Path(fmu_dir).resolve():
        return "AGV_COSIM_FMU_DIR"
    return "the FMU directory"


def _adoptable(path):
    """An entry of an unmarked FMU directory (of a version before the marker) that is the
    project's: an empty file (``.lock``, ``.gitkeep``), the build's manifest (a JSON object
    with its table of checksums), a file that manifest records, or the FMI 3.0 set's ``fmi3``
    directory of such entries."""
    if path.name == "fmi3" and path.is_dir() and not path.is_symlink():  # the FMI 3.0 set's
        m = files._marker_of(path)  # directory (#32): marked as one, or unmarked with only these
        return m.get("kind") == KIND if m is not None else all(
            _adoptable(Path(e.path)) for e in os.scandir(path) if not _staging_entry(e.path))
    if path.is_symlink() or not path.is_file():
        return False
    if path.stat().st_size == 0:
        return True
    if path.name == "manifest.json":
        return CHECKSUMS in manifest(path.parent) and _manifest_json(path.parent)
    return path.name in manifest(path.parent).get(CHECKSUMS, {})


def _manifest_json(fmu_dir):
    try:
        data = json.loads((Path(fmu_dir) / "manifest.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and isinstance(data.get(CHECKSUMS), dict)


def _staging_entry(path):
    """True for a staging or temporary directory of this project (its owner marker's token
    in its name), live or stale."""
    try:
        m = json.loads(files._read(Path(path) / files.OWNER))
        return (isinstance(m, dict) and m.get("written_by") == "agv-cosim"
                and isinstance(m.get("token"), str) and m["token"][:12] in Path(path).name)
    except ValueError:
        return False


def claim_dir(path, kind, what, adoptable=lambda p: False):
    """The directory ``path`` as one this project may write files of ``kind`` into: made and
    marked if absent; else it must carry a marker of ``kind``, or be empty, or hold only
    entries ``adoptable(path)`` says are the project's (an unmarked directory of an older
    version), and is marked then. Anything else is a one-line ConfigError naming ``what`` and
    one entry that is not the project's; nothing is written into it."""
    p = Path(path)
    if p.is_symlink() or (p.exists() and not p.is_dir()):
        raise ConfigError(f"{what} {path}: exists and is not a directory")
    try:
        if not p.exists():
            p.mkdir(parents=True, exist_ok=True)
        m = files._marker_of(p)
        if m is not None:
            if m.get("kind") != kind:
                raise ConfigError(f"{what} {path}: holds the result of another command "
                                  f"({m.get('kind')}, not {kind}); name another directory")
            return p
        foreign = sorted(e.name for e in os.scandir(p)
                         if not _staging_entry(e.path) and not adoptable(Path(e.path)))
        if foreign:
            raise ConfigError(f"{what} {path}: the directory holds files this project did not "
                              f"write (e.g. {foreign[0]!r}); name a new or empty directory, or "
                              "one this project made")
        with files._directory_lock(p):
            if files._marker_of(p) is None:
                entries = [e for e in os.listdir(p) if not _staging_entry(p / e)]
                files.atomic_write(p / files.MARKER, (json.dumps(
                    {"written_by": "agv-cosim", "kind": kind, "entries": sorted(entries)},
                    indent=1, sort_keys=True) + "\n").encode())
    except OSError as exc:
        raise ConfigError(f"{what} {path}: cannot write into it "
                          f"({exc.strerror or exc})") from None
    return p


def check_replaceable(directory, names, what):
    """ConfigError unless each of ``names`` in ``directory`` is absent or the project's
    (:func:`owns_file`): a user's file of the same name is never replaced."""
    for name in names:
        target = Path(directory) / name
        if (target.exists() or target.is_symlink()) and not files.owns_file(target):
            raise ConfigError(f"{what} {directory}: {name} there was not written by this "
                              "project; move it away or name another directory")


def claim(fmu_dir=FMU_DIR, names=()):
    """``fmu_dir`` as the project's FMU directory (made and marked if absent:
    :func:`claim_dir`), refused in one line if it holds what the project did
    not write, or if one of ``names`` (the FMUs about to be installed) there is a user's file."""
    claim_dir(fmu_dir, KIND, _where(fmu_dir), _adoptable)
    check_replaceable(fmu_dir, list(names), _where(fmu_dir))
    return Path(fmu_dir)


@contextmanager
def fmu_lock(fmu_dir=FMU_DIR, shared=False):
    """Inter-process lock on ``fmu_dir`` (the project's: :func:`claim`): exclusive for builds,
    shared for readers."""
    claim(fmu_dir)
    lock = Path(fmu_dir) / LOCK
    if not lock.exists():
        from orchestrator.files import record_file
        record_file(lock, digest=False, kind=KIND)  # listed before it exists: never unlisted
    with open(lock, "a+") as f:
        fcntl.flock(f, fcntl.LOCK_SH if shared else fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def manifest(fmu_dir=FMU_DIR):
    """The manifest as a dict (empty if there is none or it is unreadable); an entry of the
    wrong type (edited by hand) is left out, so its FMU counts as stale and is rebuilt."""
    try:
        data = json.loads((Path(fmu_dir) / "manifest.json").read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    sums = data.get(CHECKSUMS)
    out = {k: v for k, v in data.items() if isinstance(v, str)}
    out[CHECKSUMS] = ({k: v for k, v in sums.items() if isinstance(v, str)}
                      if isinstance(sums, dict) else {})
    return out


def intact(name, fmu_dir=FMU_DIR, recorded=None):
    """True if ``fmu_dir/name`` exists with the checksum the build recorded for it."""
    recorded = manifest(fmu_dir) if recorded is None else recorded
    path = Path(fmu_dir) / name
    want = (recorded.get(CHECKSUMS) or {}).get(name)
    return path.is_file() and want is not None and sha256(path) == want


def install(built, tmp, fmu_dir=FMU_DIR):
    """Move the FMUs ``built`` (name -> source hash) from ``tmp`` into ``fmu_dir`` and record
    their source hashes and checksums in the manifest, under the exclusive lock."""
    from orchestrator.files import record_file
    fmu_dir = Path(fmu_dir)
    with fmu_lock(fmu_dir):
        claim(fmu_dir, list(built) + ["manifest.json"])  # again, under the lock
        sums = {name: sha256(Path(tmp) / name) for name in built}
        for name in list(built) + ["manifest.json"]:  # listed before they are written: a
            record_file(fmu_dir / name, digest=False, kind=KIND)  # killed build leaves none unlisted
        for name in built:
            os.replace(Path(tmp) / name, fmu_dir / name)
        data = manifest(fmu_dir)
        data.update(built)
        data[CHECKSUMS] = {**(data.get(CHECKSUMS) or {}), **sums}
        atomic_write(fmu_dir / "manifest.json", json.dumps(data, indent=1, sort_keys=True).encode())


_CHECKED = {}  # (path, size, mtime) -> checksum verified


def check_installed(path, fmu_dir=FMU_DIR):
    """FmuFileError if ``path`` is a project FMU (in ``fmu_dir`` or its FMI 3.0 set's
    ``fmu_dir/fmi3``, and in that directory's manifest) whose file differs from what the build
    wrote; other files pass (they are checked as foreign FMUs)."""
    p = Path(os.path.abspath(path))
    if p.parent not in _project_dirs(fmu_dir) or not p.is_file():
        return
    recorded = (manifest(p.parent).get(CHECKSUMS) or {}).get(p.name)
    if recorded is None:
        return
    st = p.stat()
    key = (str(p), st.st_size, st.st_mtime_ns)
    if _CHECKED.get(key) != recorded:
        if sha256(p) != recorded:
            where = relative(p.parent)
            raise FmuFileError(f"{where}/{p.name} is not the file the build wrote (its SHA-256 "
                               f"differs from {where}/manifest.json): rebuild it with "
                               "`python -m orchestrator build`")
        _CHECKED[key] = recorded


def _project_dirs(fmu_dir):
    """``fmu_dir`` and the FMI 3.0 set's ``fmu_dir/fmi3`` (orchestrator.building.fmi3), resolved."""
    d = Path(fmu_dir).resolve()
    return (d, d / "fmi3")


def uses_project_fmus(system, fmu_dir=FMU_DIR):
    """True if some component of ``system`` uses an FMU file of ``fmu_dir`` or of its FMI 3.0
    set ``fmu_dir/fmi3`` (then it must be built and up to date before the run)."""
    dirs = _project_dirs(fmu_dir)
    return any(Path(c.fmu).resolve().parent in dirs for c in system.components.values())
