"""The exported lemniscate system runs in Ecos (ecospy) and agrees with this project's
master in Jacobi coupling, which is what Ecos's fixed-step algorithm does.

Ecos runs in a subprocess (this file run as a script), for the same reason as libcosim in
test_libcosim.py: it loads and unloads the FMU libraries itself. ecospy ignores the SSP's
step size (it is passed explicitly) and applies a parameter set only when it is named in
``init`` (docs/fmi-notes.md); the exported .ssv files carry the system's label as their name.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_host_script

from orchestrator.cli import main
from orchestrator.cosim.master import simulate
from orchestrator.ssp.read import read_system

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier

STEPS = 40_000  # 40 s at 1 ms
STEP = 1e-3  # [s]


def load_tbb():
    """Make ``libtbb.so.12`` (needed by ecospy's libecosc.so) available from the ``tbb``
    wheel in this environment (``<prefix>/lib``), so no Debian package is needed: a library
    loaded with RTLD_GLOBAL satisfies a later dependency on the same soname."""
    import ctypes
    lib = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if lib.is_file():
        ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)


def run_ecos(ssp, steps, parameter_set, out):
    """Run ``ssp`` in Ecos for ``steps`` steps of STEP; save the plant's position and the
    time Ecos reports after each step."""
    load_tbb()
    from ecospy import EcosSimulation
    sim = EcosSimulation(ssp_path=ssp, step_size=STEP)
    try:
        if not sim.init(0.0, parameter_set=parameter_set):
            raise SystemExit("ecos init failed")
        kp = sim.get_real("pi_left::Kp")
        x, y, t = np.empty(steps), np.empty(steps), np.empty(steps)
        for k in range(steps):
            t[k] = sim.step()
            x[k] = sim.get_real("plant::x_h")
            y[k] = sim.get_real("plant::y_h")
        np.savez(out, x_h=x, y_h=y, t=t, Kp=kp)
        sim.terminate()
    finally:
        sim.free()


@pytest.fixture(scope="module")
def ecos_run(fmu_dir, tmp_path_factory):
    base = tmp_path_factory.mktemp("ecos")
    out = base / "lemniscate"
    assert main(["export-ssp", "lemniscate", "--out", str(out)]) == 0
    npz = base / "ecos.npz"
    run_host_script(__file__, out / "lemniscate-lpc.ssp", STEPS, "lemniscate-lpc", npz, timeout=600)
    return out, dict(np.load(npz))


@pytest.mark.slow
def test_ecos_matches_the_jacobi_master_within_1e_9_m(ecos_run):
    """Same bound as for libcosim (issue #4). Ecos adds the step to its time (t += h:
    39.99999999999748 s after 40 000 steps) where this master passes k*h, so the planner
    sees times a few ulps apart from step 17 on; measured 1.6e-11 m over 40 s, against
    1.4 mm for Gauss-Seidel coupling."""
    out, ec = ecos_run
    # the parameter set reached Ecos: committed PI gain, plant starting on the curve
    gains = read_system(out).components["pi_left"].parameters
    assert float(ec["Kp"]) == gains["Kp"] != 100.0  # 100 is the FMU's default
    assert ec["x_h"][0] == pytest.approx(2.2627416997969525, abs=1e-6)
    assert ec["t"][-1] == pytest.approx(STEPS * STEP, abs=1e-9)
    system = read_system(out)
    system.coupling = "jacobi"
    jacobi = simulate(system)
    assert jacobi.completed and len(jacobi.data) == STEPS
    d = np.hypot(jacobi.column("plant.x_h") - ec["x_h"], jacobi.column("plant.y_h") - ec["y_h"])
    assert d.max() <= 1e-9, f"max position difference {d.max():.3g} m"
    assert ec["x_h"].max() - ec["x_h"].min() > 4.0  # it went round the lemniscate
    # the comparison can tell the couplings apart: Gauss-Seidel is ~1 mm away
    system.coupling = "gs"
    gs = simulate(system)
    assert np.hypot(gs.column("plant.x_h") - ec["x_h"],
                    gs.column("plant.y_h") - ec["y_h"]).max() > 1e-4


if __name__ == "__main__":
    from orchestrator.cosim.fmi import exit_process
    run_ecos(sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4])
    exit_process(0)  # results are saved; skip the interpreter teardown (see exit_process)
