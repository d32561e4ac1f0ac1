"""Shared fixtures: built FMUs (built once per session, in a subprocess, into a temporary
directory: AGV_COSIM_FMU_DIR, which the CLI subprocesses of the tests inherit) and FMU
instances that are always freed."""

import atexit
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from contextlib import contextmanager

if not os.environ.get("AGV_COSIM_FMU_DIR"):  # before orchestrator.paths is imported
    os.environ["AGV_COSIM_FMU_DIR"] = tempfile.mkdtemp(prefix="agv-test-fmus-")
    atexit.register(shutil.rmtree, os.environ["AGV_COSIM_FMU_DIR"], True)

import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from orchestrator.building import build
from orchestrator.cosim.fmi import FmuFile, extraction_for
from orchestrator.paths import FMU_DIR, ROOT

pytest_plugins = ["tiers"]  # the fast tier by default, --tier, --tier-times (tests/tiers.py)


@pytest.fixture(scope="session")
def fmu_dir():
    """The session's FMU directory (AGV_COSIM_FMU_DIR) with every FMU built and up to date."""
    build.ensure_built()
    return FMU_DIR


@contextmanager
def open_fmu(path, instance="test", parameters=None, start=0.0):
    """An initialised FMU2Slave of ``path``; yields (fmu, vr) and frees it afterwards."""
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    fmu = None
    try:
        tmp = extraction_for(FmuFile(path)).dir  # loaded once per process, never unloaded
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=tmp,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
        fmu.instantiate()
        fmu.setupExperiment(startTime=start)
        for name, value in (parameters or {}).items():
            if types[name] == "Integer":
                fmu.setInteger([vr[name]], [int(value)])
            else:
                fmu.setReal([vr[name]], [float(value)])
        try:
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        except Exception:
            # fmi2Fatal (pythonfmu: a Python exception): FMI 2.0 allows no further call, and
            # freeing would release pythonfmu's objects twice (see orchestrator.cosim.fmi.Slave.free)
            fmu = None
            raise
        yield fmu, vr
    finally:
        if fmu is not None:
            fmu.terminate()
            fmu.fmi2FreeInstance(fmu.component)


@pytest.fixture(params=["c", "python"])
def both_loops(request, monkeypatch):
    """Run a test once with the C stepping kernel and once with the Python loop (what
    ``simulate``'s default ``loop="auto"`` picks with and without a C compiler)."""
    from orchestrator.cosim import kernel
    if request.param == "python":
        monkeypatch.setattr(kernel, "load", lambda: None)
    else:
        assert kernel.load() is not None, kernel.unavailable()
    return request.param


@pytest.fixture
def fmu_instance():
    """Factory fixture: ``with fmu_instance(path, parameters=...) as (fmu, vr)``."""
    return open_fmu


def run_host_script(script, *args, timeout=300):
    """Run ``script`` (a test file's ``__main__``: another FMI host such as libcosim or
    Ecos) in a subprocess with this checkout and tests/ on PYTHONPATH (the script lives in a
    subfolder of tests/ and imports conftest); assert it succeeded. Hosts that load and
    unload FMU libraries themselves must not run inside the test process (see
    orchestrator.cosim.fmi.Extraction)."""
    import os
    import subprocess
    import sys
    from pathlib import Path
    here = Path(__file__).resolve().parent
    root = here.parent
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        filter(None, [str(root), str(here), os.environ.get("PYTHONPATH")])))
    proc = subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=env, cwd=root)
    assert proc.returncode == 0, proc.stderr[-2000:]


def error_line(stderr):
    """The one ``error:`` line of a failed command (progress lines may precede it), and
    no traceback."""
    assert "Traceback" not in stderr, stderr
    errors = [ln for ln in stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1, stderr
    return errors[0]


def cli(*args, timeout=180, env=None, cwd=ROOT):
    """``python -m orchestrator ARGS`` in a subprocess (this environment plus ``env``)."""
    return subprocess.run([sys.executable, "-m", "orchestrator", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ, **(env or {})))


def one_line(proc, code=2):
    """The one error line of a command that exited with ``code``."""
    assert proc.returncode == code, proc.stdout + proc.stderr
    return error_line(proc.stderr)


@pytest.fixture
def terminal_signals():
    """SIGINT raises KeyboardInterrupt and SIGTERM, SIGHUP are at their defaults, in this
    process and so in every process it starts, as in a terminal: for the tests that send
    signals, whatever disposition the suite was started with (a background job or nohup
    starts it with SIGINT or SIGHUP ignored, which children inherit and which the project
    rightly leaves alone; orchestrator.signals). Restored afterwards."""
    wanted = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL,
              signal.SIGHUP: signal.SIG_DFL}
    old = {sig: signal.signal(sig, handler) for sig, handler in wanted.items()}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
