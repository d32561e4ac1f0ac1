"""The API behaves like the CLI (issue 20, findings 6, 8, 9, 14): every keyword is
type-checked and a wrong one is a one-sentence ConfigError; interrupts are never swallowed;
timeouts act in the calling thread; a Run's data is read-only; unbounded inputs are one-line
errors (exit 2) on the command line."""

import json
import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest
from conftest import error_line

from orchestrator import ConfigError, simulate
from orchestrator.paths import ROOT

NATIVE = {"fmus": "native", "stop": 0.2}


@pytest.mark.parametrize("options, words", [
    ({"parameters": {"tracker.K": "abc"}}, "parameters['tracker.K'] must be a number"),
    ({"parameters": {"tracker.K": "1.5"}}, "parameters['tracker.K'] must be a number"),
    ({"parameters": {"tracker.K": None}}, "parameters['tracker.K'] must be a number"),
    ({"parameters": {"tracker.K": [1.0]}}, "parameters['tracker.K'] must be a number"),
    ({"parameters": {"tracker.K": True}}, "parameters['tracker.K'] must be a number"),
    ({"parameters": ["tracker.K=1"]}, "parameters must be a mapping"),
    ({"parameters": {3: 1.0}}, "parameters: keys must be strings"),
    ({"replace": {"pi_left": 5}}, "replace['pi_left'] must be a path"),
    ({"replace": "x.fmu"}, "replace must be a mapping"),
    ({"every": {"planner": 2.5}}, "every['planner'] must be an integer"),
    ({"scenario": 5}, "scenario must be a path"),
    ({"system": 3}, "system must be a path"),
    ({"gains": ["tuned"]}, "gains must be a path"),
    ({"stop": "5"}, "stop must be a number"),
    ({"step": [1e-3]}, "step must be a number"),
    ({"e_max": "inf"}, "e_max must be a number"),
    ({"step_timeout": "1"}, "step_timeout must be a number"),
    ({"controller": 1}, "controller must be a string"),
    ({"coupling": None, "start": 2}, "start must be a string"),
    ({"loop": "fast"}, "loop must be 'auto', 'c' or 'python'"),
    ({"progress": 1}, "progress must be a callable"),
    ({"build": "yes"}, "build must be True or False"),
    ({"stops": 5}, "unknown keyword 'stops'"),
])
def test_a_keyword_of_the_wrong_type_is_a_config_error(fmu_dir, options, words):
    """Finding 14 (API) and its class: one sentence naming the keyword, before anything runs
    (``scenario=5`` no longer opens file descriptor 5, ``"1.5"`` is no longer converted)."""
    with pytest.raises(ConfigError) as exc:
        simulate("circle", **{**NATIVE, **options})
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_numbers_of_numpy_and_python_types_are_accepted(fmu_dir):
    """No false alarm: ints, floats and numpy scalars are numbers."""
    a = simulate("circle", fmus="native", stop=np.float64(0.2),
                 parameters={"tracker.K": np.float32(1.0)})
    b = simulate("circle", fmus="native", stop=0.2, parameters={"tracker.K": 1})
    assert a.metrics == b.metrics


@pytest.mark.subprocess
@pytest.mark.parametrize("argv, words", [
    (["--stop", "1e308"], "too many (at most 1e9)"),
    (["--stop", "1e9", "--step", "1e-300"], "too many (at most 1e9)"),
])
def test_an_unbounded_run_length_is_a_one_line_error(fmu_dir, tmp_path, argv, words):
    """Finding 14 (CLI): ``--stop 1e308`` raised OverflowError; now exit 2, one line."""
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "run", "circle", "--fmus",
                           "native", "--no-plot", *argv, "--out", str(tmp_path / "o")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert words in error_line(proc.stderr)


@pytest.mark.subprocess
def test_a_manifest_of_the_wrong_type_is_repaired_by_the_next_command(fmu_dir, tmp_path):
    """Finding 14 (manifest): a checksum table of the wrong type broke every run and build
    with a traceback; now its FMUs count as stale and are rebuilt, and the run completes."""
    d = tmp_path / "fmus"
    shutil.copytree(fmu_dir, d, ignore=shutil.ignore_patterns(".lock"))
    m = json.loads((d / "manifest.json").read_text())
    m["sha256"] = ["not", "a", "table"]
    (d / "manifest.json").write_text(json.dumps(m))
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "run", "circle", "--fmus",
                           "native", "--stop", "0.2", "--no-plot", "--out", str(tmp_path / "o")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, AGV_COSIM_FMU_DIR=str(d)))
    assert proc.returncode == 0, proc.stderr
    assert isinstance(json.loads((d / "manifest.json").read_text())["sha256"], dict)


# ------------------------------------------------------------------ finding 9: read-only data

def test_run_data_cannot_be_changed_behind_save(fmu_dir, tmp_path):
    """Finding 9: ``run["col"]`` was a writable view of the recording (changing it changed
    what save wrote, not the metrics). Every array a Run hands out is read-only, and the
    DataFrame is a copy."""
    run = simulate("circle", **NATIVE)
    e = run["tracker.e"]
    first = float(e[0])
    for name in run.columns:
        with pytest.raises(ValueError, match="read-only"):
            run[name][0] = 99.0
    with pytest.raises(ValueError, match="read-only"):
        run.result.data[0, 1] = 99.0
    frame = run.frame()
    frame.iloc[0, 0] = 99.0  # the copy may change
    assert float(run["tracker.e"][0]) == first
    out = run.save(tmp_path / "o", plot=False)
    header, row = (out / "timeseries.csv").read_text().splitlines()[:2]
    col = header.split(",").index("tracker.e")
    assert float(row.split(",")[col]) == pytest.approx(first, rel=1e-9)  # %.10g in the CSV


# ------------------------------------------------------------------ finding 8: interrupts

@pytest.mark.usefixtures("terminal_signals")
def test_a_signal_while_the_instances_are_freed_is_not_swallowed(fmu_dir, monkeypatch):
    """Finding 8: a Ctrl-C that lands while simulate frees its instances raised nothing and
    the API returned "finished"; now it raises KeyboardInterrupt once the instances are
    freed (nothing is left half-done)."""
    from orchestrator.cosim import fmi
    real, freed = fmi.Slave.free, []

    def free(self):
        if not freed:
            os.kill(os.getpid(), signal.SIGINT)
        freed.append(self.name)
        return real(self)
    monkeypatch.setattr(fmi.Slave, "free", free)
    with pytest.raises(KeyboardInterrupt):
        simulate("circle", **NATIVE)
    assert len(set(freed)) == 6  # every instance of the six Figure 2 components was freed first


THREAD = """
import sys, threading, time
from orchestrator import simulate
out = {}
def work():
    out["run"] = simulate("circle", stop=5, step_timeout=0.2,
                          parameters={"plant.dt_max": 1e-8})
t = threading.Thread(target=work)
t.start()
try:
    while t.is_alive():
        time.sleep(0.01)
except BaseException as exc:
    print("main thread got", type(exc).__name__, flush=True)
    sys.exit(3)
t.join()
print(out["run"].reason, out["run"].message.split(":")[0], flush=True)
"""


@pytest.mark.subprocess
def test_step_timeout_acts_in_the_calling_thread(fmu_dir):
    """Finding 6: ``step_timeout`` from a worker thread raised CallTimeout in the main
    thread; now the worker's run stops with the timeout fault, and the main thread is left
    alone."""
    proc = subprocess.run([sys.executable, "-c", THREAD], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]
    assert proc.stdout.split() == ["fault", "plant"]
