"""Tracking metrics (45)-(49) and YAR (orchestrator/outputs/metrics.py).

Hand-derived values on a small error signal, and the two routes to the metrics of a run
(whole columns through ``tracking_metrics``, chunk by chunk through ``block_metrics``, the
one ``result_metrics`` uses so that long runs need no whole column in memory).
"""

import math

import numpy as np
import pytest

from orchestrator.cosim.master import simulate
from orchestrator.cosim.figure2 import figure2_system
from orchestrator.outputs.metrics import block_metrics, result_metrics, tracking_metrics


def test_hand_derived_values():
    # e = (0.1, 0.3, 0.2, 0.4) m: MAE = ME = 0.25, RMSE = sqrt(0.30/4) = sqrt(0.075),
    # STD = sqrt((0.0225 + 0.0025 + 0.0025 + 0.0225)/4) = sqrt(0.0125), MAX 0.4;
    # YAR = mean |(1, -1, 2, -2)| = 1.5 rad/s. Exact to a few ulps (1e-15).
    e = [0.1, 0.3, 0.2, 0.4]
    m = tracking_metrics(e, [1.0, -1.0, 2.0, -2.0])
    expected = {"MAE": 0.25, "ME": 0.25, "RMSE": math.sqrt(0.075), "STD": math.sqrt(0.0125),
                "MAX": 0.4, "YAR": 1.5}
    for k, v in expected.items():
        assert m[k] == pytest.approx(v, abs=1e-15), k
    data = np.column_stack([np.arange(4.0), e, [1.0, -1.0, 2.0, -2.0]])
    for rows in (1, 2, 3, 4):  # any blocking gives the same values to rounding
        blocks = lambda: (data[i:i + rows] for i in range(0, 4, rows))  # noqa: E731
        b = block_metrics(blocks, 4, 1, 2)
        for k, v in expected.items():
            assert b[k] == pytest.approx(v, abs=1e-15), (rows, k)


def test_hand_derived_values_of_a_signed_error():
    # the guidance error is signed: e = (0.1, -0.3, 0.2, -0.4) m gives MAE = 0.25 (|e|),
    # ME = -0.1 (the mean offset), RMSE = sqrt(0.30/4), STD about ME from the deviations
    # (0.2, -0.2, 0.3, -0.3): sqrt(0.26/4) = sqrt(0.065), MAX = |e| max = 0.4 (not max e).
    # Exact to a few ulps (1e-15).
    m = tracking_metrics([0.1, -0.3, 0.2, -0.4], [1.0, -1.0, 2.0, -2.0])
    expected = {"MAE": 0.25, "ME": -0.1, "RMSE": math.sqrt(0.075), "STD": math.sqrt(0.065),
                "MAX": 0.4, "YAR": 1.5}
    for k, v in expected.items():
        assert m[k] == pytest.approx(v, abs=1e-15), k


def test_non_finite_error_gives_nan_max_and_mean():
    data = np.array([[0.0, 0.1, 0.0], [1.0, math.nan, 0.0], [2.0, 0.2, 0.0]])
    for rows in (1, 3):
        b = block_metrics(lambda: (data[i:i + rows] for i in range(0, 3, rows)), 3, 1, 2)
        assert math.isnan(b["MAX"]) and math.isnan(b["MAE"])


def test_empty_run_gives_nan():
    b = block_metrics(lambda: iter(()), 0, 1, 2)
    assert all(math.isnan(v) for v in b.values())


@pytest.fixture(scope="module")
def runs(fmu_dir):
    s = figure2_system("lemniscate")
    s.stop = 5.0
    return simulate(s.copy()), simulate(s.copy(), chunk_rows=777)


def test_run_metrics_in_one_chunk_are_bitwise_the_whole_column_metrics(runs):
    r, _ = runs
    assert not r.recording.spilled
    for error, column in (("guidance", "planner.e_gui"), ("tracking", "tracker.e")):
        whole = tracking_metrics(r.column(column), r.column("plant.phi_h_dot"))
        assert result_metrics(r, error) == whole
    assert result_metrics(r) == result_metrics(r, "guidance")  # the run's own error: the default


def test_run_metrics_over_spilled_chunks_agree_to_rounding(runs):
    # 5000 rows in 7 blocks: only the order of the sums differs; 1e-14 relative is ~50 ulps
    r, spilled = runs
    assert spilled.recording.spilled
    a, b = result_metrics(r), result_metrics(spilled)
    assert b["MAX"] == a["MAX"]
    for k in ("MAE", "RMSE", "ME", "STD", "YAR"):
        assert b[k] == pytest.approx(a[k], rel=1e-14), k


def test_late_metrics_are_those_of_the_samples_after_the_start_up():
    """Hand-made result: 10 samples at t = 1..10 s; the guidance error is 1 m up to t = 5 s
    and -0.1 m after (the STARTUP boundary sample t = 5 s belongs to the start-up), the yaw
    rate 2 rad/s then 0.5: over t > 5 s, MAE = RMSE = MAX = 0.1, ME = -0.1, STD = 0, YAR =
    0.5 exactly; the whole run's metrics keep the start-up."""
    from orchestrator.cosim.master import RunResult
    from orchestrator.outputs.metrics import STARTUP, late_metrics
    assert STARTUP == 5.0
    t = np.arange(1.0, 11.0)
    e = np.where(t <= 5.0, 1.0, -0.1)
    yaw = np.where(t <= 5.0, 2.0, 0.5)
    result = RunResult(columns=["time", "planner.e_gui", "plant.phi_h_dot"],
                       data=np.column_stack([t, e, yaw]), completed=True, reason="finished",
                       t_end=10.0, monitor=("planner", "e_gui", 0.4))
    late = late_metrics(result)
    assert late == pytest.approx({"MAE": 0.1, "RMSE": 0.1, "ME": -0.1, "STD": 0.0, "MAX": 0.1,
                                  "YAR": 0.5}, abs=1e-15)
    assert result_metrics(result)["MAE"] == pytest.approx(0.55)  # (5 * 1 + 5 * 0.1) / 10
    assert late_metrics(result, t0=0.0) == pytest.approx(result_metrics(result), abs=1e-15)
    assert late_metrics(result, "tracking") == {}  # no tracker.e column


@pytest.mark.subprocess
def test_metrics_do_not_depend_on_the_blas_thread_count():
    """The same errors give the same metrics, to the last bit, whatever the BLAS threads:
    computed in fresh interpreters with OPENBLAS_NUM_THREADS (and OMP, MKL) 1 and 2. A BLAS
    dot product over 40 000 samples splits the sum over its threads (its last bit moved
    this way: Dask sets these variables to 1 in the process that starts a local cluster)."""
    import json
    import os
    import subprocess
    import sys
    script = ("import json, numpy as np\n"
              "from orchestrator.outputs.metrics import tracking_metrics, block_metrics\n"
              "rng = np.random.default_rng(7)\n"
              "e = rng.normal(1e-3, 5e-4, 40000); y = rng.normal(0.0, 1.0, 40000)\n"
              "rows = np.column_stack([e, y])\n"
              "out = [tracking_metrics(e, y), block_metrics(lambda: [rows], len(rows), 0, 1)]\n"
              "print(json.dumps([{k: v.hex() for k, v in m.items()} for m in out]))\n")
    outs = []
    for threads in ("1", "2"):
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads,
                   MKL_NUM_THREADS=threads)
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                              env=env, timeout=120)
        assert proc.returncode == 0, proc.stderr
        outs.append(json.loads(proc.stdout))
    assert outs[0] == outs[1]
    assert outs[0][0] == outs[0][1]  # one block: block_metrics is tracking_metrics, bitwise


def test_the_along_track_error_closes_the_triangle_on_the_circle(fmu_dir):
    """Three recorded errors, two routes: on the circle of radius R a point at signed lateral
    offset e_gui (+ = path on its left: outside the counter-clockwise circle, at radius
    R + e_gui) that lags e_along behind hd(t) along the path sits at the angle e_along/R from
    hd(t), so by the law of cosines its distance to hd(t), the tracking error tracker.e, is
    sqrt(R^2 + (R + e_gui)^2 - 2 R (R + e_gui) cos(e_along / R)). Pure pursuit: the controlled
    point is a = 8 cm ahead of the axle it steers, so both errors are large. Tolerance 1e-9 m:
    the planner's closest-point search stops at Newton steps of 1e-8 rad (quadratic
    convergence leaves far less), everything else is rounding."""
    import orchestrator
    run = orchestrator.simulate("circle", controller="pure-pursuit", stop=3.0, fmus="native",
                                build=False)
    R = run.parameters["planner"]["a_cir"]
    late = run["time"] > 0.5  # the first readings: the guidance search is still global
    e_gui, e_along, e = run["planner.e_gui"][late], run["planner.e_along"][late], run["tracker.e"][late]
    closed = np.sqrt(R * R + (R + e_gui) ** 2 - 2 * R * (R + e_gui) * np.cos(e_along / R))
    assert np.max(np.abs(closed - e)) < 1e-9
    assert np.min(np.abs(e_along)) > 0.07  # ahead by about a: a real lag, not zero
    assert set(run.errors) == {"tracking", "guidance", "along", "guidance-steered"}  # it steers its axle


def test_every_run_records_the_late_metrics_of_every_error(fmu_dir):
    """errors_late is (45)-(49) of each recorded error over t > 5 s, by the one formula of
    ``tracking_metrics`` on the columns cut by hand (another route than late_metrics')."""
    import orchestrator
    run = orchestrator.simulate("lemniscate", stop=7.0, fmus="native", build=False)
    late = run["time"] > 5.0
    for name, column in (("tracking", "tracker.e"), ("guidance", "planner.e_gui"),
                         ("along", "planner.e_along")):
        expected = tracking_metrics(run[column][late], run["plant.phi_h_dot"][late])
        assert run.errors_late[name] == expected, name
        assert run.errors_late[name] != run.errors[name]
