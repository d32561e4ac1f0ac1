"""The Figure 2 system closed-loop through the master: LPC completes every curve."""

import numpy as np
import pytest

from orchestrator.cosim.master import simulate
from orchestrator.cosim.figure2 import figure2_system
from orchestrator.outputs.metrics import result_metrics


@pytest.fixture(scope="module")
def runs(fmu_dir):
    out = {}
    for traj in ("circle", "ellipse", "lemniscate"):
        out[traj] = simulate(figure2_system(traj, "lpc"))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("traj", ["circle", "ellipse", "lemniscate"])
def test_lpc_completes_40_s_with_mae_below_5_mm(runs, traj):
    r = runs[traj]
    assert r.completed and r.reason == "finished", r.message
    assert r.t_end == pytest.approx(40.0, abs=1e-9)
    assert len(r.data) == 40000  # one row per 1 ms communication step
    m = result_metrics(r)
    assert m["MAE"] <= 5e-3
    # the error never approaches the loss threshold; the largest is the start offset a = 8 cm
    assert m["MAX"] < 0.1


@pytest.mark.slow
def test_two_pi_instances_act_independently_in_the_loop(runs):
    r = runs["lemniscate"]
    ml, mr = r.column("pi_left.M"), r.column("pi_right.M")
    # turning needs different wheel torques: the instances do not share state
    assert np.max(np.abs(ml - mr)) > 0.1
    # each wheel follows its own reference: v_L tracks v_L_ref, v_R tracks v_R_ref
    for side in ("L", "R"):
        err = r.column(f"ik.v_{side}_ref") - r.column(f"plant.v_{side}")
        assert np.mean(np.abs(err[1000:])) < 0.01


@pytest.mark.slow
def test_plant_invariants_hold_in_closed_loop(runs):
    for r in runs.values():
        assert np.max(np.abs(r.column("plant.res_10"))) < 1e-12
        assert np.max(np.abs(r.column("plant.res_11"))) < 1e-12
        assert np.max(r.column("plant.hitch")) < 1e-8


@pytest.mark.slow
def test_gauss_seidel_order_reads_current_planner_and_previous_plant(runs):
    r = runs["circle"]
    # tracker.e at row n is computed from planner outputs of row n and plant outputs of row n-1
    a = 0.08
    xd, yd = r.column("planner.x_d")[1:], r.column("planner.y_d")[1:]
    xh, yh, ph = (r.column(f"plant.{k}")[:-1] for k in ("x_h", "y_h", "phi_h"))
    e = np.hypot(xd - xh - a * np.cos(ph), yd - yh - a * np.sin(ph))
    assert np.max(np.abs(e - r.column("tracker.e")[1:])) < 1e-12
