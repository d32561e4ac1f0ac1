"""SIGINT / SIGTERM during a run: finished steps are saved, nothing is half-written,
the exit code says interrupted (130)."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.usefixtures("terminal_signals")  # signals sent: as in a terminal


@pytest.mark.subprocess
@pytest.mark.parametrize("loop", ["c", "python"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_during_run_saves_finished_steps(fmu_dir, tmp_path, sig, loop):
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text('{"earlier": true}')  # replaced only by a complete result
    (out / ".agv-cosim").write_text('{"written_by": "agv-cosim", "entries": ["metrics.json"]}')
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", "lemniscate", "--no-plot",
                             "--stop", "400", "--loop", loop, "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # wait until the stepping loop is about to start (the CLI says so on stderr), then let it
    # run for a while: 400 s simulated take 9 s (C loop) to 16 s (Python loop) on the project
    # machine, so the signal lands mid-run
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
    assert 0.0 < m["t_end"] < 400.0
    lines = (out / "timeseries.csv").read_text().splitlines()
    # every finished step is there, one row each, the last one at t_end
    assert len(lines) - 1 == round(m["t_end"] / 0.001)
    assert float(lines[-1].split(",")[0]) == pytest.approx(m["t_end"], abs=1e-12)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary directory left


def _wait_for(predicate, timeout=120.0):
    t0 = time.monotonic()
    while not predicate():
        assert time.monotonic() - t0 < timeout, "timed out waiting"
        time.sleep(0.05)


@pytest.mark.subprocess
def test_signal_during_tune_keeps_the_finished_generations(fmu_dir, tmp_path):
    out = tmp_path / "tune"
    args = [sys.executable, "-m", "orchestrator", "tune", "pid", "--trajectory", "circle",
            "--population", "4", "--generations", "6", "--stop", "1", "--workers", "0",
            "--out", str(out), "--gains-out", "none"]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: (out / "checkpoint.json").exists())  # the first generation is saved
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "continue with --resume" in stderr and "Traceback" not in stderr
    # no half-written file (temporary names start with a dot; the marker is not one)
    assert not [p for p in out.iterdir() if p.name.startswith(".") and p.name != ".agv-cosim"]
    # --resume finishes the tuning from the checkpoint
    done = subprocess.run(args + ["--resume"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    history = (out / "history.csv").read_text().splitlines()
    assert len(history) == 1 + 7  # header + the initial population and 6 generations


@pytest.mark.subprocess
def test_signal_during_paper_keeps_the_finished_runs_apart(fmu_dir, tmp_path):
    out = tmp_path / "paper"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "paper", "--only", "circle",
                             "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    # the progress bar shows the first finished run, then the signal lands in a later one
    first = proc.stderr.read(1)
    while first and "1/" not in first:
        first += proc.stderr.read(1)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    # the finished runs' metrics are kept in paper.partial/; paper/ (the committed results,
    # here not there yet) is not written, and no temporary directory is left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper.partial"]
    summary = json.loads((tmp_path / "paper.partial" / "summary.json").read_text())
    assert 1 <= summary["finished_runs"] < summary["of"]
    assert len(summary["runs"]) == summary["finished_runs"]


def _signal_after(proc, text, sig=signal.SIGTERM):
    """Read the progress bar on ``proc``'s stderr until ``text`` shows, then send ``sig``."""
    seen = proc.stderr.read(1)
    while seen and text not in seen:
        seen += proc.stderr.read(1)
    proc.send_signal(sig)


@pytest.mark.subprocess
@pytest.mark.parametrize("study, args, first", [
    # ten coupling runs of the circle (pythonfmu set: 1-4 s each on the project machine): the
    # signal lands in the second or a later one
    ("coupling", ["--study", "coupling"], "1/10"),
    # two friction batches (LPC, then PID) of 3 samples in this process: the signal lands
    # after the LPC batch, in the PID's
    ("friction", ["--study", "friction", "--samples", "3", "--workers", "0"], "3/6"),
])
def test_signal_during_studies_keeps_the_finished_runs_apart(fmu_dir, tmp_path, study, args,
                                                             first):
    """Finding 7's class for ``studies``: what finished before the signal is kept in
    ``<out>.partial/``, ``<out>`` (here an earlier result) is left exactly as it was."""
    out = tmp_path / "studies"
    out.mkdir()
    (out / "STUDIES.md").write_text("earlier\n")  # an earlier result: must stay as it is
    (out / ".agv-cosim").write_text('{"written_by": "agv-cosim", "kind": "studies", '
                                    '"entries": ["STUDIES.md"]}')
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "studies", "--only", "circle",
                             *args, "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _signal_after(proc, first)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    lines = [line for line in stderr.splitlines() if "studies.partial/" in line]
    assert len(lines) == 1 and "is unchanged" in lines[0], stderr  # said on one line
    # the earlier result is untouched, the pieces are beside it, no temporary entry is left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["studies", "studies.partial"]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    kept = json.loads((tmp_path / "studies.partial" / "rows.json").read_text())
    rows = kept["rows"][study]
    total = 10 if study == "coupling" else 6
    assert kept["of"] == total and kept["finished_runs"] == len(rows)
    # at least the pieces the progress bar had shown as finished, not all of them
    assert (1 <= len(rows) < total) if study == "coupling" else len(rows) == 3
    assert all(r["trajectory"] == "circle" for r in rows)
    if study == "friction":  # the finished batch is the LPC's, every sample with its metrics
        assert [r["controller"] for r in rows] == ["lpc"] * 3
        assert [r["sample"] for r in rows] == [0, 1, 2]
        assert all(r["guidance_MAE_cm"] > 0 for r in rows)
    else:
        assert all(r["coupling"] == "gs" and r["MAE_cm"] > 0 for r in rows)
    marker = json.loads((tmp_path / "studies.partial" / ".agv-cosim").read_text())
    assert marker["kind"] == "studies-partial"


INTERRUPT_C_ONLY = """
import math, sys
from orchestrator.cosim.master import simulate
from orchestrator.cosim.system import Component, System
fmu = sys.argv[1]
# no connections: both inputs held at 0 (an input nothing feeds is refused)
s = System(components={"pi": Component("pi", fmu, {"v_ref": 0.0, "v": 0.0})}, connections=[],
           loop_breakers=(),
           step=1e-3, stop=1e6, monitor=("none", "none", math.inf), label="c-only")
def progress(done, total):  # done = 0: every FMU initialised, the loop about to start
    if done == 0:
        print("start", flush=True)
r = simulate(s, record=False, progress=progress)
print(r.reason, r.t_end, flush=True)
"""


@pytest.mark.subprocess
@pytest.mark.parametrize("loop", ["c", "python"])
def test_signal_reaches_a_loop_of_c_fmus_only(fmu_dir, loop):
    # No FMU runs Python code, so the signal handler runs only when the loop itself returns
    # to Python: the kernel does so every KERNEL_STEPS (1024) steps, i.e. every few ms here.
    # 1e9 steps would take about an hour; the interrupt must end it within seconds.
    script = INTERRUPT_C_ONLY.replace("simulate(s, record=False, progress=progress)",
                                      f"simulate(s, record=False, progress=progress, loop={loop!r})")
    proc = subprocess.Popen([sys.executable, "-c", script, str(fmu_dir / "PiSpeedControllerC.fmu")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "start"
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=20)
    finally:
        proc.kill()  # never leave an hour-long run behind when the check fails
        proc.wait()
    reason, t_end = stdout.split()
    assert reason == "interrupted", stderr
    assert 0.0 < float(t_end) < 1e6


def test_only_distributeds_interrupted_sync_record_is_dropped():
    """The paper test above met it under load: distributed.utils.sync's cancel callback reads
    an unbound ``future`` when the call is broken into, and tornado logs the NameError with a
    traceback. The filter drops that record and no other (another NameError, another
    function of that file)."""
    import logging
    import os

    from orchestrator.tuning.evaluators import _InterruptedSyncNoise

    def record(function, filename):
        code = compile(f"def {function}():\n    return future\n", filename, "exec")
        namespace = {}
        exec(code, namespace)
        try:
            namespace[function]()
        except NameError as exc:
            return logging.LogRecord("tornado.application", logging.ERROR, filename, 1,
                                     "Exception in callback", None, (NameError, exc, exc.__traceback__))

    utils = os.path.join("site-packages", "distributed", "utils.py")
    f = _InterruptedSyncNoise()
    assert not f.filter(record("cancel", utils))
    assert f.filter(record("cancel", os.path.join("site-packages", "mine", "utils.py")))
    assert f.filter(record("gather", utils))
    assert f.filter(logging.LogRecord("tornado.application", logging.ERROR, "x", 1, "plain", None, None))
