"""Ownership by proof, never by a name or a process id alone.

Every temporary or staging directory the project makes carries an owner marker
(``.agv-owner``: a random token that also appears in the directory's name, the boot id, the
PID namespace, the PID and the process's start time). A leftover is removed only when its
marker proves it is this project's and its process is gone (:func:`owned_stale`); a
directory without one, or of a process in another PID namespace or on another host, is left
alone. Each process keeps its temporary files in one private directory
(``agv-cosim-<tag>-<random>`` in TMPDIR, :func:`private_tmpdir`), removed when it exits; a
file written in place (:func:`orchestrator.files.atomic.atomic_write`,
:func:`orchestrator.files.atomic.staged_file`) goes through a marked staging directory.
"""

import atexit
import json
import os
import re
import secrets
import shutil
import socket
import tempfile
from contextlib import contextmanager
from pathlib import Path

OWNER = ".agv-owner"  # in every temporary or staging directory: the process that made it
_IDENTITY = {}  # pid -> this process's identity (a forked child makes its own)
_PROCESS_DIR = {}  # pid -> this process's private temporary directory


def _read(path, limit=4096):
    try:
        with open(path, "rb") as f:
            return f.read(limit).decode("ascii", "replace").strip()
    except OSError:
        return ""


def _start_time(pid):
    """The start time (clock ticks since boot) of process ``pid`` as this process's /proc
    shows it, or None if there is no such process."""
    stat = _read(f"/proc/{pid}/stat")
    if not stat:
        return None
    return stat.rpartition(")")[2].split()[19] if ")" in stat else None


def _proc_is_ours():
    """True if /proc shows this process's own PID namespace (not so after
    ``unshare --pid`` without a /proc of its own): only then can /proc prove a process gone."""
    try:
        return os.readlink("/proc/self") == str(os.getpid())
    except OSError:
        return False


def identity():
    """What makes this process unique on this machine, across PID namespaces and reboots: a
    random token, the boot id, the PID namespace, the PID and the process's start time."""
    pid = os.getpid()
    if pid not in _IDENTITY:
        try:
            ns = os.readlink("/proc/self/ns/pid")
        except OSError:
            ns = ""
        _IDENTITY[pid] = {"written_by": "agv-cosim", "token": secrets.token_hex(16),
                          "boot": _read("/proc/sys/kernel/random/boot_id"), "pid_ns": ns,
                          "pid": pid, "start": _start_time("self"),
                          "host": socket.gethostname()}
    return _IDENTITY[pid]


def _tag():
    return identity()["token"][:12]  # in the entry's name; the marker holds the whole token


def claim(directory):
    """Write this process's owner marker into ``directory`` (which it has just made)."""
    (Path(directory) / OWNER).write_text(json.dumps(identity()) + "\n")


def owned_stale(path):
    """True only if ``path`` is a directory whose owner marker proves it is this project's
    and that the process that made it is gone: the marker's token matches the name, and the
    process ran on this machine and either before the last boot, or in this PID namespace
    (seen through a /proc of this namespace) and its PID is free or belongs to a process
    started at another time. Anything else (no marker, a marker that does not match, another
    namespace or host, a live owner) is left alone."""
    p = Path(path)
    if p.is_symlink() or not p.is_dir():
        return False
    try:
        m = json.loads(_read(p / OWNER))
        token, pid = m["token"], m["pid"]
        if (m.get("written_by") != "agv-cosim" or not isinstance(token, str)
                or not re.fullmatch(r"[0-9a-f]{32}", token) or token[:12] not in p.name
                or not isinstance(pid, int) or isinstance(pid, bool)):
            return False
    except (ValueError, KeyError, TypeError):
        return False
    me = identity()
    if token == me["token"] or m.get("host") != me["host"]:
        return False
    if me["boot"] and m.get("boot") and m["boot"] != me["boot"]:
        return True  # every process of an earlier boot is gone
    if m.get("boot") != me["boot"] or m.get("pid_ns") != me["pid_ns"] or not _proc_is_ours():
        return False
    start = _start_time(pid)
    return start is None or start != m.get("start")


def remove_stale(parent):
    """Remove the staging directories (``.<name>.tmp-*``, ``.<name>.old-*``) in ``parent``
    that :func:`owned_stale` proves are leftovers of a killed process of this project."""
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return
    for e in entries:
        if e.name.startswith(".") and (".tmp-" in e.name or ".old-" in e.name) \
                and owned_stale(e.path):
            shutil.rmtree(e.path, ignore_errors=True)


def _process_dir():
    """This process's private temporary directory ``agv-cosim-<tag>-<random>`` in TMPDIR,
    with its owner marker; removed when the process exits (by this process only)."""
    pid = os.getpid()
    d = _PROCESS_DIR.get(pid)
    if d is None or not os.path.isdir(d):
        remove_stale_tmp()
        d = tempfile.mkdtemp(prefix=f"agv-cosim-{_tag()}-")
        claim(d)
        _PROCESS_DIR[pid] = d
        atexit.register(_remove_process_dir, pid, d)
    return d


def _remove_process_dir(pid, d):
    if os.getpid() == pid:
        shutil.rmtree(d, ignore_errors=True)


def private_tmpdir(kind):
    """A new directory ``<kind>-<random>`` inside this process's private temporary
    directory (removed by its owner, and with it at exit)."""
    return tempfile.mkdtemp(prefix=f"{kind}-", dir=_process_dir())


@contextmanager
def private_temporary(kind):
    """A new directory :func:`private_tmpdir` ``kind`` for the block, removed at its end (the
    build's and the benchmarks' scratch space: a killed process's is removed with its private
    directory by a later command, never a look-alike of someone else's)."""
    d = private_tmpdir(kind)
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


_CLEANED = []


def remove_stale_tmp():
    """Once per process: remove the private temporary directories (``agv-cosim-*``) in
    TMPDIR that :func:`owned_stale` proves belong to a killed process of this project."""
    if _CLEANED:
        return
    _CLEANED.append(True)
    try:
        entries = list(os.scandir(tempfile.gettempdir()))
    except OSError:
        return
    for e in entries:
        if e.name.startswith("agv-cosim-") and owned_stale(e.path):
            shutil.rmtree(e.path, ignore_errors=True)
