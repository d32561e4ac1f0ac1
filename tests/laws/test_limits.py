""""No limit" as a finite start value (#26): the steering limits of the plant and the tricycle
tracker and the PI torque limit default to +-NO_LIMIT (the largest double), which every FMI tool
can hold, and the laws of both twins apply it exactly as +-inf (``params.as_limit``)."""

import math
import random
import sys

import pytest
from fmpy import read_model_description

from agv_laws import params
from orchestrator.building import build_c

UNLIMITED = {  # FMU -> its "no limit" parameters and their default
    "AgvPlant.fmu": {"gamma_min": -params.NO_LIMIT, "gamma_max": params.NO_LIMIT},
    "LpcTricycleTracker.fmu": {"gamma_min": -params.NO_LIMIT, "gamma_max": params.NO_LIMIT},
    "PiSpeedController.fmu": {"M_max": params.NO_LIMIT},
}
BOTH = [(py, twin) for py in UNLIMITED for twin in (py, build_c.NATIVE_TWINS[py])]


def test_no_limit_is_the_largest_double_and_means_infinity():
    """Hand values: +-NO_LIMIT and beyond become +-inf; every other number, the next double
    inside included, stays as it is (a real, if huge, limit)."""
    assert params.NO_LIMIT == sys.float_info.max and math.isfinite(params.NO_LIMIT)
    below = math.nextafter(params.NO_LIMIT, 0.0)
    assert params.as_limit(params.NO_LIMIT) == math.inf and params.as_limit(-params.NO_LIMIT) == -math.inf
    assert params.as_limit(math.inf) == math.inf and params.as_limit(-math.inf) == -math.inf
    assert params.as_limit(below) == below and params.as_limit(-below) == -below
    assert params.as_limit(0.5) == 0.5 and params.as_limit(0.0) == 0.0
    assert math.isnan(params.as_limit(math.nan))  # refused by the FMUs' checks, not here


def test_no_fmu_has_a_non_finite_start_value(fmu_dir):
    """Every start value of every built FMU (both sets) is a finite number; the unlimited
    limits are +-NO_LIMIT, written so that they read back as exactly that double."""
    fmus = sorted(fmu_dir.glob("*.fmu"))
    assert len(fmus) >= 12  # six blocks of Figure 2 and the tricycle tracker, both twins
    for path in fmus:
        md = read_model_description(str(path), validate=False)
        for v in md.modelVariables:
            if v.start is not None and v.type == "Real":
                assert math.isfinite(float(v.start)), f"{path.name}: {v.name} start {v.start}"
    for py, twin in BOTH:
        md = read_model_description(str(fmu_dir / twin), validate=False)
        starts = {v.name: float(v.start) for v in md.modelVariables if v.name in UNLIMITED[py]}
        assert starts == UNLIMITED[py], twin


def _torques(fmu_instance, path, M_max, inputs):
    with fmu_instance(path, parameters={"M_max": M_max}) as (fmu, vr):
        out = []
        for k, (v_ref, v) in enumerate(inputs):
            fmu.setReal([vr["v_ref"], vr["v"]], [v_ref, v])
            fmu.doStep(k * 1e-3, 1e-3)
            out.append(fmu.getReal([vr["M"]])[0])
        return out


@pytest.mark.parametrize("name", ["PiSpeedController.fmu", "PiSpeedControllerC.fmu"])
def test_pi_no_limit_is_no_limit_even_for_an_infinite_torque(fmu_dir, fmu_instance, name):
    """The one case where a clamp at the largest double and no clamp differ: an infinite
    speed error gives M = +-inf. With M_max = NO_LIMIT (the default) or inf the torque stays
    +-inf (no limit); with the next double below it, a limit, it is clamped to that double.
    Finite errors give the same torques for NO_LIMIT as for inf (tolerance 0)."""
    path = fmu_dir / name
    below = math.nextafter(params.NO_LIMIT, 0.0)
    for sign in (1.0, -1.0):  # one fresh instance each: inf - inf in the integrator is nan
        hostile = [(sign * math.inf, 0.0)]
        for M_max in (params.NO_LIMIT, math.inf):
            assert _torques(fmu_instance, path, M_max, hostile) == [sign * math.inf]
        assert _torques(fmu_instance, path, below, hostile) == [sign * below]
    rng = random.Random(26)
    inputs = [(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)) for _ in range(300)]
    assert _torques(fmu_instance, path, params.NO_LIMIT, inputs) == \
        _torques(fmu_instance, path, math.inf, inputs)


def _plant_run(fmu_instance, path, parameters, steps=3000):
    rng = random.Random(5)
    with fmu_instance(path, parameters=parameters) as (fmu, vr):
        outs = [vr[n] for n in ("x_h", "y_h", "phi_h", "gamma")]
        rows = []
        for k in range(steps):
            fmu.setReal([vr["M_L"], vr["M_R"]], [rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)])
            fmu.doStep(k * 1e-3, 1e-3)
            rows.append(tuple(fmu.getReal(outs)))
        return rows


@pytest.mark.parametrize("name", ["AgvPlant.fmu", "AgvPlantC.fmu"])
def test_plant_default_limits_are_no_limits(fmu_dir, fmu_instance, name):
    """Random wheel torques that swing the drive unit far round: the default limits
    (+-NO_LIMIT) give bitwise the run of explicit +-inf, and a limit of 0.1 rad binds
    (|gamma| never beyond 0.1 rad, while the unlimited run goes past it)."""
    path = fmu_dir / name
    default = _plant_run(fmu_instance, path, {})
    assert default == _plant_run(fmu_instance, path, {"gamma_min": -math.inf, "gamma_max": math.inf})
    limited = _plant_run(fmu_instance, path, {"gamma_min": -0.1, "gamma_max": 0.1})
    assert max(abs(r[3]) for r in default) > 0.2
    assert max(abs(r[3]) for r in limited) <= 0.1 + 1e-12  # gamma = phi_h - phi_b, rounded


def _tricycle_refs(fmu_instance, path, parameters):
    rng = random.Random(7)
    with fmu_instance(path, parameters=parameters) as (fmu, vr):
        names = ("x_d", "y_d", "phi_d", "dx_d", "dy_d", "v_refd", "x_b", "y_b", "phi_b", "gamma")
        refs = []
        for k in range(500):
            fmu.setReal([vr[n] for n in names], [rng.uniform(-2.0, 2.0) for _ in names])
            fmu.doStep(k * 1e-3, 1e-3)
            refs.append(fmu.getReal([vr["gamma_ref"], vr["w"]]))
        return refs


@pytest.mark.parametrize("name", ["LpcTricycleTracker.fmu", "LpcTricycleTrackerC.fmu"])
def test_tricycle_default_limits_are_no_limits(fmu_dir, fmu_instance, name):
    """Random inputs: gamma_ref with the default limits equals gamma_ref with +-inf
    (tolerance 0) and reaches beyond 1 rad; with limits of +-0.3 rad it stays within them."""
    path = fmu_dir / name
    default = _tricycle_refs(fmu_instance, path, {})
    assert default == _tricycle_refs(fmu_instance, path, {"gamma_min": -math.inf,
                                                          "gamma_max": math.inf})
    assert max(abs(g) for g, _ in default) > 1.0
    limited = _tricycle_refs(fmu_instance, path, {"gamma_min": -0.3, "gamma_max": 0.3})
    assert max(abs(g) for g, _ in limited) == 0.3  # saturated exactly at the limit


@pytest.mark.parametrize("setting, ok", [
    ({"plant.gamma_max": math.inf, "plant.gamma_min": -math.inf}, True),
    ({"plant.gamma_max": params.NO_LIMIT, "pi_left.M_max": params.NO_LIMIT}, True),
    ({"plant.gamma_max": 0.5}, True),
    ({"plant.gamma_min": math.inf}, "plant.gamma_min must be finite"),  # the other sign
    ({"plant.gamma_max": -params.NO_LIMIT}, "out of range"),
    ({"plant.m": params.NO_LIMIT}, "out of range"),  # not a limit: its default is finite
    ({"plant.m": math.inf}, "plant.m must be finite"),
])
def test_the_master_takes_no_limit_only_where_the_default_is_no_limit(fmu_dir, setting, ok):
    from orchestrator.config import make_system
    from orchestrator.cosim.system import validate
    from orchestrator.errors import ConfigError
    system = make_system("circle", parameters=setting, controller="lpc-tricycle")
    if ok is True:
        validate(system)  # the tracker's linked limits (plant.gamma_*) pass too
        for name, value in setting.items():
            comp, var = name.split(".")
            assert system.components[comp].parameters[var] == value
    else:
        with pytest.raises(ConfigError, match=ok):
            validate(system)
