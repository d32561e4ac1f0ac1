"""A run's results: provenance, timeseries.csv, metrics.json, plots, written atomically.

Everything is written into a fresh temporary directory next to the target and swapped into
place at the end (:func:`orchestrator.files.atomic_dir`), so a failed or interrupted write
never leaves a half-written directory, and a directory holding anything this project did
not write is never replaced. Project files are named relative to the project root.
"""

import ctypes
import functools
import json
import math
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

from orchestrator import __version__
from orchestrator.files import atomic_dir
from orchestrator.paths import INSTALLED, ROOT, relative


def versions():
    """Versions of the interpreter and the packages that produced a result, and the git
    commit of the project with whether its tree had uncommitted changes."""
    out = {"python": platform.python_version(), "orchestrator": __version__}
    for pkg in ("numpy", "fmpy", "pythonfmu", "pandas", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    out["git_commit"], out["git_dirty"] = git_state()
    return out


@functools.lru_cache(maxsize=None)
def git_state():
    """``(commit, dirty)`` of the project's checkout (``(None, None)`` in a wheel), asked once
    per process: the commands ask it as they start, so a result records the code it ran. Dirty:
    a tracked file differs from the commit (results/ itself, which commands rewrite, and
    untracked files do not count)."""
    def git(*args):
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True,
                              timeout=10)
    if INSTALLED:  # a wheel: no checkout (site-packages may lie inside someone else's repo)
        return None, None
    try:
        head = git("rev-parse", "HEAD")
        if head.returncode != 0:
            return None, None
        status = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!results")
        return head.stdout.strip() or None, bool(status.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        return None, None


def command_line():
    """The command line of this process as ``python -m orchestrator ...`` (the arguments as
    given; no machine path of the script), for the outputs that record it."""
    return ["python", "-m", "orchestrator", *sys.argv[1:]]


def git_commit():
    return git_state()[0]


def jsonable(x):
    """``x`` with non-finite floats as strings ("inf", "-inf", "nan": JSON has no literal
    for them, and Python's ``Infinity``/``NaN`` are rejected by strict parsers), tuples as
    lists and numpy scalars as Python numbers. Every JSON file of a result is written from
    this with ``allow_nan=False``, so it is strict JSON (tests/outputs/test_results_json.py)."""
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return jsonable(x.item())
    if isinstance(x, Path):
        return relative(x)
    return x


CSV_BLOCK_ROWS = 4096  # rows formatted per string operation


def csv_header(columns):
    """The header line of ``columns``: a name holding a comma, a double quote, CR or LF is
    quoted as RFC 4180 says (inner quotes doubled), so the header has as many fields as
    every row; other names are written as they are."""
    def field(name):
        return '"' + name.replace('"', '""') + '"' if any(c in name for c in ',"\r\n') else name
    return ",".join(field(str(c)) for c in columns) + "\n"


def write_csv(path, columns, data):
    """CSV with a header (:func:`csv_header`) and '%.10g' numbers; identical input gives
    identical bytes.

    ``data`` is a 2-D array or an iterable of 2-D row blocks (``RunResult.chunks()``
    of a long run), written block by block. The text is what ``np.savetxt(f, data,
    fmt="%.10g", delimiter=",")`` writes, formatted a block of rows at a time: by the C
    kernel's formatter (``csrc/agv_csv.c``, byte for byte Python's ``'%.10g' % x``,
    tests/outputs/test_results_csv.py) when the kernel is available, else by Python.
    """
    blocks = [data] if isinstance(data, np.ndarray) else data
    fmt = _c_formatter(len(columns))
    row = ",".join(["%.10g"] * len(columns)) + "\n"
    with open(path, "wb") as f:
        f.write(csv_header(columns).encode())
        for block in blocks:
            for start in range(0, len(block), CSV_BLOCK_ROWS):
                part = block[start:start + CSV_BLOCK_ROWS]
                text = fmt(part) if fmt else None
                f.write(text if text is not None
                        else ((row * len(part)) % tuple(part.ravel().tolist())).encode())


def _c_formatter(ncols):
    """``format(block) -> bytes`` through the kernel's agv_csv_g10, or None without it."""
    from orchestrator.cosim import kernel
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


def run_record(result, metrics, command=None, errors=None, settings=None, *, late=None):
    """The metrics.json content of a RunResult: ``metrics`` (the run's own error
    definition) at the top, ``errors`` (every definition) and ``late`` (every definition
    after the start-up, :data:`orchestrator.outputs.metrics.STARTUP`) as ``errors_late``, the
    outcome, every parameter as
    the FMUs report it, the FMU files (relative to the project root), versions, the
    commit and the command."""
    from orchestrator.outputs.metrics import error_of
    rec = dict(metrics)
    rec.update({
        "error": error_of(result),
        "errors": errors or {},
        "errors_late": late or {},
        "completed": result.completed,
        "reason": result.reason,
        "message": result.message,
        "t_end": result.t_end,
        "step": result.step,
        "stop": result.stop,
        "coupling": result.coupling,
        "every": result.every,
        "order": result.order,
        "wiring": getattr(result, "wiring", {}),
        "e_max": result.monitor[2] if result.monitor else None,
        "settings": settings or {},
        "parameters": result.parameters,
        # the SHA-256 of the bytes that were loaded (hashed as they were read to be unzipped)
        "fmus": {n: {"path": relative(p), "guid": g, "sha256": result.sha256.get(n)}
                 for n, (p, g) in result.fmus.items()},
        "versions": versions(),
        "command": command,
        "loop": result.loop,
        "wall_time_loop": result.wall_loop,
        "real_time_factor": result.t_end / result.wall_loop if result.wall_loop > 0 else None,
    })
    return jsonable(rec)


def write_run(out_dir, result, metrics, plot=True, command=None, errors=None, *, settings=None,
              late=None):
    """Write the run into ``out_dir`` atomically; return the path."""
    with atomic_dir(out_dir, "run") as tmp:
        chunks = getattr(result, "chunks", None)  # bounded memory for long runs
        write_csv(tmp / "timeseries.csv", result.columns,
                  chunks(CSV_BLOCK_ROWS) if chunks else result.data)
        record = run_record(result, metrics, command, errors, settings, late=late)
        if plot and len(result.data):
            from orchestrator.outputs.plots import run_plots
            record["plots"] = run_plots(result, tmp)
        (tmp / "metrics.json").write_text(json.dumps(record, indent=2, sort_keys=True,
                                                        allow_nan=False) + "\n")
    return Path(out_dir)
