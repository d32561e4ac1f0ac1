"""The pose sensor in Figure 2 (issue 23): when it is there, what it feeds, that it changes
nothing with no noise, that a seed reproduces a noisy run bit for bit in both FMU sets, and
that the headline error stays the true one."""

import math

import numpy as np
import pytest

from orchestrator.api import simulate
from orchestrator.config import make_system
from orchestrator.errors import ConfigError

NOISY = {"sensor.sigma_xy": 0.002, "sensor.sigma_phi": 0.004, "sensor.seed": 7}


def test_a_sensor_setting_puts_the_sensor_in_and_names_the_run(fmu_dir):
    assert "sensor" not in make_system("circle").components
    for kw in ({"sensor": True}, {"parameters": {"sensor.seed": 3}}):
        s = make_system("circle", **kw)
        assert list(s.components)[:2] == ["sensor", "guidance"] and s.label == "circle-lpc-sensor"
    with pytest.raises(ConfigError, match="sensor must be True or False"):
        make_system("circle", sensor="yes")


def test_the_scenario_switch_is_checked(tmp_path):
    bad = tmp_path / "s.toml"
    bad.write_text('trajectory = "circle"\nsensor = 1\n')
    with pytest.raises(ConfigError, match="sensor must be true or false"):
        make_system(scenario=bad)
    good = tmp_path / "g.toml"
    good.write_text('trajectory = "circle"\nsensor = true\n')
    assert "sensor" in make_system(scenario=good).components


@pytest.mark.parametrize("controller", ["lpc", "lpc-tricycle"])
def test_without_noise_the_sensor_changes_no_bit(fmu_dir, controller):
    # Gauss-Seidel: the sensor and the guidance planner step first, so with sigma = 0 and
    # T_s = 0 every column of the run without them is reproduced exactly
    a = simulate("ellipse", controller=controller, fmus="native", stop=3.0)
    b = simulate("ellipse", controller=controller, fmus="native", stop=3.0, sensor=True)
    for i, col in enumerate(a.result.columns):
        assert np.array_equal(a.result.data[:, i], b.result.column(col)), col
    g = [c for c in b.result.columns if c.startswith("guidance.")]
    assert len(g) > 10 and all(np.array_equal(b.result.column(c), b.result.column("planner" + c[8:]))
                               for c in g)
    # the sensor measures the pose the tracker controls (the body's for the tricycle form) at
    # the step's start: row n holds the plant's pose of row n - 1 (a row is the state after
    # its step)
    pose = "x_b" if controller == "lpc-tricycle" else "x_h"
    assert np.array_equal(b.result.column("sensor.x_m")[1:], b.result.column(f"plant.{pose}")[:-1])


def test_a_seed_reproduces_a_noisy_run_in_both_fmu_sets(fmu_dir):
    runs = [simulate("lemniscate", fmus=f, stop=2.0, parameters=NOISY) for f in ("native", "native", "python")]
    for r in runs[1:]:
        assert np.array_equal(r.result.data, runs[0].result.data)
    other = simulate("lemniscate", fmus="native", stop=2.0, parameters={**NOISY, "sensor.seed": 8})
    assert not np.array_equal(other.result.column("sensor.x_m"), runs[0].result.column("sensor.x_m"))


def test_the_tracker_sees_the_noise_and_the_headline_error_is_the_true_one(fmu_dir):
    r = simulate("lemniscate", fmus="native", stop=4.0,
                 parameters={"sensor.sigma_xy": 0.002, "sensor.seed": 7}).result
    noise = r.column("sensor.x_m")[1:] - r.column("plant.x_h")[:-1]  # the pose at the step's start
    # 4000 samples of N(0, sigma^2): the sample deviation is within 10 % of sigma (its own
    # relative spread is 1/sqrt(2 n) = 1.1 %: 10 % is 9 of those)
    assert np.std(noise) == pytest.approx(0.002, rel=0.10)
    assert abs(np.mean(noise)) < 4 * 0.002 / math.sqrt(len(noise))
    # the planner reads the true pose (its e_gui: the headline guidance error), the guidance
    # instance the measured one; the tracker reads the measured pose
    assert not np.array_equal(r.column("guidance.e_gui"), r.column("planner.e_gui"))
    wiring = r.wiring["connections"]
    assert "sensor.x_m -> tracker.x_h" in wiring and "plant.x_h -> planner.x_h" in wiring
    assert "guidance.x_d -> tracker.x_d (by name)" in wiring


def test_sample_and_hold_at_the_measurement_period(fmu_dir):
    r = simulate("circle", fmus="native", stop=1.0,
                 parameters={"sensor.sigma_xy": 0.001, "sensor.T_s": 0.02, "sensor.seed": 1}).result
    x = r.column("sensor.x_m")
    changes = np.flatnonzero(np.diff(x) != 0.0) + 1  # rows where a new sample appears
    # the sample of step n (n = 0, 20, 40, ...) is the output after that step: row n
    assert list(changes) == list(range(20, 1000, 20))


def test_the_steering_rate_limit_holds_in_a_run(fmu_dir):
    # the tricycle form's start-up turns the drive unit at ~100 rad/s unlimited (docs/model.md)
    free = simulate("ellipse", controller="lpc-tricycle", fmus="native", stop=3.0).result
    lim = simulate("ellipse", controller="lpc-tricycle", fmus="native", stop=3.0,
                   parameters={"plant.gamma_rate_max": 3.0}).result
    rate = lambda r: np.max(np.abs(np.diff(r.column("plant.gamma")) / np.diff(r.column("time"))))  # noqa: E731
    assert rate(free) > 30.0  # the limit binds
    assert rate(lim) <= 3.0 * (1 + 1e-9)  # |d gamma| <= rate * dt in every sub-step
    assert rate(lim) > 2.9  # and it is reached, not merely respected


def test_the_period_check_before_the_run_is_the_sensor_law_s():
    # the master refuses a T_s that is no multiple of the step before anything runs, with
    # the tolerance the FMU would apply at its first step
    from agv_laws import sensor
    from orchestrator.cosim import system
    assert system.SENSOR_PERIOD_TOL == sensor.PERIOD_TOL
    ok = make_system("circle", fmus="native", parameters={"sensor.T_s": 0.003})
    system.validate(ok)  # 3 steps
    slow = make_system("circle", fmus="native", parameters={"sensor.T_s": 0.003},
                       every={"sensor": 2})
    with pytest.raises(ConfigError, match="sensor's communication step 0.002 s"):
        system.validate(slow)  # 1.5 of the sensor's 2 ms steps


def test_a_scenario_run_with_another_controller_has_a_label_of_its_own():
    # results/<label>/ must not be overwritten by the same scenario run with other choices
    from orchestrator.paths import ROOT
    scenario = ROOT / "scenarios" / "realistic.toml"
    assert make_system(scenario=scenario).label == "realistic"
    assert make_system(scenario=scenario, controller="pid").label == "realistic-pid"
    assert make_system("circle", scenario=scenario, controller="stanley").label == "realistic-circle-stanley"
    assert make_system("lemniscate", scenario=scenario, controller="lpc").label == "realistic"
