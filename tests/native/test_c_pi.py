"""PiSpeedControllerC.fmu: the PI wheel-speed controller in C is a drop-in replacement
for the Python PiSpeedController.fmu (same interface, same numbers)."""

import math
import os
import random
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile

import numpy as np
import pytest
from conftest import error_line
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from orchestrator.building import build_c
from orchestrator.cli import main
from orchestrator.cosim.fmi import FmuFile, extraction_for
from orchestrator.cosim.master import simulate
from orchestrator.cosim.figure2 import figure2_system

C_FMU = "PiSpeedControllerC.fmu"
PY_FMU = "PiSpeedController.fmu"


@pytest.fixture(scope="module")
def c_fmu(fmu_dir):
    return fmu_dir / C_FMU


def test_c_fmu_passes_fmpy_validation(c_fmu):
    assert validate_fmu(str(c_fmu)) == []


def test_c_fmu_has_the_python_fmus_interface(fmu_dir, c_fmu):
    """Same names, value references, causality, variability, types and start values,
    so an importer (or the SSD) can swap one for the other without remapping."""
    def interface(path):
        md = read_model_description(str(path), validate=False)
        return [(v.name, v.valueReference, v.causality, v.variability, v.type, v.initial,
                 float(v.start)) for v in md.modelVariables]
    py, c = interface(fmu_dir / PY_FMU), interface(c_fmu)
    assert c == py
    md_c = read_model_description(str(c_fmu))
    md_py = read_model_description(str(fmu_dir / PY_FMU), validate=False)
    assert md_c.coSimulation.modelIdentifier == "PiSpeedControllerC"
    assert not md_c.coSimulation.needsExecutionTool
    # RFC 4122 GUIDs: pythonfmu's time-based (version 1), the native one name-based on its
    # interface (version 5, see orchestrator.building.model_description), and different
    uuid = r"[0-9a-f]{8}-[0-9a-f]{4}-%s[0-9a-f]{3}-[0-9a-f]{4}-[0-9a-f]{12}"
    assert re.fullmatch(uuid % "5", md_c.guid) and re.fullmatch(uuid % "1", md_py.guid)
    assert md_c.guid != md_py.guid


class _Instance:
    def __init__(self, path, parameters, guid=None):
        md = read_model_description(str(path), validate=False)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        # loaded once per process and never unloaded (Python FMUs must not be dlclose'd)
        unzipped = extraction_for(FmuFile(path)).dir
        self.fmu = FMU2Slave(guid=guid or md.guid, unzipDirectory=unzipped,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName="pi")
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.setReal([self.vr[k] for k in parameters], list(parameters.values()))
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, t, h, v_ref, v):
        self.fmu.setReal([self.vr["v_ref"], self.vr["v"]], [v_ref, v])
        self.fmu.doStep(t, h)
        return self.fmu.getReal([self.vr["M"]])[0]

    def close(self):
        self.fmu.terminate()
        self.fmu.fmi2FreeInstance(self.fmu.component)


@pytest.mark.parametrize("M_max", [math.inf, 30.0])
def test_c_and_python_pi_give_identical_torques_step_by_step(fmu_dir, c_fmu, M_max):
    """Random speeds and varying step sizes, with and without the torque limit
    (conditional integration must hold the integrator exactly as the Python law does).
    Tolerance 0: the C code performs the same IEEE double operations in the same order
    and is compiled without FMA contraction, so every torque is bit-identical."""
    rng = random.Random(4)
    params = {"Kp": 80.0, "Ki": 900.0, "M_max": M_max}
    py, c = _Instance(fmu_dir / PY_FMU, params), _Instance(c_fmu, params)
    try:
        t, saturated = 0.0, 0
        for n in range(3000):
            h = rng.choice([1e-3, 5e-4, 2e-3])
            v_ref, v = rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)
            m_py, m_c = py.step(t, h, v_ref, v), c.step(t, h, v_ref, v)
            assert m_c == m_py, f"step {n}: C {m_c!r} != Python {m_py!r}"
            saturated += abs(m_py) == M_max
            t += h
        if math.isfinite(M_max):
            assert saturated > 100  # the limit and anti-windup branch were exercised
    finally:
        py.close()
        c.close()


@pytest.mark.parametrize("Kp", [2.0, -2.0])
def test_c_and_python_pi_agree_at_the_limits(fmu_dir, c_fmu, Kp):
    """The saturation branches at their edges, where random doubles never land: speeds and
    steps from a grid of binary fractions with Kp = +-2, Ki = 4, M_max = 1 make every sum
    exact, so M lands exactly on +-M_max (inside the limit: the integrator runs), and the
    error takes values between 0 and 1 while saturated. With Kp, Ki >= 0 and the integrator
    starting at 0, a saturation whose error points out of it never occurs (the integrator
    stays within M_max/Ki of 0 the other way); a negative Kp (allowed: only finiteness is
    required) reaches it, and the integrator must run there. Tolerance 0, as above; the
    integrator's state shows in later torques."""
    rng = random.Random(11)
    grid = (-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0)
    params = {"Kp": Kp, "Ki": 4.0, "M_max": 1.0}
    py, c = _Instance(fmu_dir / PY_FMU, params), _Instance(c_fmu, params)
    try:
        t, at_limit, inside = 0.0, 0, 0
        for n in range(3000):
            h, v_ref, v = rng.choice((0.25, 0.5)), rng.choice(grid), rng.choice(grid)
            m_py, m_c = py.step(t, h, v_ref, v), c.step(t, h, v_ref, v)
            assert m_c == m_py, f"step {n}: C {m_c!r} != Python {m_py!r}"
            at_limit += abs(m_py) == 1.0
            inside += abs(m_py) < 1.0
            t += h
        assert at_limit > 300 and inside > 300  # both sides of the limit, many times
    finally:
        py.close()
        c.close()


def test_c_fmu_refuses_a_wrong_guid(c_fmu):
    with pytest.raises(Exception):
        _Instance(c_fmu, {"Kp": 1.0}, guid="00000000-0000-1000-8000-000000000000")


@pytest.mark.parametrize("setting, message", [
    ("M_max=0", "M_max must be > 0 N.m (1.7976931348623157e+308 or inf = no limit), got 0"),
    ("Kp=nan", "pi_left.Kp must be a finite number, got nan"),
])
def test_bad_parameters_of_the_c_pi_are_one_line_errors(fmu_dir, c_fmu, tmp_path, capsys, setting,
                                                        message):
    """M_max = 0 passes the master's type checks and is refused by the C FMU itself in
    fmi2ExitInitializationMode, with its own message; nan is refused by the master."""
    code = main(["run", "lemniscate", "--stop", "0.01", "--no-plot", "--out", str(tmp_path / "r"),
                 "--replace", f"pi_left={c_fmu}", "--set", f"pi_left.{setting}"])
    err = error_line(capsys.readouterr().err)
    assert code == 2
    assert message in err, err
    assert not (tmp_path / "r").exists()


def test_build_recompiles_only_when_sources_change(fmu_dir):
    """ensure_built after a build has nothing to do; the manifest records the C hash."""
    assert build_c.stale(fmu_dir) == []
    assert build_c.ensure_built(fmu_dir) == []


@pytest.mark.slow
def test_swapping_in_the_c_pi_for_both_wheels_reproduces_the_lemniscate(fmu_dir, c_fmu):
    """40 s lemniscate, Python PIs vs C PIs swapped in with ``apply_replace`` (what
    ``--replace pi_left=... --replace pi_right=...`` does), compared in full double precision
    (the CSV keeps 10 digits, too few for 1e-9 m). Bound 1e-9 m (issue #4); in practice the
    runs are bit-identical, see the step test above."""
    py = simulate(figure2_system("lemniscate", fmu_dir=fmu_dir))
    system = figure2_system("lemniscate", fmu_dir=fmu_dir)
    system.components["pi_left"].fmu = str(c_fmu)
    system.components["pi_right"].fmu = str(c_fmu)
    c = simulate(system)
    assert py.completed and c.completed
    assert c.fmus["pi_left"][0] == c.fmus["pi_right"][0] == str(c_fmu)
    assert len(py.data) == len(c.data) == 40000
    d = np.hypot(py.column("plant.x_h") - c.column("plant.x_h"),
                 py.column("plant.y_h") - c.column("plant.y_h"))
    assert d.max() <= 1e-9
    # and the run did something: the drive unit travelled the lemniscate (it spans ~4.5 m in x)
    x = py.column("plant.x_h")
    assert x.max() - x.min() > 4.0


# --- a non-Python FMI host (sources/c/hosts/fmi2_host.c) loads both PI FMUs and the plant

def _libpython():
    """The shared libpython of the interpreter that built the FMUs, and its prefix."""
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    assert sysconfig.get_config_var("Py_ENABLE_SHARED"), "this CPython has no shared libpython"
    return os.path.join(libdir, soname), sys.base_prefix


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    exe = tmp_path_factory.mktemp("host") / "fmi2_host"
    src = build_c.C_SOURCES / "hosts" / "fmi2_host.c"
    subprocess.run([build_c.compiler(), "-std=c99", "-Wall", f"-I{build_c.fmi_headers()}", str(src),
                    "-o", str(exe), "-ldl"], check=True, capture_output=True, text=True)
    return exe


def _host_run(exe, fmu, steps, out_vr, values, python):
    md = read_model_description(str(fmu), validate=False)
    unzipped = tempfile.mkdtemp(prefix="agv-host-")
    try:
        extract(str(fmu), unzipped)
        env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin")}  # nothing else from this process
        if python:
            env["LD_PRELOAD"], env["PYTHONHOME"] = _libpython()
        proc = subprocess.run([str(exe), unzipped, md.coSimulation.modelIdentifier, md.guid, str(steps),
                               "0.001", str(out_vr)] + [f"{k}={v!r}" for k, v in values.items()],
                              capture_output=True, text=True, env=env, timeout=60)
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    return proc


@pytest.mark.subprocess
@pytest.mark.parametrize("fmu, python", [(C_FMU, False), (PY_FMU, True)])
def test_a_c_host_runs_the_pi_fmus(fmu_dir, c_host, fmu, python):
    """v_ref = 1, v = 0 for 1000 steps of 1 ms with the default gains: M = Kp*1 + Ki*(1 s)
    = 100 + 1000 = 1100 N.m (1e-9: 1000 additions of 0.001 round)."""
    proc = _host_run(c_host, fmu_dir / fmu, 1000, 5, {3: 1.0, 4: 0.0}, python)
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout) == pytest.approx(1100.0, abs=1e-9)


@pytest.mark.subprocess
def test_a_python_fmu_in_a_c_host_needs_libpython_preloaded(fmu_dir, c_host):
    """Without LD_PRELOAD the pythonfmu binary cannot even be loaded: it expects the
    CPython C API symbols to be in the process already (docs/interop.md). The FMU's library
    (the fixed-parameter guard) loads and fmi2Instantiate fails (the host's code 4) with the
    loader's reason in the log."""
    proc = _host_run(c_host, fmu_dir / PY_FMU, 1, 5, {}, python=False)
    assert proc.returncode == 4, proc.stderr
    assert "cannot load pythonfmu's binary" in proc.stderr and "undefined symbol: _Py" in proc.stderr


@pytest.mark.subprocess
def test_the_plant_fmu_gives_the_same_numbers_in_a_c_host_as_in_fmpy(fmu_dir, c_host, fmu_instance):
    """Same binary, same inputs, same stepping: bit-identical (tolerance 0) x_h after 1 s
    of equal constant wheel torques, in the C host and in fmpy."""
    path = fmu_dir / "AgvPlant.fmu"
    md = read_model_description(str(path), validate=False)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    proc = _host_run(c_host, path, 1000, vr["x_h"], {vr["M_L"]: 2.0, vr["M_R"]: 2.0}, python=True)
    assert proc.returncode == 0, proc.stderr
    with fmu_instance(path) as (fmu, vrs):
        fmu.setReal([vrs["M_L"], vrs["M_R"]], [2.0, 2.0])
        for k in range(1000):
            fmu.doStep(k * 0.001, 0.001)
        x_fmpy, x0 = fmu.getReal([vrs["x_h"], vrs["x0"]])
    assert float(proc.stdout) == x_fmpy
    # it moved forward: 2 x 2 N.m / (2 R_h) = 33 N against 9.8 N rolling resistance on 100 kg
    assert x_fmpy - x0 > 0.05
