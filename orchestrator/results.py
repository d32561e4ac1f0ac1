"""Writing a run's results atomically: timeseries.csv, metrics.json, plots.

Everything is written into a fresh temporary directory next to the target and
swapped into place at the end, so a failed or interrupted run never leaves a
half-written directory and never touches earlier results.
"""

import ctypes
import fcntl
import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import tempfile
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path

import numpy as np

from . import __version__
from .system import ROOT


def versions():
    """Versions of the interpreter and the packages that produced a result."""
    out = {"python": platform.python_version(), "orchestrator": __version__}
    for pkg in ("numpy", "fmpy", "pythonfmu", "pandas", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    out["git_commit"] = git_commit()
    return out


def git_commit():
    try:
        proc = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=5)
        return proc.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _jsonable(x):
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)  # "inf", "-inf", "nan": JSON has no literal for them
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return _jsonable(x.item())
    return x


CSV_BLOCK_ROWS = 4096  # rows formatted per string operation


def write_csv(path, columns, data):
    """CSV with a header and '%.10g' numbers; identical input gives identical bytes.

    ``data`` is a 2-D array or an iterable of 2-D row blocks (``RunResult.chunks()``
    of a long run), written block by block. The text is what ``np.savetxt(f, data,
    fmt="%.10g", delimiter=",")`` writes, formatted a block of rows at a time: by the C
    kernel's formatter (``csrc/agv_csv.c``, byte for byte Python's ``'%.10g' % x``,
    tests/test_results_csv.py) when the kernel is available, else by Python.
    """
    blocks = [data] if isinstance(data, np.ndarray) else data
    fmt = _c_formatter(len(columns))
    row = ",".join(["%.10g"] * len(columns)) + "\n"
    with open(path, "wb") as f:
        f.write((",".join(columns) + "\n").encode())
        for block in blocks:
            for start in range(0, len(block), CSV_BLOCK_ROWS):
                part = block[start:start + CSV_BLOCK_ROWS]
                text = fmt(part) if fmt else None
                f.write(text if text is not None
                        else ((row * len(part)) % tuple(part.ravel().tolist())).encode())


def _c_formatter(ncols):
    """``format(block) -> bytes`` through the kernel's agv_csv_g10, or None without it."""
    from . import kernel
    lib = kernel.load()
    if lib is None or ncols == 0:
        return None
    buf = ctypes.create_string_buffer(CSV_BLOCK_ROWS * ncols * 34 + 64)

    def format_block(block):
        block = np.ascontiguousarray(block, dtype=np.float64)
        if block.ndim != 2 or block.shape[1] != ncols:
            return None
        n = lib.agv_csv_g10(block.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), block.shape[0],
                            ncols, buf, len(buf))
        return buf.raw[:n] if n >= 0 else None
    return format_block


def run_record(result, metrics, command=None):
    """The metrics.json content of a RunResult."""
    rec = dict(metrics)
    rec.update({
        "completed": result.completed,
        "reason": result.reason,
        "message": result.message,
        "t_end": result.t_end,
        "step": result.step,
        "stop": result.stop,
        "coupling": result.coupling,
        "every": result.every,
        "order": result.order,
        "parameters": result.parameters,
        "fmus": {n: {"path": os.path.relpath(p, ROOT) if p.startswith(str(ROOT)) else p,
                     "guid": g, "sha256": sha256(p)} for n, (p, g) in result.fmus.items()},
        "versions": versions(),
        "command": command,
        "loop": result.loop,
        "wall_time_loop": result.wall_loop,
        "real_time_factor": result.t_end / result.wall_loop if result.wall_loop > 0 else None,
    })
    return _jsonable(rec)


@contextmanager
def atomic_dir(out_dir):
    """Yield a fresh directory next to ``out_dir``; on success it replaces ``out_dir``
    (see swap_into_place), on any exception (Ctrl-C included) it is removed."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    os.chmod(tmp, 0o755)  # mkdtemp makes it private; results are for everyone to read
    try:
        yield tmp
        swap_into_place(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_run(out_dir, result, metrics, plot=True, command=None):
    """Write the run into ``out_dir`` atomically; return the path."""
    with atomic_dir(out_dir) as tmp:
        chunks = getattr(result, "chunks", None)  # bounded memory for long runs
        write_csv(tmp / "timeseries.csv", result.columns,
                  chunks(CSV_BLOCK_ROWS) if chunks else result.data)
        record = run_record(result, metrics, command)
        if plot and len(result.data):
            from .plots import run_plots
            record["plots"] = run_plots(result, tmp)
        (tmp / "metrics.json").write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    return Path(out_dir)


def swap_into_place(tmp, target):
    """Replace directory ``target`` by ``tmp`` (the old one is removed afterwards).

    Serialised by a lock on the parent directory, so two runs writing the same
    target one after the other leave one complete result, never a mix.
    """
    target = Path(target)
    fd = os.open(target.parent, os.O_RDONLY)  # lock the parent directory itself: no lock file
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        old = None
        if target.exists():
            old = target.parent / f".{target.name}.old-{os.getpid()}"
            os.replace(target, old)
        os.replace(tmp, target)
    finally:
        os.close(fd)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
