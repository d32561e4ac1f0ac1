"""Writing files and result directories atomically, and never where the project must not.

- :func:`atomic_write`: bytes through a temporary file in the same directory and
  ``os.replace``.
- :func:`atomic_dir`: a result directory is written into a fresh temporary directory next
  to its target and swapped into place at the end, so a failed or interrupted command never
  leaves a half-written directory.
- :func:`check_output_dir`: before anything is computed, a target that exists must be empty
  or a directory this project wrote: it holds the marker file ``.agv-cosim`` listing every
  entry that was written, and nothing else. A file, or a directory holding anything else
  (the user's files, the current directory, the project's sources, a result of an older
  version without the marker), is refused with a one-line error and left alone.
- Every staging directory carries this process's owner marker
  (:mod:`orchestrator.files.ownership`), so a leftover of a killed writer is provably the
  project's.
"""

import fcntl
import hashlib
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from orchestrator.bounds import MiB, read_bounded
from orchestrator.errors import ConfigError, OutputError
from orchestrator.files.ownership import OWNER, _tag, claim, remove_stale

MARKER = ".agv-cosim"  # in every result directory: what the project wrote there

def atomic_write(path, data):
    """Write bytes to ``path`` through a temporary file and ``os.replace``. The temporary file
    lies in a staging directory beside ``path`` that carries this process's owner marker
    (:func:`staged_file`), so a leftover of a killed writer is provably the project's."""
    with staged_file(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


@contextmanager
def staged_file(path, mode=0o644):
    """Yield a temporary path for the file ``path``, inside a new staging directory beside it
    (``.<name>.tmp-<tag>-<random>/``, with this process's owner marker: :func:`staging_dir`);
    when the block succeeds the file (its mode set to ``mode``, unless None) replaces ``path``. The
    staging directory is removed in any case (by a later command, when its marker proves
    it stale, if this process is killed)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stage = staging_dir(path)
    try:
        tmp = stage / path.name
        yield tmp
        if mode is not None:
            os.chmod(tmp, mode)
        os.replace(tmp, path)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def staging_dir(target):
    """A new directory ``.<name>.tmp-<tag>-<random>`` beside ``target`` (a Path) carrying this
    process's owner marker; leftovers of killed processes beside ``target`` that their
    markers prove stale are removed first (:func:`remove_stale`)."""
    remove_stale(target.parent)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-{_tag()}-", dir=target.parent))
    claim(tmp)
    return tmp


# a marker of an older version names no command: the file that only that command writes does
_KIND_OF = (("checkpoint.json", "tune"), ("PARTIAL.md", "paper-partial"), ("REPORT.md", "paper"),
            ("STUDIES.md", "studies"), ("SystemStructure.ssd", "export-ssp"),
            ("timeseries.csv", "run"))


def _kind(m):
    kind = m.get("kind")
    if isinstance(kind, str):
        return kind
    entries = m.get("entries")
    entries = set(entries) if isinstance(entries, list) and all(
        isinstance(e, str) for e in entries) else set()
    return next((k for name, k in _KIND_OF if name in entries), None)


def marker_kind(path):
    """The command that wrote result directory ``path``: as its marker records it, or for a
    marker of an older version (which records none) as the files it lists tell (None if
    they tell nothing)."""
    try:
        m = json.loads((Path(path) / MARKER).read_text())
        return _kind(m) if isinstance(m, dict) else None
    except (OSError, ValueError):
        return None


def written_by_project(path, kind=None):
    """True if directory ``path`` is empty or holds only what this project wrote there: the
    entries its marker lists, and the marker; with ``kind``, only if no other command wrote
    it (a marker of another kind belongs to another command's result)."""
    try:
        entries = set(os.listdir(path))
    except OSError:
        return False
    if not entries:
        return True
    try:
        m = json.loads((Path(path) / MARKER).read_text())
        known = set(m["entries"])
    except (OSError, ValueError, KeyError, TypeError):
        return False
    if kind is not None and _kind(m) not in (None, kind):
        return False
    return entries <= known | {MARKER}


def mark(path, entries, kind=None):
    """Write the marker of result directory ``path``: it lists ``entries`` and names the
    command (``kind``: run, tune, paper, ...) that wrote it."""
    (Path(path) / MARKER).write_text(json.dumps(
        {"written_by": "agv-cosim", "kind": kind,
         "entries": sorted(set(entries) - {OWNER, MARKER})}, indent=1) + "\n")


def check_output_dir(path, option="--out", kind=None):
    """ConfigError unless ``path`` can be (re)written as a result directory: it does not
    exist, is empty, or holds only what this project wrote there (see the module doc); with
    ``kind`` (the command), not a result of another command. The current directory, and any
    directory that holds it, is refused (replacing it would pull it from under the shell)."""
    p = Path(path)
    if not str(path).strip():
        raise ConfigError(f"{option} needs a directory name")
    if any(len(part.encode()) > 200 for part in p.parts) or len(str(p).encode()) > 3000:
        raise ConfigError(f"{option} {str(path)[:80]}...: the name is too long (at most 200 "
                          "bytes a component)")
    if p.is_symlink() or (p.exists() and not p.is_dir()):
        raise ConfigError(f"{option} {path}: exists and is not a directory; "
                          "choose a new directory name")
    if p.is_dir() and written_by_project(p) and not written_by_project(p, kind):
        raise ConfigError(f"{option} {path}: holds the result of another command "
                          f"({marker_kind(p)}, not {kind}); choose a new directory name")
    if p.is_dir() and not written_by_project(p):
        try:
            entries = set(os.listdir(p)) - {MARKER}
        except OSError:  # an unreadable directory: nothing of it can be shown
            entries = set()
        listed = set((_marker_of(p) or {}).get("entries", ()))
        # name an entry the marker does not list (the user's file), not one it does
        sample = sorted(entries - listed)[:1] or sorted(entries)[:1]
        what = f"e.g. {sample[0]!r}; " if sample else ""
        raise ConfigError(f"{option} {path}: the directory holds files this project did not "
                          f"write ({what}a result directory carries the marker {MARKER} "
                          "listing them); choose a new or empty directory")
    here, there = os.path.realpath(os.getcwd()), os.path.realpath(p)
    if here == there or here.startswith(there.rstrip(os.sep) + os.sep):
        raise ConfigError(f"{option} {path}: is the current directory or holds it; "
                          "choose a new directory name")
    _probe_writable(p, option)
    return p


def _probe_writable(p, option):
    """ConfigError unless a directory can be made beside ``p`` (in its nearest existing
    ancestor): checked before anything is computed, not after."""
    ancestor = Path(os.path.abspath(p)).parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f".probe-{_tag()}-", dir=ancestor))
    except OSError as exc:
        raise ConfigError(f"{option} {p}: cannot write into {ancestor} "
                          f"({exc.strerror or exc})") from None


@contextmanager
def atomic_dir(out_dir, kind=None):
    """Yield a fresh directory next to ``out_dir``; on success it replaces ``out_dir``
    (checked again with :func:`check_output_dir` under the lock), on any exception (Ctrl-C
    included) it is removed. The marker file lists what was written and ``kind``, the
    command that wrote it. The staging directory carries an owner marker while it is
    written (see :func:`owned_stale`)."""
    out_dir = Path(os.path.abspath(out_dir))
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        tmp = staging_dir(out_dir)
    except OSError as exc:
        raise ConfigError(f"cannot write into {out_dir.parent}: {exc.strerror}") from None
    os.chmod(tmp, 0o755)  # mkdtemp makes it private; results are for everyone to read
    try:
        yield tmp
        mark(tmp, os.listdir(tmp), kind)
        swap_into_place(tmp, out_dir, kind)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"cannot write {out_dir}: {exc.strerror or exc}") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def swap_into_place(tmp, target, kind=None):
    """Replace directory ``target`` by ``tmp`` (the old one is removed afterwards), if
    ``target`` is absent or a result directory of this project (else ConfigError).

    Serialised by a lock on the parent directory, so two commands writing the same
    target one after the other leave one complete result, never a mix.
    """
    target = Path(target)
    fd = os.open(target.parent, os.O_RDONLY)  # lock the parent directory itself: no lock file
    old, swapped = None, []
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        check_output_dir(target, kind=kind)
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-{_tag()}-",
                                        dir=target.parent))
            claim(old)
        try:
            os.unlink(Path(tmp) / OWNER)
        except FileNotFoundError:
            pass
        from orchestrator.signals import held_signals
        with held_signals():  # a signal between the two renames would leave neither in place
            if old is not None:  # (it is raised when both are done, after the old is removed)
                os.replace(target, old / target.name)
            os.replace(tmp, target)
            swapped.append(True)
            os.close(fd)
            fd = None
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
    finally:
        if fd is not None:
            os.close(fd)
        if old is not None and not swapped:  # the swap failed: the old result goes back
            aside = old / target.name
            if aside.exists() and not target.exists():
                os.replace(aside, target)
            if not aside.exists():
                shutil.rmtree(old, ignore_errors=True)


# ------------------------------------------------------------------ files in directories
# The one rule for every file the project writes or replaces: it is the project's only if
# the marker of its directory lists its name and, where it records one, the SHA-256 of the
# bytes the project wrote (a token no text inside a user's file can carry; a file the user
# wrote over ours no longer has it): result directories (atomic_dir), the FMU directory and
# loose files (record_file) alike.


def _marker_of(directory):
    """The marker of ``directory`` as a dict, or None if it has none that this project wrote
    (bounded read: a marker is small)."""
    p = Path(directory) / MARKER
    if p.is_symlink() or not p.is_file():
        return None
    try:
        m = json.loads(read_bounded(p, "marker", 4 * MiB).decode("utf-8"))
    except (ConfigError, ValueError, UnicodeDecodeError):
        return None
    if not isinstance(m, dict) or m.get("written_by") != "agv-cosim" or \
            not isinstance(m.get("entries"), list) or \
            not all(isinstance(e, str) for e in m["entries"]):
        return None
    digests = m.get("sha256")
    m["sha256"] = {k: v for k, v in digests.items() if isinstance(v, str)} \
        if isinstance(digests, dict) else {}
    return m


def owns_file(path):
    """True if the file at ``path`` is one this project wrote (the rule above): a regular
    file (not a link) that its directory's marker lists, with the digest the marker records
    for it, if any."""
    p = Path(path)
    if p.is_symlink() or not p.is_file():
        return False
    m = _marker_of(p.parent)
    if m is None or p.name not in m["entries"]:
        return False
    want = m["sha256"].get(p.name)
    return want is None or sha256(p) == want


@contextmanager
def _directory_lock(directory):
    fd = os.open(directory, os.O_RDONLY)  # the directory itself: no lock file
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def record_file(path, digest=True, kind="animate"):
    """Add the file ``path`` to its directory's marker: its name and, with ``digest``, the
    SHA-256 of what it holds once written (a loose file: an animation); without, the name
    only, listed before the file is written (a file in a directory the project made: the FMU
    directory, whose manifest holds the checksums). A directory without a marker gets one of
    ``kind`` (a result directory keeps its own). Under a lock on the directory."""
    p = Path(os.path.abspath(path))
    with _directory_lock(p.parent):
        m = _marker_of(p.parent) or {"written_by": "agv-cosim", "kind": kind, "entries": [],
                                     "sha256": {}}
        if p.name in m["entries"] and not digest:
            return  # listed already
        m["entries"] = sorted(set(m["entries"]) | {p.name})
        if digest:
            m["sha256"][p.name] = sha256(p)
        if not m["sha256"]:
            m.pop("sha256", None)
        atomic_write(p.parent / MARKER, (json.dumps(m, indent=1, sort_keys=True) + "\n").encode())


def sha256(path):
    """The SHA-256 hex digest of the file at ``path``, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
