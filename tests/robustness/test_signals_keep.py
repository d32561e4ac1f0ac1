"""Signals (issue 20, findings 15 and 7): SIGHUP (the terminal closed) stops a command as
SIGTERM does, and a command keeps every finished piece when interrupted at any moment, the
report writing of ``paper`` included."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from orchestrator.paths import ROOT
from orchestrator.signals import STOP_SIGNALS, deferred_signals

pytestmark = pytest.mark.usefixtures("terminal_signals")  # signals sent: as in a terminal


@pytest.mark.subprocess
def test_sighup_during_a_run_saves_the_finished_steps(fmu_dir, tmp_path):
    """Finding 15: SIGHUP ended a run with exit 129 and nothing saved; now it is a stop
    request like SIGTERM: the steps so far are saved, exit 130."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", "lemniscate", "--no-plot",
                             "--stop", "400", "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    while line and not line.startswith("simulating"):
        line = proc.stderr.readline()
    time.sleep(1.0)  # 400 s simulated take 9 s or more: the signal lands mid-run
    proc.send_signal(signal.SIGHUP)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["reason"] == "interrupted" and 0.0 < m["t_end"] < 400.0
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert len(rows) - 1 == round(m["t_end"] / 0.001)


@pytest.mark.parametrize("sig", STOP_SIGNALS)
def test_every_stop_signal_is_deferred(sig):
    """The class: SIGINT, SIGTERM and SIGHUP each set the stop flag inside a deferred block
    (where a Python handler is installed, as the CLI installs one for each)."""
    previous = signal.signal(sig, lambda *a: None)
    try:
        with deferred_signals() as stop:
            os.kill(os.getpid(), sig)
            time.sleep(0.05)
            assert stop[0] is True
    finally:
        signal.signal(sig, previous)


@pytest.mark.slow
@pytest.mark.parametrize("signals", [1, 2])
def test_paper_interrupted_while_writing_its_report_keeps_what_finished(fmu_dir, tmp_path,
                                                                        monkeypatch, signals):
    """Finding 7: a Ctrl-C while ``paper`` wrote its figures kept nothing (all finished runs
    lost). Now one signal waits until the report is complete (then exit as interrupted); a
    second one interrupts the writing and the finished runs are kept in <out>.partial/."""
    from orchestrator.reports.paper import figures as paper_figures
    from orchestrator.reports.paper.run import run_paper
    real = paper_figures.write_figures

    def interrupted(*a, **k):
        for _ in range(signals):
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C in the middle of the figures
            time.sleep(0.05)
        return real(*a, **k)
    monkeypatch.setattr(paper_figures, "write_figures", interrupted)
    out = tmp_path / "paper"
    with pytest.raises(KeyboardInterrupt):
        run_paper(curves=["circle"], out=out, progress=False, workers=0, fmus="native")
    if signals == 1:
        assert sorted(p.name for p in tmp_path.iterdir()) == ["paper"]
        assert (out / "REPORT.md").is_file() and (out / "summary.json").is_file()
    else:
        assert sorted(p.name for p in tmp_path.iterdir()) == ["paper.partial"]
        s = json.loads((tmp_path / "paper.partial" / "summary.json").read_text())
        assert s["finished_runs"] == s["of"] == len(s["runs"]) > 0


@pytest.mark.subprocess
def test_the_signal_tests_pass_when_the_suite_starts_with_sigint_ignored(fmu_dir):
    """A background job or nohup starts the suite with SIGINT (SIGHUP) ignored, which every
    child inherits; the tests that send signals set the disposition they need themselves
    (conftest.terminal_signals), so they pass there too: one that signals a child process,
    one that signals this process."""
    def ignore():
        for sig in (signal.SIGINT, signal.SIGHUP):
            signal.signal(sig, signal.SIG_IGN)

    tests = ["tests/robustness/test_signals_keep.py::test_sighup_during_a_run_saves_the_finished_steps",
             "tests/commands/test_api_contract.py::test_a_signal_while_the_instances_are_freed_is_not_swallowed"]
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *tests],
                          cwd=ROOT, preexec_fn=ignore, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:]
    assert "2 passed" in done.stdout
