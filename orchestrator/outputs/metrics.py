"""Tracking metrics (45)-(49) and the yaw-rate figure YAR, time-weighted by the step.

Three error definitions, each a recorded column (docs/choices.md):

- ``tracking``: ``tracker.e``, the Euclidean distance of the controlled point from the
  moving reference point hd(t) (a distance, so ME equals MAE);
- ``guidance``: ``planner.e_gui``, the signed distance of the controlled point from the
  path itself (the closest point of the curve; positive with the path on the left), the
  "guidance error" of AGV practice: its ME is the mean offset and STD the spread about it;
- ``along``: ``planner.e_along``, the controlled point's signed lag behind hd(t) along the
  path (s - s_gui, positive behind): what the tracking error adds to the guidance error, the
  drift of a path follower that sets its speed without along-track feedback.

Every run reports the metrics of each definition its columns allow, over the whole run and
after the start-up (``t > STARTUP``); the run's own error (the one its track-loss test
watches, tracking or guidance) gives the top-level figures of ``metrics.json``.
"""

import numpy as np

from orchestrator.defaults import RECORDED_ERRORS

YAW_RATE = "plant.phi_h_dot"

# [s] the start-up is over after this: one hump of v_refd = V_amp |sin(omega_v t)| (5 s at the
# default omega_v = 2 pi/10 rad/s); reports give the metrics of t > STARTUP beside the whole run's
STARTUP = 5.0

METRIC_ROWS = 1 << 13  # rows per block read back for the metrics (8192 x 38 x 8 B = 2.5 MB)


def _wsum(w, x):
    """sum(w * x) by numpy's own pairwise summation, not ``np.dot``: a BLAS dot product
    splits long vectors over its threads, so its last bit depends on the thread count
    (OPENBLAS_NUM_THREADS, the machine's cores, a Dask worker's environment); this does
    not, so the same run gives the same metrics everywhere."""
    return np.add.reduce(w * x)


NAMES = ("MAE", "RMSE", "ME", "STD", "MAX", "YAR")  # (45)-(49) and the yaw-rate figure


def tracking_metrics(e, phi_h_dot):
    """MAE, RMSE, ME, STD (about ME), MAX of an error ``e`` [m] and YAR [rad/s], equal
    weights per sample: :func:`block_metrics` on one block of the two columns.

    ``e`` is either definition of :data:`ERRORS`: for the Euclidean tracking error (never
    negative) ME equals MAE; for the signed guidance error ME is the mean offset. Both are
    reported, as the paper does.
    """
    e = np.asarray(e, dtype=float)
    rows = np.column_stack((e, np.asarray(phi_h_dot, dtype=float))) if e.size else e
    return block_metrics(lambda: iter((rows,)), e.size, 0, 1)


def block_metrics(blocks, n, je, jy):
    """(45)-(49) and YAR with equal weights ``1/n`` over row blocks, in bounded memory: the
    one implementation of the metrics (:func:`tracking_metrics` is this on one block).

    ``blocks()`` yields 2-D arrays of rows (called twice: ME first, then the spread about
    it, as in (48)); ``n`` is the total number of rows; ``je`` and ``jy`` are the columns of
    the tracking error and the yaw rate. Over several blocks the sums are taken block by
    block, which changes only the rounding."""
    if n == 0:
        return {k: float("nan") for k in NAMES}
    s_abs = s_e = s_e2 = s_yar = 0.0
    maxima = []  # one per block; np.max of them propagates a NaN as np.max of all would
    for b in blocks():
        e = b[:, je]
        w = np.full(len(e), 1.0 / n)  # equal weights
        s_abs += _wsum(w, np.abs(e))  # (45)
        s_e += _wsum(w, e)  # (47)
        s_e2 += _wsum(w, e * e)  # (46)
        s_yar += _wsum(w, np.abs(b[:, jy]))
        maxima.append(np.max(np.abs(e)))  # (49)
    me = float(s_e)
    s_var = 0.0
    for b in blocks():
        e = b[:, je]
        s_var += _wsum(np.full(len(e), 1.0 / n), (e - me) ** 2)  # (48)
    return {"MAE": float(s_abs), "RMSE": float(np.sqrt(s_e2)), "ME": me,
            "STD": float(np.sqrt(s_var)), "MAX": float(np.max(maxima)), "YAR": float(s_yar)}


def error_of(result):
    """The error definition of a run: the one whose column its track-loss test watches
    (``tracking`` if it watches none of them)."""
    monitor = getattr(result, "monitor", None)
    if monitor:
        for name, column in RECORDED_ERRORS.items():
            if column == f"{monitor[0]}.{monitor[1]}":
                return name
    return "tracking"


def result_metrics(result, error=None):
    """Metrics of a RunResult for the error definition ``error`` (default: the run's own,
    :func:`error_of`), computed chunk by chunk of the recording, so a long run needs no
    whole column in memory. Empty if the run lacks the columns."""
    column = RECORDED_ERRORS[error or error_of(result)]
    if column not in result.columns or YAW_RATE not in result.columns:
        return {}
    rec = result.recording
    n = len(rec) if rec is not None else len(result.data)
    # a spilled recording is read back in small blocks; rows in memory are one block
    rows = METRIC_ROWS if rec is not None and rec.spilled else None
    return block_metrics(lambda: result.chunks(rows), n, result.columns.index(column),
                         result.columns.index(YAW_RATE))


def all_metrics(result):
    """``{definition: metrics}`` for every error definition the run has the column of."""
    return {name: m for name in RECORDED_ERRORS if (m := result_metrics(result, name))}


def all_late_metrics(result, t0=STARTUP):
    """:func:`all_metrics` over the samples after ``t0`` [s] only (:func:`late_metrics`)."""
    return {name: m for name in RECORDED_ERRORS if (m := late_metrics(result, name, t0))}


def late_metrics(result, error=None, t0=STARTUP):
    """Metrics of a RunResult over the samples after ``t0`` [s] only (the tracking after the
    start-up), for ``error`` (default the run's own); empty if the run lacks the columns.
    Reads the whole columns (a run of 40 s: 40 000 rows)."""
    column = RECORDED_ERRORS[error or error_of(result)]
    if column not in result.columns or YAW_RATE not in result.columns:
        return {}
    late = result.column("time") > t0
    return tracking_metrics(result.column(column)[late], result.column(YAW_RATE)[late])
