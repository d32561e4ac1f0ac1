"""Tracking metrics (45)-(49) and the yaw-rate figure YAR, time-weighted by the step."""

import numpy as np


def tracking_metrics(e, phi_h_dot, dt=None):
    """MAE, RMSE, ME, STD (about ME), MAX of the tracking error ``e`` [m] and YAR [rad/s].

    ``dt`` are the step lengths [s] of the samples (weights); equal weights if None.
    ``e`` is the Euclidean error, so ME equals MAE; both are reported as the paper does.
    """
    e = np.asarray(e, dtype=float)
    if e.size == 0:
        return {k: float("nan") for k in ("MAE", "RMSE", "ME", "STD", "MAX", "YAR")}
    w = np.ones_like(e) if dt is None else np.asarray(dt, dtype=float)
    w = w / w.sum()
    me = float(np.dot(w, e))
    return {
        "MAE": float(np.dot(w, np.abs(e))),  # (45)
        "RMSE": float(np.sqrt(np.dot(w, e * e))),  # (46)
        "ME": me,  # (47)
        "STD": float(np.sqrt(np.dot(w, (e - me) ** 2))),  # (48)
        "MAX": float(np.max(np.abs(e))),  # (49)
        "YAR": float(np.dot(w, np.abs(np.asarray(phi_h_dot, dtype=float)))),
    }


def result_metrics(result):
    """Metrics of a RunResult (needs tracker.e and plant.phi_h_dot columns)."""
    if "tracker.e" not in result.columns or "plant.phi_h_dot" not in result.columns:
        return {}
    return tracking_metrics(result.column("tracker.e"), result.column("plant.phi_h_dot"))
