"""Faults inside FMUs: the master stops cleanly, names the fault, saves every finished step,
frees the instances and leaves no temporary directory (issue 7)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier

ROOT = Path(__file__).resolve().parents[2]
FAULT_SRC = Path(__file__).resolve().parent / "fault_fmu" / "fault_pi_controller.py"


@pytest.fixture(scope="session")
def fault_fmu(fmu_dir, tmp_path_factory):
    """FaultPiController.fmu built from tests/robustness/fault_fmu in a subprocess."""
    out = tmp_path_factory.mktemp("fault_fmu")
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(FAULT_SRC), "-d", str(out),
                    "--no-external-tool"], check=True, capture_output=True, cwd=out)
    return out / "FaultPiController.fmu"


@pytest.fixture(scope="session")
def error_fmu(fmu_dir, tmp_path_factory):
    """The native PiSpeedControllerC compiled with AGV_FAULT_ERROR_AT=0.5: fmi2Error from
    t = 0.5 s. (pythonfmu cannot return fmi2Error: a Python exception becomes fmi2Fatal.)"""
    from orchestrator.building import build_c
    out = tmp_path_factory.mktemp("error_fmu")
    return build_c.build_one("PiSpeedControllerC.fmu", out, build_c.compiler(), fmu_dir,
                             defines=("AGV_FAULT_ERROR_AT=0.5",))


@pytest.mark.parametrize("loop", ["c", "python"])
def test_fmu_returning_fmi2error_stops_the_run_and_is_freed(error_fmu, tmp_path, loop):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator", "run", "circle", "--stop", "2", "--no-plot",
         "--replace", f"pi_right={error_fmu}", "--out", str(out), "--loop", loop],
        cwd=ROOT, capture_output=True, text=True, timeout=120, env=dict(os.environ, TMPDIR=str(tmp)))
    assert proc.returncode == 1, proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["reason"] == "fault" and m["completed"] is False
    assert m["message"] == ("pi_right: fmi2DoStep returned fmi2Error at t = 0.5 s: "
                            "injected fmi2Error at t = 0.5 s")
    assert len(rows(out)[1]) == 500
    assert list(tmp.iterdir()) == []


def run_with_fault(fault_fmu, tmp_path, mode, t_fault=0.5, extra=(), loop="auto"):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    env = dict(os.environ, TMPDIR=str(tmp))
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator", "run", "circle", "--stop", "2", "--no-plot",
         "--replace", f"pi_left={fault_fmu}", "--set", f"pi_left.fault_mode={mode}",
         "--set", f"pi_left.fault_time={t_fault}", "--out", str(out), "--loop", loop, *extra],
        cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
    return proc, out, tmp


def rows(out):
    lines = (out / "timeseries.csv").read_text().splitlines()
    return lines[0].split(","), [ln.split(",") for ln in lines[1:]]


@pytest.mark.parametrize("mode,status,log", [
    (1, "fmi2Discard", "injected discard"),
    (2, "fmi2Fatal", "injected fault at t = 0.500 s"),
])
@pytest.mark.parametrize("loop", ["c", "python"])
def test_fmu_status_fault_stops_the_run_and_saves_steps_before_it(fault_fmu, tmp_path, mode, status,
                                                                 log, loop):
    proc, out, tmp = run_with_fault(fault_fmu, tmp_path, mode, loop=loop)
    assert proc.returncode == 1, proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["completed"] is False and m["reason"] == "fault"
    # the message names component, FMI function, simulated time, status and the FMU's log
    assert m["message"].startswith(f"pi_left: fmi2DoStep returned {status} at t = 0.5 s")
    assert log in m["message"]
    assert m["t_end"] == pytest.approx(0.5, abs=1e-12)
    header, data = rows(out)
    # every step before the fault: t = 0.001 .. 0.500, one row each
    assert len(data) == 500 and float(data[-1][0]) == pytest.approx(0.5, abs=1e-12)
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout
    assert list(tmp.iterdir()) == []  # every FMU extraction directory removed


@pytest.mark.parametrize("mode,t_end,tail", [
    # NaN passes through the plant (cos(nan) is nan): the step completes and is recorded
    (3, 0.301, ""),
    # 1e300 makes the plant raise in the same step (Gauss-Seidel): stopped before recording it,
    # still classified as divergence, with the plant's fault appended
    (5, 0.300, "then plant: fmi2DoStep returned fmi2Fatal"),
])
@pytest.mark.parametrize("loop", ["c", "python"])
def test_non_finite_or_exploding_output_stops_with_diverged(fault_fmu, tmp_path, mode, t_end, tail,
                                                            loop):
    proc, out, tmp = run_with_fault(fault_fmu, tmp_path, mode, t_fault=0.3, loop=loop)
    assert proc.returncode == 1, proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["reason"] == "diverged" and m["completed"] is False
    # stopped in the step from 0.300 s, not at the stop time
    assert m["t_end"] == pytest.approx(t_end, abs=1e-12)
    assert m["message"].startswith("pi_left.M")
    assert "at t = 0.301 s" in m["message"] and tail in m["message"]
    header, data = rows(out)
    assert len(data) == round(t_end / 1e-3)
    assert list(tmp.iterdir()) == []


def test_unstable_pi_gains_diverge_before_the_stop_time(fmu_dir, tmp_path):
    # Kp = 2000 puts the sampled yaw mode of the PI loop outside h < 2 tau (tau = 2 I R/(Kp L^2)
    # = 0.073 ms << h/2): the loop blows up and the run stops at the first non-finite/huge value
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator", "run", "circle", "--no-plot", "--out", str(out),
         "--set", "pi_left.Kp=2000", "--set", "pi_right.Kp=2000"],
        cwd=ROOT, capture_output=True, text=True, timeout=120)
    m = json.loads((out / "metrics.json").read_text())
    assert proc.returncode == 1
    assert m["reason"] in ("diverged", "track_lost")
    assert m["t_end"] < 5.0


@pytest.mark.parametrize("loop", ["c", "python"])
def test_fmu_sleeping_past_the_step_time_limit_is_a_fault(fault_fmu, tmp_path, loop):
    # the fault FMU sleeps 1.5 s in its step at t = 0.5 s; the limit is 0.4 s
    proc, out, tmp = run_with_fault(fault_fmu, tmp_path, 4, loop=loop, extra=(
        "--set", "pi_left.sleep_s=1.5", "--step-timeout", "0.4"))
    assert proc.returncode == 1, proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["reason"] == "fault" and m["completed"] is False
    assert m["message"] == ("pi_left: fmi2DoStep took longer than the step time limit of 0.4 s "
                            "at t = 0.5 s")
    # the watchdog interrupts the slow step inside the FMU's own code (the exception lands when
    # its sleep returns): that step is not completed, every step before it is recorded
    assert m["t_end"] == pytest.approx(0.5, abs=1e-12)
    assert len(rows(out)[1]) == 500
    assert list(tmp.iterdir()) == []


def test_step_timeout_must_be_positive(fault_fmu, tmp_path):
    proc, out, tmp = run_with_fault(fault_fmu, tmp_path, 0, extra=("--step-timeout", "0"))
    assert proc.returncode == 2
    assert "step timeout must be finite and > 0" in proc.stderr and not out.exists()
