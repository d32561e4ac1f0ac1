"""The bounds on what a command reads, allocates or writes, checked before it does.

One place for the numbers that keep a command's memory and disk finite whatever its input:

- every file the project is given (scenario, gains, checkpoint, result files) is read by
  :func:`open_bounded` / :func:`read_bounded`: regular files only, at most
  :data:`READ_LIMITS` bytes of each kind (a FIFO is opened without blocking: never a hang);

- an animation's frames (:data:`MAX_FRAMES`), runs (:data:`MAX_TRACKS`), frame rate and speed
  (:data:`FPS_RANGE`, :data:`MAX_SPEED`) and the length of its labels (:data:`MAX_LABEL`),
  checked by :mod:`orchestrator.outputs.animate` before an array of frame times exists;
- the recorded output of a run (:func:`check_recording`): the rows it will record, the bytes
  they take in the spill file and in ``timeseries.csv``, against the free space where each is
  written and a cap the user can raise (``run --max-output GB``), before the first step.

Every refusal is one :class:`~orchestrator.errors.ConfigError` line naming the estimate and
how to get under the bound.
"""

import math
import os
import shutil
import stat
import tempfile
from pathlib import Path

from orchestrator.errors import ConfigError

MAX_FRAMES = 20_000  # frames of one animation (13 min at 25 fps; ~ 1 GB of HTML at most)
MAX_TRACKS = 12  # runs in one animation
MAX_LABEL = 80  # characters of a run's label (and of its recorded outcome) in an animation
FPS_RANGE = (0.1, 1000.0)  # frames per second of a movie
MAX_SPEED = 1e6  # simulated seconds per second of movie

# ------------------------------------------------------------------ bounded reads

MiB = 1 << 20
# the most bytes each kind of input file may hold (read_bounded); a larger file is refused
READ_LIMITS = {"scenario file": MiB, "gains file": MiB, "checkpoint": 256 * MiB,
               "metrics.json": 64 * MiB, "rows.json": 64 * MiB, "timeseries.csv": 1024 * MiB}
_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


def open_bounded(path, what, limit=None, hint=""):
    """The regular file ``path`` opened for reading (binary), if it holds at most ``limit``
    bytes (default ``READ_LIMITS[what]``): the one way the project opens a file it is given
    (scenario, gains, checkpoint, result files). Anything else is a one-line ConfigError
    before a byte is read: a missing file, a directory, a device (``/dev/zero``), a FIFO (opened
    without blocking, so it never hangs), a socket, a file over the size cap. ``what`` names
    the file in the message."""
    limit = READ_LIMITS[what] if limit is None else limit
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    except FileNotFoundError:
        raise ConfigError(f"{what} not found: {path}{hint}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)  # of what was opened, not of what the name points to later
        if stat.S_ISDIR(st.st_mode):
            raise ConfigError(f"{what} {path} is a directory, not a regular file")
        if not stat.S_ISREG(st.st_mode):
            kind = next((k for test, k in _KINDS if test(st.st_mode)), "not a regular file")
            raise ConfigError(f"{what} {path} is {kind}: a {what} is read from a regular file "
                              f"(at most {limit // MiB} MiB)")
        if st.st_size > limit:
            raise ConfigError(f"{what} {path} holds {st.st_size} bytes, more than the "
                              f"{limit // MiB} MiB a {what} may hold")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_bounded(path, what, limit=None, hint=""):
    """The bytes of the regular file ``path`` (:func:`open_bounded`), never more than its
    cap even if the file grows while it is read."""
    limit = READ_LIMITS[what] if limit is None else limit
    with open_bounded(path, what, limit, hint) as f:
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            raise ConfigError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise ConfigError(f"{what} {path} grew beyond {limit // MiB} MiB while it was read")
    return data



# ------------------------------------------------------------------ frames and recordings

GB = 1e9
MAX_OUTPUT = 20 * GB  # default cap on a run's recorded output (timeseries.csv) [bytes]
CSV_BYTES_PER_VALUE = 13  # '%.10g' and a comma: 13 bytes a value on average (at most 18)
SPILL_BYTES_PER_VALUE = 8  # float64 in the recording's spill file (TMPDIR)
RESERVE = 0.05  # the fraction of a file system's free space a run leaves untouched


def check_count(n, limit, what, hint):
    """ConfigError unless ``n`` (a float: it may be huge or not finite) is at most ``limit``;
    the message names ``what`` is counted, the estimate and ``hint``."""
    if not (n <= limit):  # NaN too
        shown = f"{n:.3g}" if math.isfinite(n) else str(n)
        raise ConfigError(f"{what}: {shown}, more than the {limit:g} allowed; {hint}")
    return int(n)


def check_label(text, what="label"):
    """``text`` as a str of at most :data:`MAX_LABEL` characters (ConfigError otherwise)."""
    if not isinstance(text, str):
        raise ConfigError(f"{what} must be a string, got {type(text).__name__}")
    if len(text) > MAX_LABEL:
        raise ConfigError(f"{what} {text[:30]!r}... has {len(text)} characters, more than the "
                          f"{MAX_LABEL} an animation shows")
    return text


def _free(path):
    """Free bytes of the file system that holds ``path`` (its nearest existing ancestor)."""
    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free, p
    except OSError:
        return math.inf, p


def recording_bytes(rows, columns):
    """``(csv, spill)``: the bytes ``timeseries.csv`` (at most) and the spill file take for
    ``rows`` rows of ``columns`` values."""
    return (rows * columns * CSV_BYTES_PER_VALUE, rows * columns * SPILL_BYTES_PER_VALUE)


def check_recording(stop, step, columns, out, cap=MAX_OUTPUT):
    """ConfigError unless a run of ``stop / step`` rows of ``columns`` values can be recorded:
    ``timeseries.csv`` below ``cap`` bytes and the free space beside ``out``, the spill file
    (rows beyond one chunk) in the free space of TMPDIR. Returns the estimate [bytes]."""
    rows = math.floor(stop / step + 0.5) if math.isfinite(stop / step) else math.inf
    csv, spill = recording_bytes(rows, columns)
    what = f"{rows:.3g} rows x {columns} columns"
    if not csv <= cap:
        raise ConfigError(f"the run would record {what}: about {csv / GB:.3g} GB of "
                          f"timeseries.csv, more than the cap of {cap / GB:g} GB; shorten --stop, "
                          "lengthen --step or raise the cap with --max-output GB")
    free, where = _free(out)
    if not csv <= (1 - RESERVE) * free:
        raise ConfigError(f"the run would record {what}: about {csv / GB:.3g} GB of "
                          f"timeseries.csv, but {where} has {free / GB:.3g} GB free; shorten "
                          "--stop or write --out elsewhere")
    tmp_free, tmp = _free(tempfile.gettempdir())
    same = os.path.realpath(tmp) == os.path.realpath(where) or _device(tmp) == _device(where)
    need = spill + (csv if same else 0)
    if not need <= (1 - RESERVE) * tmp_free:
        what += (f": about {need / GB:.3g} GB in {tmp} (its spill file {spill / GB:.3g} GB and "
                 f"timeseries.csv {csv / GB:.3g} GB)" if same else
                 f": about {spill / GB:.3g} GB in its spill file in {tmp}")
        raise ConfigError(f"the run would record {what}, but {tmp} has {tmp_free / GB:.3g} GB "
                          "free; shorten --stop, or set TMPDIR or --out elsewhere")
    return csv


def _device(path):
    try:
        return os.stat(path).st_dev
    except OSError:
        return None
