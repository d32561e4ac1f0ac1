"""The native system exported as SSP runs in libcosim and Ecos (each in a subprocess, as in
test_libcosim.py and test_ecos.py) and agrees with this master in Jacobi coupling as the
Python system does: within 1e-9 m in drive-unit position over 40 s (the bound of issue #4;
the remaining differences are the times those masters pass to fmi2DoStep)."""

from pathlib import Path

import numpy as np
import pytest
import test_ecos
import test_libcosim
from conftest import run_host_script

from orchestrator.building import build_c
from orchestrator.cli import main
from orchestrator.cosim.master import simulate
from orchestrator.ssp.read import read_system

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier

STEPS = 40_000


@pytest.fixture(scope="module")
def native_ssp(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("native-ssp") / "lemniscate"
    replace = []
    for comp, name in (("planner", "TrajectoryPlanner.fmu"), ("tracker", "LpcTracker.fmu"),
                       ("ik", "InverseKinematics.fmu"), ("pi_left", "PiSpeedController.fmu"),
                       ("pi_right", "PiSpeedController.fmu"), ("plant", "AgvPlant.fmu")):
        replace += ["--replace", f"{comp}={fmu_dir / build_c.NATIVE_TWINS[name]}"]
    assert main(["export-ssp", "lemniscate", "--out", str(out), *replace]) == 0
    system = read_system(out)
    assert all(Path(c.fmu).stem.endswith("C") for c in system.components.values())
    system.coupling = "jacobi"
    ssp = next(out.glob("*.ssp"))  # named after the system's label (it names the FMUs swapped in)
    return ssp, simulate(system)


def _check(jacobi, x, y):
    assert jacobi.completed and len(jacobi.data) == len(x) == STEPS
    d = np.hypot(jacobi.column("plant.x_h") - x, jacobi.column("plant.y_h") - y)
    assert d.max() <= 1e-9, f"max position difference {d.max():.3g} m"
    assert x.max() - x.min() > 4.0  # it went round the lemniscate


@pytest.mark.slow
def test_libcosim_runs_the_native_system(native_ssp, tmp_path):
    ssp, jacobi = native_ssp
    npz = tmp_path / "libcosim.npz"
    run_host_script(Path(test_libcosim.__file__), ssp, STEPS, npz)
    lc = dict(np.load(npz))
    _check(jacobi, lc["x_h"], lc["y_h"])


@pytest.mark.slow
def test_ecos_runs_the_native_system(native_ssp, tmp_path):
    ssp, jacobi = native_ssp
    npz = tmp_path / "ecos.npz"
    # Ecos applies the parameter set only when named: the .ssv files carry the label
    run_host_script(Path(test_ecos.__file__), ssp, STEPS, ssp.stem, npz, timeout=600)
    ec = dict(np.load(npz))
    _check(jacobi, ec["x_h"], ec["y_h"])
