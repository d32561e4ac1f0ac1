"""Fitness functions (44) and (19) against hand-computed cases, and one real evaluation.

Hand cases use short sample vectors at step h (samples at t = h, 2h, ...); sums are
time-weighted by h as documented in orchestrator/tuning/fitness.py. Tolerance 1e-12:
the expected values are exact decimal arithmetic on a few numbers, so only
floating-point round-off (~1e-16 relative) separates them from the code's.
"""

import math

import pytest

from orchestrator.cosim.figure2 import figure2_system
from orchestrator.tuning.evaluators import pack_fmus, run_task
from orchestrator.tuning.fitness import evaluate_genes, fitness_19, fitness_44, lost_penalty

TOL = 1e-12


def test_44_completed_is_mae_over_e_max():
    # T = 4 samples * 0.5 s = 2 s; sum |e| h = (0.1 + 0.2 + 0.3 + 0.2) * 0.5 = 0.4 m s
    # (44) second row: 0.4 / (2 s * 0.4 m) = 0.5
    e = [0.1, -0.2, 0.3, 0.2]  # a signed error would enter as |e|
    assert fitness_44(e, h=0.5, t_sim=2.0, completed=True) == pytest.approx(0.5, abs=TOL)


def test_44_lost_track_is_one_plus_remaining_fraction():
    # lost at t_i = 3 s of T = 40 s: 1 + (40 - 3)/40 = 1.925
    e = [0.1, 0.2, 0.41]
    assert fitness_44(e, h=1.0, t_sim=40.0, completed=False) == pytest.approx(1.925, abs=TOL)
    # any lost track is worse than any completed run (completed: MAE < e_MAX -> < 1)
    assert lost_penalty(40.0 - 1e-9, 40.0) > 1.0 > fitness_44([0.399] * 4, 1.0, 4.0, True)


def test_44_error_above_e_max_counts_as_lost_even_if_flagged_completed():
    # |e| = 0.5 > e_MAX = 0.4 at the last sample: first row with t_i = t_end = 2 s of 2 s -> 1
    assert fitness_44([0.1, 0.5], h=1.0, t_sim=2.0, completed=True) == pytest.approx(1.0, abs=TOL)


def test_19_mean_speed_error():
    # |u - V_h| = 0.1, 0.3, 0.2 at h = 0.1 s, T = 0.3 s: (0.6 * 0.1) / 0.3 = 0.2 m/s
    u = [1.0, 0.5, 0.0]
    v = [0.9, 0.8, -0.2]
    assert fitness_19(u, v, h=0.1, t_sim=0.3, completed=True) == pytest.approx(0.2, abs=TOL)


def test_19_failed_run_gets_the_44_penalty():
    # stopped at t_end = 1 s of 4 s: 1 + 3/4 = 1.75, whatever the speed error was
    assert fitness_19([0.0], [0.0], h=1.0, t_sim=4.0, completed=False) == pytest.approx(1.75, abs=TOL)


def test_evaluate_matches_the_metrics_of_the_same_run(fmu_dir):
    """One real evaluation (2 s, shipped FMU bytes, as a worker does it): (44) of a completed
    run equals the master's MAE / e_MAX, and the PI fitness (19) is the mean |u - V_h|."""
    from orchestrator.cosim.master import simulate
    from orchestrator.outputs.metrics import result_metrics
    system = figure2_system("lemniscate", "pid", fmu_dir)
    system.stop = 2.0
    genes = (60.0, 100.0, 1.0)
    shipped, blobs = pack_fmus(system)
    assert all(isinstance(b, bytes) and len(b) > 1000 for b in blobs.values())
    f, reason, t_end = run_task(evaluate_genes, shipped, blobs, ("pid", genes))
    for name, g in zip(("Kp", "Ki", "Kd"), genes):
        system.components["tracker"].parameters[name] = g
    result = simulate(system)
    mae = result_metrics(result)["MAE"]
    assert reason == "finished" and t_end == pytest.approx(2.0)
    # same simulation, same arithmetic up to summation order: 1e-12 relative
    assert f == pytest.approx(mae / 0.40, rel=1e-12)
    lpc = figure2_system("lemniscate", "lpc", fmu_dir)
    lpc.stop = 2.0
    shipped, blobs = pack_fmus(lpc)
    f19, reason19, _ = run_task(evaluate_genes, shipped, blobs, ("pi", (100.0, 1000.0)))
    result = simulate(lpc)  # the PI genes above are the PI FMU's defaults: the same run
    u, v = result.column("tracker.u"), result.column("plant.V_h")
    assert reason19 == "finished"
    assert f19 == pytest.approx(float(abs(u - v).mean()), rel=1e-12)
    assert 0.0 < f19 < 0.1 and math.isfinite(f19)  # a stable speed loop: well under 0.1 m/s


def test_44_takes_the_magnitude_of_a_signed_error():
    # the guidance error is signed: e = (-0.1, -0.2, 0.3, -0.2) at h = 0.5 s, T = 2 s gives
    # sum |e| h = 0.4 m s and 0.4 / (2 * 0.4) = 0.5, as for the same magnitudes positive;
    # an error below -e_MAX is a lost track like one above +e_MAX
    assert fitness_44([-0.1, -0.2, 0.3, -0.2], h=0.5, t_sim=2.0, completed=True) == \
        pytest.approx(0.5, abs=TOL)
    assert fitness_44([-0.1, -0.5], h=1.0, t_sim=2.0, completed=True) == pytest.approx(1.0, abs=TOL)
    assert fitness_44([-0.1, -0.41], h=1.0, t_sim=4.0, completed=True) == pytest.approx(1.5, abs=TOL)


def test_44_uses_the_given_e_max():
    # e_MAX = 0.25 m: sum |e| h = (0.1 + 0.2) * 1 = 0.3 m s over T = 2 s -> 0.3 / (2 * 0.25) = 0.6;
    # |e| = 0.3 > 0.25 at t = 2 s of 4 s is lost there: 1 + (4 - 2)/4 = 1.5 (with the
    # default 0.40 the same samples complete: 0.4 / (4 * 0.4) = 0.25)
    assert fitness_44([0.1, -0.2], h=1.0, t_sim=2.0, completed=True, e_max=0.25) == \
        pytest.approx(0.6, abs=TOL)
    assert fitness_44([0.1, 0.3], h=1.0, t_sim=4.0, completed=True, t_end=2.0, e_max=0.25) == \
        pytest.approx(1.5, abs=TOL)
    assert fitness_44([0.1, 0.3], h=1.0, t_sim=4.0, completed=True) == pytest.approx(0.25, abs=TOL)
    # exactly at e_MAX still counts as kept (|e| <= e_MAX): 0.25 / (2 * 0.25) = 0.5; just
    # above it is lost at t_end = 2 s of 2 s: 1 + 0 = 1
    assert fitness_44([0.25, 0.0], h=1.0, t_sim=2.0, completed=True, e_max=0.25) == \
        pytest.approx(0.5, abs=TOL)
    assert fitness_44([0.2500001, 0.0], h=1.0, t_sim=2.0, completed=True, e_max=0.25) == \
        pytest.approx(1.0, abs=TOL)


def test_19_takes_the_magnitude_of_the_speed_error():
    # u - V_h = -0.1, +0.3 at h = 0.5 s, T = 1 s: (0.4 * 0.5) / 1 = 0.2 m/s (not 0.1)
    assert fitness_19([0.9, 1.3], [1.0, 1.0], h=0.5, t_sim=1.0, completed=True) == \
        pytest.approx(0.2, abs=TOL)


def test_lost_penalty_time_defaults_to_the_samples_times_the_step():
    # without t_end the run ended at len(e) * h: 3 samples at h = 0.5 s -> 1.5 s of 4 s:
    # 1 + 2.5/4 = 1.625 for (44); 2 samples -> 1 s: 1 + 3/4 = 1.75 for (19)
    assert fitness_44([0.1, 0.2, 0.5], h=0.5, t_sim=4.0, completed=False) == \
        pytest.approx(1.625, abs=TOL)
    assert fitness_19([0.0, 0.0], [0.0, 0.0], h=0.5, t_sim=4.0, completed=False) == \
        pytest.approx(1.75, abs=TOL)
