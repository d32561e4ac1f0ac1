"""The exported lemniscate system runs in DNV's libcosim (libcosimpy) and agrees with this
project's master in Jacobi coupling, which is what libcosim's fixed-step algorithm does.

libcosim runs in a subprocess (this file run as a script): it loads and unloads the FMU
libraries itself, and a Python FMU's library must not be unloaded inside an interpreter
that goes on running (see orchestrator.cosim.fmi.Extraction).
"""

import sys

import numpy as np
import pytest
from conftest import run_host_script

from orchestrator.cli import main
from orchestrator.cosim.master import simulate
from orchestrator.ssp.read import read_system

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier

STEPS = 40_000  # 40 s at 1 ms
STEP_NS = 1_000_000  # libcosim time is integer nanoseconds
OBSERVED = ("x_h", "y_h")


def run_libcosim(ssp, steps, out):
    """Run ``ssp`` in libcosim for ``steps`` base steps; save the plant's position."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(ssp_path=ssp)  # step size from the osp: annotation
    observer = CosimObserver.create_time_series(buffer_size=steps + 1)
    execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    for name in OBSERVED:
        observer.start_time_series(plant, refs[name], CosimVariableType.REAL)
    if not execution.step(steps):
        raise SystemExit("libcosim step failed")
    data = {"current_time": np.int64(execution.status().current_time)}
    for name in OBSERVED:
        t, n, v = observer.time_series_real_samples(plant, refs[name], from_step=1, sample_count=steps)
        data[name], data["time_ns"], data["step"] = np.array(v), np.array(t), np.array(n)
    np.savez(out, **data)


@pytest.fixture(scope="module")
def lemniscate(fmu_dir, tmp_path_factory):
    """The lemniscate system exported by the CLI, and its libcosim run (40 s)."""
    base = tmp_path_factory.mktemp("libcosim")
    out = base / "lemniscate"
    assert main(["export-ssp", "lemniscate", "--out", str(out)]) == 0
    npz = base / "libcosim.npz"
    run_host_script(__file__, out / "lemniscate-lpc.ssp", STEPS, npz)
    return out, dict(np.load(npz))


def _position_difference(result, lc):
    return np.hypot(result.column("plant.x_h") - lc["x_h"], result.column("plant.y_h") - lc["y_h"])


@pytest.mark.slow
def test_libcosim_uses_integer_nanosecond_steps_of_the_exported_step_size(lemniscate):
    _, lc = lemniscate
    assert int(lc["current_time"]) == STEPS * STEP_NS
    assert np.array_equal(lc["step"], np.arange(1, STEPS + 1))
    assert np.array_equal(lc["time_ns"], np.arange(1, STEPS + 1) * STEP_NS)


@pytest.mark.slow
def test_libcosim_matches_the_jacobi_master_within_1e_9_m(lemniscate):
    """Bound 1e-9 m over 40 s (issue #4). Measured: 9e-15 m. Initialisation agrees
    exactly: libcosim transfers the outputs read after fmi2ExitInitializationMode before its
    first step, as this master does, and x0/y0 are concrete values in the .ssv; the first
    8 steps are bit-identical. The remaining difference is time: libcosim passes
    t = k*1e6 ns / 1e9 to fmi2DoStep, this master t = k*0.001, and the two doubles first
    differ (by one ulp) at k = 9, the step where the positions first differ; they differ
    at about 13 % of the steps, moving the planner's outputs by ~1e-16 relative."""
    out, lc = lemniscate
    system = read_system(out)
    system.coupling = "jacobi"
    jacobi = simulate(system)
    assert jacobi.completed and len(jacobi.data) == len(lc["x_h"]) == STEPS
    d = _position_difference(jacobi, lc)
    assert d.max() <= 1e-9, f"max position difference {d.max():.3g} m"
    # the parameter sets reached libcosim: the plant starts at the planner's first point
    assert lc["x_h"][0] == pytest.approx(2.2627416997969525, abs=1e-9)
    # and the AGV went round the lemniscate (about 4.5 m wide)
    assert lc["x_h"].max() - lc["x_h"].min() > 4.0

    # The comparison can tell couplings apart: Gauss-Seidel moves the drive unit by
    # ~1 mm, six orders of magnitude above the bound.
    system.coupling = "gs"
    gs = simulate(system)
    assert _position_difference(gs, lc).max() > 1e-4



@pytest.mark.slow
def test_multi_rate_outputs_appear_when_the_slow_step_ends_as_in_libcosim(fmu_dir, tmp_path):
    """Planner, tracker and IK every 10 ms, PI and plant every 1 ms, 5 s: libcosim passes a
    slow component's outputs on when its long step is complete; this master's Jacobi
    coupling does the same (orchestrator.cosim.stepping._due), so the runs agree like the
    single-rate ones. (Publishing them at once instead differed by 9 mm after 5 s.)"""
    steps = 5000
    out = tmp_path / "multirate"
    every = ["--every", "planner=10", "--every", "tracker=10", "--every", "ik=10"]
    assert main(["export-ssp", "lemniscate", "--out", str(out), *every]) == 0
    npz = tmp_path / "libcosim.npz"
    run_host_script(__file__, out / "lemniscate-lpc.ssp", steps, npz)
    lc = dict(np.load(npz))
    system = read_system(out)
    assert system.components["planner"].every == 10 and system.components["plant"].every == 1
    system.coupling = "jacobi"
    system.stop = steps * 1e-3
    ours = simulate(system)
    assert ours.completed and len(ours.data) == steps
    d = _position_difference(ours, lc)
    assert d.max() <= 1e-9, f"max position difference {d.max():.3g} m"  # measured 3.8e-15 m
    system.coupling = "gs"  # the comparison can tell the couplings apart (measured 14 mm)
    assert _position_difference(simulate(system), lc).max() > 1e-4


if __name__ == "__main__":
    from orchestrator.cosim.fmi import exit_process
    run_libcosim(sys.argv[1], int(sys.argv[2]), sys.argv[3])
    exit_process(0)  # results are saved; skip the interpreter teardown (see exit_process)
