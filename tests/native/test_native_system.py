"""The all-native Figure 2 system against the Python one: for every curve, both controllers
(PID with the tuned gains, as the CLI applies them) and both couplings, the timeseries are
equal bit for bit (np.array_equal, tolerance 0: every native block computes the same doubles
as its twin, tests/native/test_native.py, so the closed loop does too). Mixed systems, some
blocks native, give the same numbers as well."""

from pathlib import Path

import numpy as np
import pytest

from orchestrator.building import build_c
from orchestrator.config import make_system
from orchestrator.cosim.master import simulate


def _system(trajectory, controller="lpc", coupling="gs", native=(), stop=40.0):
    """The run the CLI makes (tuned PID and PI gains, the default readings), with the native
    twin of each component in ``native``. The tricycle form starts with its controlled
    point on the path (reading D), as the paper's steering comparison does: from the default
    start its body point lies 0.92 m behind and the track is lost at the first step."""
    start = "point-tangent" if controller == "lpc-tricycle" else None
    py = make_system(trajectory, controller=controller, coupling=coupling, stop=stop, start=start)
    names = list(py.components) if native == ALL else native  # ALL: every component it has
    replace = {n: str(Path(py.components[n].fmu).with_name(
        build_c.NATIVE_TWINS[Path(py.components[n].fmu).name])) for n in names}
    return make_system(trajectory, controller=controller, coupling=coupling, stop=stop,
                       start=start, replace=replace or None)


ALL = "all"  # every component of the system (pure pursuit's has a second planner, "steered")


@pytest.mark.slow
@pytest.mark.parametrize("coupling", ["gs", "jacobi"])
@pytest.mark.parametrize("controller", ["lpc", "pid", "lpc-tricycle", "pure-pursuit", "stanley"])
@pytest.mark.parametrize("trajectory", ["circle", "ellipse", "lemniscate"])
def test_native_system_equals_the_python_system_bit_for_bit(fmu_dir, trajectory, controller,
                                                             coupling):
    """The CLI's run (its defaults: tuned gains, guidance error, start pose) with every FMU
    native against the same run with the pythonfmu FMUs: the same outcome and every column
    of every row the same double. (A run that loses the track must stop at the same step.)"""
    py = simulate(_system(trajectory, controller, coupling))
    nat = simulate(_system(trajectory, controller, coupling, native=ALL))
    assert all(Path(p).stem.endswith("C") for p, _ in nat.fmus.values())
    assert not any(Path(p).stem.endswith("C") for p, _ in py.fmus.values())
    assert nat.columns == py.columns
    assert (nat.reason, nat.t_end) == (py.reason, py.t_end)
    assert len(py.data) == round(py.t_end / 1e-3) > 0
    assert np.array_equal(nat.data, py.data)
    # the run did something: the drive unit moved along the curve
    x = py.column("plant.x_h")
    assert x.max() - x.min() > (1.0 if py.completed else 0.01)


@pytest.mark.parametrize("native", [
    ("planner",), ("plant",), ("tracker", "pi_left"), ("planner", "tracker", "ik", "pi_left", "pi_right"),
])
def test_mixed_systems_give_the_python_numbers(fmu_dir, native):
    """10 s of the lemniscate with some blocks native: the master needs no change, and the
    numbers are those of the all-Python system (tolerance 0)."""
    py = simulate(_system("lemniscate", stop=10.0))
    mixed = simulate(_system("lemniscate", native=native, stop=10.0))
    assert mixed.completed and len(mixed.data) == 10000
    assert {n for n, (p, _) in mixed.fmus.items() if Path(p).stem.endswith("C")} == set(native)
    assert np.array_equal(mixed.data, py.data)


@pytest.mark.subprocess
def test_mixed_pid_system_under_jacobi_and_multi_rate(fmu_dir):
    """PID on the guidance error (the default), Jacobi coupling, planner/tracker/IK every
    5 ms: native tracker and plant only; the run completes (the planner's outputs before its
    first long step ends are its t = 0 outputs: no reading, e_gui = 0)."""
    def system(native):
        s = make_system("circle", controller="pid", coupling="jacobi", stop=5.0)
        for name in native:
            comp = s.components[name]
            comp.fmu = str(Path(comp.fmu).with_name(build_c.NATIVE_TWINS[Path(comp.fmu).name]))
        for c in ("planner", "tracker", "ik"):
            s.components[c].every = 5
        return s
    py, mixed = simulate(system(())), simulate(system(("tracker", "plant")))
    assert (mixed.reason, mixed.t_end) == (py.reason, py.t_end) == ("finished", 5.0)
    assert np.array_equal(mixed.data, py.data)
