"""``python -m orchestrator animate RESULT_DIR [...] --out FILE``: watch a run (or several
on one clock) from its ``timeseries.csv`` and ``metrics.json``.

A frame k shows simulated time ``t_k = t_0 + k * speed / fps`` (real time at ``speed`` 1)
with, for every run, the recorded row nearest to ``t_k`` (no interpolation; a run that ended
earlier stays at its last row). The vehicle is drawn from that row's poses with the run's
own recorded parameters (``metrics.json`` ``parameters``): the drive unit as its axle of
track ``plant.L_h`` with two wheels of diameter ``2 plant.R_h``, the body from its rear axle
``(x_b, y_b)`` forward along ``phi_b`` over ``plant.L_b`` to the hitch, the controlled point
``tracker.a`` ahead of the drive unit (of the rear axle for the tricycle form, whose tracker
has the parameter ``L_b``), the desired point hd(t), and a look-ahead point when the tracker
records one (outputs ``x_la, y_la``) or reads the planner's (pure pursuit:
:func:`look_ahead_source`). A panel shows the guidance error against time with a cursor. The
drawing is in :mod:`orchestrator.outputs.scene`, the files in
:mod:`orchestrator.outputs.movie`.
"""

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orchestrator.bounds import (FPS_RANGE, MAX_FRAMES, MAX_SPEED, MAX_TRACKS, check_count,
                                 check_label)
from orchestrator.errors import ConfigError

COLUMNS = ("time", "plant.x_h", "plant.y_h", "plant.phi_h", "plant.x_b", "plant.y_b",
           "plant.phi_b", "plant.gamma", "plant.V_h", "planner.x_d", "planner.y_d",
           "planner.e_gui")
LOOK_AHEAD = ("tracker.x_la", "tracker.y_la")  # the look-ahead point (look_ahead_source)
FPS, SPEED = 25.0, 1.0  # defaults: real time at 25 frames per second
FOLLOW = 0.02  # [m] default half-width of the --follow camera (millimetre errors visible)


@dataclass(frozen=True)
class Geometry:
    """The vehicle's dimensions [m] as a run recorded them, and where its controlled point is.

    Attributes
    ----------
    L_h, L_b, R_h, R_b, a : float
        Drive-unit track, hitch to rear axle, drive and body wheel radii, controlled-point
        offset.
    on_body : bool
        True for the tricycle form: the controlled point is ``a`` ahead of the body's rear
        axle; else ``a`` ahead of the drive unit's axle.
    """

    L_h: float
    L_b: float
    R_h: float
    R_b: float
    a: float
    on_body: bool = False


@dataclass
class Track:
    """One run to draw: a label, its columns (name -> array) and its geometry."""

    label: str
    columns: dict
    geometry: Geometry
    reason: str = "finished"

    def __getitem__(self, name):
        return self.columns[name]

    @property
    def look_ahead(self):
        return all(c in self.columns for c in LOOK_AHEAD)

    def controlled_point(self, i):
        """The controlled point at row(s) ``i`` from the recorded pose and ``a``."""
        g, c = self.geometry, self.columns
        x, y, phi = ((c["plant.x_b"], c["plant.y_b"], c["plant.phi_b"]) if g.on_body
                     else (c["plant.x_h"], c["plant.y_h"], c["plant.phi_h"]))
        return x[i] + g.a * np.cos(phi[i]), y[i] + g.a * np.sin(phi[i])


def _number(params, comp, name, where, positive=True):
    try:
        v = float(params[comp][name])
    except (KeyError, TypeError, ValueError):
        raise ConfigError(f"{where}: metrics.json records no number for {comp}.{name} "
                          "(an animation draws the vehicle from plant.L_h, plant.L_b, "
                          "plant.R_h and tracker.a)") from None
    if not math.isfinite(v) or (positive and v <= 0):
        raise ConfigError(f"{where}: {comp}.{name} = {v:g} cannot be drawn (finite"
                          f"{' and > 0' if positive else ''} expected)")
    return v


def geometry_of(parameters, settings=None, where="run"):
    """The :class:`Geometry` of a run from its recorded ``parameters`` ({component:
    {name: value}}) and ``settings``."""
    p = {} if parameters is None else parameters
    if not isinstance(p, dict) or not all(isinstance(v, dict) for v in p.values()):
        raise ConfigError(f"{where}: metrics.json's parameters must be an object of "
                          "{component: {name: number}}")
    if settings is not None and not isinstance(settings, dict):
        raise ConfigError(f"{where}: metrics.json's settings must be an object")
    a_comp = "tracker" if "a" in p.get("tracker", {}) else "planner"
    on_body = ((settings or {}).get("controller") == "lpc-tricycle"
               or "L_b" in p.get("tracker", {}))
    r_h = _number(p, "plant", "R_h", where)
    return Geometry(L_h=_number(p, "plant", "L_h", where), L_b=_number(p, "plant", "L_b", where),
                    R_h=r_h, R_b=_number(p, "plant", "R_b", where) if "R_b" in p.get("plant", {})
                    else r_h, a=_number(p, a_comp, "a", where, positive=False), on_body=on_body)


def check_columns(cols, where):
    """ConfigError unless every column drawn is finite (a truncated or edited file leaves
    holes: NaN) and within :data:`orchestrator.cosim.stepping.BOUND` (what a run records
    before it stops as diverged), and time is increasing from >= 0."""
    from orchestrator.cosim.stepping import BOUND
    for name, v in cols.items():
        bad = ~np.isfinite(v) | (np.abs(v) > BOUND) if v.size else np.zeros(0, bool)
        if bad.any():
            i = int(np.argmax(bad))
            hole = " (an empty field: the file is truncated or edited)" if np.isnan(v[i]) else ""
            raise ConfigError(f"{where}: {name} = {float(v[i]):g} in row {i + 1} cannot be "
                              f"drawn{hole}; a finite value within +-{BOUND:g} expected")
    t = cols["time"]
    if t[0] < 0 or not np.all(np.diff(t) > 0):
        raise ConfigError(f"{where}: time is not increasing from >= 0")


def track_from_columns(label, columns, parameters, settings=None, reason="finished"):
    """A :class:`Track` from columns in memory (e.g. the paper's runs); ConfigError if a
    column the drawing needs is missing or the run has no rows."""
    missing = [c for c in COLUMNS if c not in columns]
    if missing:
        raise ConfigError(f"{label}: the timeseries lacks {', '.join(missing)} (an animation "
                          f"needs {', '.join(COLUMNS)})")
    cols = {c: np.asarray(columns[c], dtype=float) for c in COLUMNS + LOOK_AHEAD if c in columns}
    if len(cols["time"]) == 0:
        raise ConfigError(f"{label}: the timeseries has no rows")
    check_label(label, "label")
    check_columns(cols, label)
    return Track(label, cols, geometry_of(parameters, settings, label),
                 check_label(reason, f"{label}: reason"))


def look_ahead_source(header, wiring):
    """The recorded columns of the look-ahead point a run's tracker aims at: its own
    ``tracker.x_la, tracker.y_la``, or the planner's ``planner.x_la, planner.y_la`` when the
    run's wiring (metrics.json) feeds them to the tracker (pure pursuit); None otherwise (the
    planner records its look-ahead point for every tracker, but only such a tracker uses it)."""
    if all(c in header for c in LOOK_AHEAD):
        return LOOK_AHEAD
    fed = [str(c) for c in wiring.get("connections", ())] if isinstance(wiring, dict) else []
    planner = ("planner.x_la", "planner.y_la")
    if all(c in header for c in planner) and all(
            any(line.startswith(f"{src} -> {dst}") for line in fed)
            for src, dst in zip(planner, LOOK_AHEAD)):
        return planner
    return None


def load_track(result_dir, label=None):
    """A :class:`Track` from a result directory (``timeseries.csv`` and ``metrics.json``
    as ``run`` writes them); ConfigError naming what is missing."""
    import pandas as pd
    from orchestrator.paths import relative
    d = Path(result_dir)
    where = relative(d)
    if not d.is_dir():
        raise ConfigError(f"{where}: not a directory (a result directory of `run` expected)")
    ts, mj = d / "timeseries.csv", d / "metrics.json"
    absent = [p.name for p in (ts, mj) if not p.exists()]  # a FIFO...: open_bounded says
    if absent:
        raise ConfigError(f"{where}: not a result directory of this project (no "
                          f"{' and no '.join(absent)}; `run` writes both)")
    from orchestrator.bounds import open_bounded, read_bounded
    try:
        record = json.loads(read_bounded(mj, "metrics.json").decode("utf-8"))
        with open_bounded(ts, "timeseries.csv") as f:
            header = f.readline(1 << 16).decode("utf-8").strip().split(",")
            size = f.seek(0, 2)
            ends = size > 0 and f.seek(size - 1) >= 0 and f.read(1) == b"\n"
    except (OSError, ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise ConfigError(f"{where}: unreadable metrics.json or timeseries.csv "
                          f"({' '.join(str(exc).split())[:120]})") from None
    if not isinstance(record, dict):
        raise ConfigError(f"{where}/metrics.json: not a result record (a JSON object expected)")
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise ConfigError(f"{where}/timeseries.csv lacks {', '.join(missing)} (an animation "
                          f"needs {', '.join(COLUMNS)})")
    if not ends:
        raise ConfigError(f"{where}/timeseries.csv does not end with a complete row "
                          "(truncated?)")
    wiring = record.get("wiring", {})
    if not isinstance(wiring, dict) or not isinstance(wiring.get("connections", []), list) or \
            not all(isinstance(c, str) for c in wiring.get("connections", [])):
        raise ConfigError(f"{where}/metrics.json: wiring must be an object whose connections "
                          "are a list of strings")
    source = look_ahead_source(header, wiring)
    use = [c for c in COLUMNS + (source or ()) if c in header]
    try:
        with open_bounded(ts, "timeseries.csv") as f:
            frame = pd.read_csv(f, usecols=use, dtype=float, engine="c")
    except (ValueError, OSError, pd.errors.ParserError) as exc:
        raise ConfigError(f"{where}/timeseries.csv: not numeric ({' '.join(str(exc).split())[:120]})") from None
    cols = {c: frame[c].to_numpy() for c in use if c not in (source or ())}
    if source:  # the point the tracker aims at, whichever component recorded it
        cols.update(zip(LOOK_AHEAD, (frame[c].to_numpy() for c in source)))
    if len(cols["time"]) == 0:
        raise ConfigError(f"{where}/timeseries.csv has no rows (nothing to animate)")
    check_columns(cols, f"{where}/timeseries.csv")
    t_end, step = record.get("t_end"), record.get("step")
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
           for v in (t_end, step)) and step > 0 and abs(cols["time"][-1] - t_end) > step / 2:
        raise ConfigError(f"{where}/timeseries.csv ends at t = {cols['time'][-1]:g} s but "
                          f"metrics.json records t_end = {t_end:g} s (a truncated file, or "
                          "not this run's)")
    label = label or record.get("label") or d.name
    reason = record.get("reason", "finished")
    return Track(check_label(label, f"{where}: label"), cols,
                 geometry_of(record.get("parameters"), record.get("settings"), where),
                 check_label(reason, f"{where}: reason"))


@dataclass(frozen=True)
class FramePlan:
    """The frames of an animation: frame k shows simulated time ``times[k]`` and, of track
    j, row ``rows[j][k]`` (the row nearest to that time within the track)."""

    times: np.ndarray
    rows: list
    fps: float
    speed: float

    @property
    def count(self):
        return len(self.times)

    @property
    def duration(self):
        """Playing time [s]: ``count / fps``."""
        return self.count / self.fps


def _positive(value, option, high=math.inf, low=0.0):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ConfigError(f"{option} must be a finite number > 0, got {value!r}")
    if not low <= value <= high:
        raise ConfigError(f"{option} {value:g} is outside {low:g} to {high:g}" if low else
                          f"{option} {value:g} is more than {high:g}")
    return float(value)


def _fps(value):
    return _positive(value, "--fps", FPS_RANGE[1], FPS_RANGE[0])


def _speed(value):
    return _positive(value, "--speed", MAX_SPEED)


def nearest_rows(t, times):
    """Index of the row of ``t`` (increasing) nearest to each of ``times`` (ties: the
    earlier row; beyond the ends: the first or last row)."""
    i = np.clip(np.searchsorted(t, times), 1, max(len(t) - 1, 1))
    if len(t) == 1:
        return np.zeros(len(times), dtype=int)
    before = np.abs(times - t[i - 1]) <= np.abs(t[i] - times)
    return np.where(before, i - 1, i)


def frame_plan(tracks, fps=FPS, speed=SPEED, start=None, stop=None):
    """The :class:`FramePlan` of ``tracks`` on one clock: from the earliest first row (or
    ``start``) to the latest last row (or ``stop``), ``speed / fps`` simulated seconds
    apart."""
    fps, speed = _fps(fps), _speed(speed)
    first = min(float(tr["time"][0]) for tr in tracks)
    last = max(float(tr["time"][-1]) for tr in tracks)
    for value, option in ((start, "--start"), (stop, "--stop")):
        if value is not None and not (math.isfinite(value) and first <= value <= last
                                      or option == "--start" and 0 <= value <= first):
            raise ConfigError(f"{option} {value:g} is outside the recorded time "
                              f"({first:g} to {last:g} s)")
    t0 = first if start is None else max(first, float(start))
    t1 = last if stop is None else float(stop)
    if t1 < t0:
        raise ConfigError(f"--stop {t1:g} is before --start {t0:g}")
    dt = speed / fps
    spans = (t1 - t0) / dt  # a float: huge or inf for a crafted time column, never allocated
    check_count(spans + 1, MAX_FRAMES, "frames of the animation",
                "raise --speed, lower --fps or show less with --start/--stop")
    n = int(math.floor(spans + 1e-9)) + 1
    times = t0 + dt * np.arange(n)  # allocated only once n is bounded
    return FramePlan(times, [nearest_rows(tr["time"], times) for tr in tracks], fps, speed)


@dataclass
class Rendered:
    """What :func:`animate` wrote: the file, its frames and playing time, the wall time of
    the render [s] and the file's size [bytes]."""

    path: Path
    frames: int
    fps: float
    duration: float
    render_s: float
    size: int

    def summary(self):
        """One line: the file, frames, fps, playing time, size, render time."""
        from orchestrator.paths import relative
        return (f"animation {relative(self.path)}: {self.frames} frames at {self.fps:g} fps "
                f"({self.duration:.2f} s), {self.size / 1e6:.2f} MB, rendered in "
                f"{self.render_s:.1f} s")


def render(tracks, out, *, fps=FPS, speed=SPEED, start=None, stop=None, follow=None,
           layout="overlay", dpi=80, title=None):
    """Draw ``tracks`` (:class:`Track`) into movie ``out`` (``.gif``, ``.mp4``, ``.html``);
    return :class:`Rendered`. Parameters as :func:`animate`."""
    from orchestrator.outputs.movie import check_target, write_movie
    from orchestrator.outputs.scene import Scene
    if not tracks:
        raise ConfigError("nothing to animate: give at least one result directory")
    check_count(len(tracks), MAX_TRACKS, "runs in one animation", "animate fewer at once")
    out = check_target(out, fps)
    plan = frame_plan(tracks, fps, speed, start, stop)
    t0 = time.perf_counter()
    scene = Scene(tracks, plan, follow=follow, layout=layout, dpi=dpi)
    title = title or " vs ".join(tr.label for tr in tracks)
    n = write_movie(out, scene.frames(), plan.fps, title=title)
    return Rendered(out, n, plan.fps, n / plan.fps, time.perf_counter() - t0, out.stat().st_size)


def check_options(out, *, fps=FPS, speed=SPEED, start=None, stop=None, follow=None,
                  layout="overlay", option="--out"):
    """ConfigError unless the options of :func:`animate` can be honoured (before anything is
    read, simulated or written; ``start``/``stop`` against the recorded time come later)."""
    from orchestrator.outputs.movie import check_target
    _fps(fps)
    _speed(speed)
    check_target(out, fps, option)
    if layout not in ("overlay", "side"):
        raise ConfigError(f"--layout {layout!r}: one of overlay, side")
    if follow is not None:
        _positive(follow, "--follow")
    for value, option in ((start, "--start"), (stop, "--stop")):
        if value is not None and not math.isfinite(value):
            raise ConfigError(f"{option} must be finite, got {value!r}")
    if start is not None and stop is not None and stop < start:
        raise ConfigError(f"--stop {stop:g} is before --start {start:g}")


def animate(results, out, *, fps=FPS, speed=SPEED, start=None, stop=None, follow=None,
            layout="overlay", dpi=80, labels=None):
    """Render one or more result directories on one clock into ``out``.

    Parameters
    ----------
    results : path or sequence of paths
        Result directories as ``run`` writes them (``timeseries.csv``, ``metrics.json``).
    out : path
        The movie: ``.gif`` (Pillow), ``.mp4`` (needs ffmpeg) or ``.html`` (matplotlib's
        JavaScript player, one self-contained file). An existing file is replaced only if
        this project wrote it.
    fps : float
        Frames per second of the movie (default 25).
    speed : float
        Simulated seconds per second of movie (default 1: real time).
    start, stop : float, optional
        Simulated time window [s] (default: the whole run).
    follow : float, optional
        Add a camera panel centred on the first run's controlled point, ``follow`` metres
        to each side (e.g. 0.02: millimetre errors are visible).
    layout : str
        ``overlay`` (every run in one path panel) or ``side`` (one panel per run), the
        same clock and one error panel either way.
    dpi : int
        Scale of text and lines (points per pixel) in frames of fixed size: 640 x 480 for
        one path panel, 320 pixels wider per further panel (default 80).
    labels : sequence of str, optional
        A label per run (default: the directory names).

    Returns
    -------
    Rendered
        The file, frame count, fps, playing time, render wall time and size.

    Raises
    ------
    ConfigError
        Before anything is written: an unknown suffix, no ffmpeg for ``.mp4``, a directory
        that is not a result, a timeseries without a column the drawing needs, metrics
        without the geometry, or options out of range.
    """
    results = [results] if isinstance(results, (str, Path)) else list(results)
    check_options(out, fps=fps, speed=speed, start=start, stop=stop, follow=follow,
                  layout=layout)
    check_count(len(results), MAX_TRACKS, "runs in one animation", "animate fewer at once")
    labels = list(labels) if labels else [None] * len(results)
    if len(labels) != len(results):
        raise ConfigError(f"{len(labels)} labels for {len(results)} result directories")
    for lab in labels:
        if lab is not None:
            check_label(lab)
    tracks = [load_track(r, lab) for r, lab in zip(results, labels)]
    return render(tracks, out, fps=fps, speed=speed, start=start, stop=stop, follow=follow,
                  layout=layout, dpi=dpi)
