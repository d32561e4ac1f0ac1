"""SIGINT / SIGTERM during a run: finished steps are saved, nothing is half-written,
the exit code says interrupted (130)."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_during_run_saves_finished_steps(fmu_dir, tmp_path, sig):
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text('{"earlier": true}')  # replaced only by a complete result
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", "lemniscate", "--no-plot",
                             "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    # wait until the stepping loop is about to start (the CLI says so on stderr), then let it
    # run for a while: the whole 40 s run takes seconds, so the signal lands mid-run
    first = proc.stderr.readline()
    while first and not first.startswith("simulating"):
        first = proc.stderr.readline()
    assert first.startswith("simulating lemniscate-lpc")
    time.sleep(1.0)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["completed"] is False and m["reason"] == "interrupted"
    assert 0.0 < m["t_end"] < 40.0
    lines = (out / "timeseries.csv").read_text().splitlines()
    # every finished step is there, one row each, the last one at t_end
    assert len(lines) - 1 == round(m["t_end"] / 0.001)
    assert float(lines[-1].split(",")[0]) == pytest.approx(m["t_end"], abs=1e-12)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary directory left
