"""Declared min/max are the ranges the FMUs enforce (issue #19, point 6), both sets.

The declaration comes from each parameter's Var row (agv_laws.interface; every bound of every
row, both twins: tests/test_var_bounds.py); here the second route: every start value lies
inside its declared range, and a value outside it (one below min, one above max) is refused
at initialisation by the FMU itself.
"""

import pytest
from fmpy import read_model_description

from orchestrator.cosim.fmi import FmuCallError, FmuFile, Slave, extraction_for
from orchestrator.cosim.system import NATIVE_TWINS

ALL = sorted(NATIVE_TWINS) + sorted(NATIVE_TWINS.values())
# parameters the checks bound (FMI min is inclusive: "> 0" is min="0"); an FMU that declares
# none of these has lost its ranges
EXPECTED = {"AgvPlant": {"L_h", "m", "dt_max", "C_roll"}, "PiSpeedController": {"M_max"},
            "TrajectoryPlanner": {"curve", "a_lem", "V_amp", "a"}, "PidTracker": {"error_signal", "a"},
            "LpcTracker": {"a", "K"}, "LpcTricycleTracker": {"speed_form", "K_gamma", "L_b"},
            "InverseKinematics": {"L_h"}, "PurePursuitTracker": {"L_ahead", "a"},
            "StanleyTracker": {"k", "k_soft", "delta_max", "a"},
            "PoseSensor": {"sigma_xy", "sigma_phi", "T_s", "seed"}}


def _bounded(name, fmu_dir):
    md = read_model_description(str(fmu_dir / name))
    return [v for v in md.modelVariables if v.causality == "parameter"
            and (v.min is not None or v.max is not None)]


def _initialises(fmu_dir, name, var, value):
    f = FmuFile(str(fmu_dir / name))
    s = Slave("s", f, extraction_for(f))
    try:
        s.call("setupExperiment", None, 0.0)
        s.call("setInteger" if var.type == "Integer" else "setReal", [var.valueReference], [value])
        s.call("enterInitializationMode")
        try:
            s.call("exitInitializationMode")
        except FmuCallError:
            return False
        s.initialized = True
        return True
    finally:
        s.free()


@pytest.mark.parametrize("name", ALL)
def test_declared_ranges_are_enforced(fmu_dir, name):
    bounded = _bounded(name, fmu_dir)
    model = name[:-len("C.fmu")] if name in NATIVE_TWINS.values() else name[:-len(".fmu")]
    assert EXPECTED[model] <= {v.name for v in bounded}
    for v in bounded:
        cast = int if v.type == "Integer" else float
        lo = cast(v.min) if v.min is not None else None
        hi = cast(v.max) if v.max is not None else None
        start = cast(v.start)
        assert (lo is None or start >= lo) and (hi is None or start <= hi), v.name
        if lo is not None:
            assert not _initialises(fmu_dir, name, v, lo - 1), (v.name, "below min")
        if hi is not None:
            assert not _initialises(fmu_dir, name, v, hi + 1), (v.name, "above max")
