"""The FMU set (`--fmus python|native`, `fmus = "native"` in a scenario, `fmus=` in the API)
swaps every block of the built-in system for its native twin: the same run, bit for bit,
through every entry point that configures a system."""

import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from conftest import error_line

import orchestrator
from orchestrator.config import make_system
from orchestrator.cosim.system import NATIVE_TWINS
from orchestrator.paths import ROOT


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "orchestrator", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("controller", ["lpc", "pid"])
def test_native_set_is_the_same_run_bit_for_bit(fmu_dir, controller):
    a = orchestrator.simulate("ellipse", controller=controller, stop=8.0)
    b = orchestrator.simulate("ellipse", controller=controller, stop=8.0, fmus="native")
    assert [c.fmu.rsplit("/", 1)[1] for c in b.system.components.values()] == \
        [NATIVE_TWINS[c.fmu.rsplit("/", 1)[1]] for c in a.system.components.values()]
    assert a.columns == b.columns and np.array_equal(a.result.data, b.result.data)
    assert a.metrics == b.metrics and b.system.label == f"ellipse-{controller}-native"


@pytest.mark.subprocess
def test_cli_and_scenario_select_the_native_set(fmu_dir, tmp_path):
    proc = cli("run", "lemniscate", "--fmus", "native", "--stop", "2", "--no-plot",
               "--out", str(tmp_path / "cli"))
    assert proc.returncode == 0, proc.stderr
    m = json.loads((tmp_path / "cli" / "metrics.json").read_text())
    assert m["settings"]["fmus"] == "native"
    assert {f["path"].rsplit("/", 1)[1] for f in m["fmus"].values()} <= set(NATIVE_TWINS.values())
    scenario = tmp_path / "s.toml"
    scenario.write_text('trajectory = "lemniscate"\nstop = 2.0\nfmus = "native"\n')
    proc = cli("run", "--scenario", str(scenario), "--no-plot", "--out", str(tmp_path / "scen"))
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "scen" / "metrics.json").read_text())
    assert s["MAE"] == m["MAE"] and s["fmus"] == m["fmus"]  # the same files, the same run
    # fmus is the set only: a table of files is refused with the name of the table for them
    scenario.write_text('trajectory = "lemniscate"\n[fmus]\npi_left = "x.fmu"\n')
    line = error_line(cli("run", "--scenario", str(scenario)).stderr)
    assert "fmus is the FMU set" in line and "[replace]" in line
    scenario.write_text('trajectory = "lemniscate"\nfmus = 3\n')
    assert "fmus must be a string" in error_line(cli("run", "--scenario", str(scenario)).stderr)
    assert "invalid choice: 'rust'" in error_line(cli("run", "circle", "--fmus", "rust").stderr)


@pytest.mark.subprocess
def test_export_ssp_and_tune_take_the_native_set(fmu_dir, tmp_path):
    proc = cli("export-ssp", "circle", "--fmus", "native", "--out", str(tmp_path / "ssp"))
    assert proc.returncode == 0, proc.stderr
    with zipfile.ZipFile(tmp_path / "ssp" / "circle-lpc-native.ssp") as z:
        fmus = {n.split("/")[1] for n in z.namelist() if n.endswith(".fmu")}
    assert fmus == {"TrajectoryPlannerC.fmu", "LpcTrackerC.fmu", "InverseKinematicsC.fmu",
                    "PiSpeedControllerC.fmu", "AgvPlantC.fmu"}
    proc = cli("tune", "pid", "--trajectory", "circle", "--fmus", "native", "--population", "2",
               "--generations", "0", "--stop", "0.5", "--workers", "0", "--out", str(tmp_path / "t"))
    assert proc.returncode == 0, proc.stderr
    problem = json.loads((tmp_path / "t" / "checkpoint.json").read_text())["problem"]
    assert problem["fmus"]["plant"][0] == "AgvPlantC.fmu"


def test_a_system_keeps_its_own_files(fmu_dir, tmp_path):
    with pytest.raises(orchestrator.ConfigError, match="give either a system"):
        make_system(system=str(tmp_path), fmus="native")


def test_a_scenario_mixes_the_native_set_with_replaced_files(fmu_dir, tmp_path):
    """fmus = "native" and a [replace] table together: the native set with the pythonfmu PI
    on the left wheel (paths relative to the scenario file), the same run as the same mix
    made from keywords; the mix is bitwise the all-Python run (the twins are bitwise equal)."""
    scenario = tmp_path / "mixed.toml"
    scenario.write_text('trajectory = "circle"\nstop = 2.0\nfmus = "native"\n[replace]\n'
                        'pi_left = "PiSpeedController.fmu"\n')
    import shutil
    shutil.copy(fmu_dir / "PiSpeedController.fmu", tmp_path)
    mixed = orchestrator.simulate(scenario=str(scenario))
    files = {n: c.fmu.rsplit("/", 1)[1] for n, c in mixed.system.components.items()}
    assert files["pi_left"] == "PiSpeedController.fmu"
    assert files["pi_right"] == "PiSpeedControllerC.fmu" and files["plant"] == "AgvPlantC.fmu"
    keywords = orchestrator.simulate("circle", stop=2.0, fmus="native",
                                     replace={"pi_left": str(tmp_path / "PiSpeedController.fmu")})
    python = orchestrator.simulate("circle", stop=2.0)
    assert np.array_equal(mixed.result.data, keywords.result.data)
    assert np.array_equal(mixed.result.data, python.result.data)
