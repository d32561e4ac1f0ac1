"""The plain C host (sources/c/hosts/agv_system_host.c) runs the whole native Figure 2 system
from a plan folder (orchestrator/plan.py) with an empty environment and no Python in the
process, and reproduces the master's timeseries bit for bit (same FMI calls in the same
order on the same binaries; "%.17g" reads back as the same double)."""

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from orchestrator.building import build_c
from orchestrator.config import make_system
from orchestrator.cosim.master import simulate
from orchestrator.plan import write_plan

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier

HOST = build_c.C_SOURCES / "hosts" / "agv_system_host.c"


def native_system(trajectory, controller="lpc", coupling="gs", stop=40.0, start=None):
    """The CLI's run (tuned gains) with the native twin of every FMU."""
    s = make_system(trajectory, controller=controller, coupling=coupling, stop=stop, start=start)
    for c in s.components.values():
        c.fmu = str(Path(c.fmu).with_name(build_c.NATIVE_TWINS[Path(c.fmu).name]))
    return s


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    exe = tmp_path_factory.mktemp("host") / "agv_system_host"
    subprocess.run([build_c.compiler(), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                    f"-I{build_c.fmi_headers()}", str(HOST), "-o", str(exe), "-ldl", "-lm"],
                   check=True, capture_output=True, text=True)
    return exe


def run_host(exe, plan, out, wrapper=(), env=None):
    return subprocess.run([*wrapper, str(exe), str(plan), str(out)], capture_output=True,
                          text=True, timeout=300, env={} if env is None else env,
                          cwd=plan.parent)


def read_csv(path):
    with open(path) as f:
        columns = f.readline().strip().split(",")
    return columns, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


@pytest.mark.parametrize("trajectory, controller, coupling, start", [
    ("lemniscate", "lpc", "gs", None), ("ellipse", "pid", "jacobi", None),
    ("circle", "pid", "gs", "point-tangent"), ("lemniscate", "lpc", "jacobi", "point-zero"),
    ("ellipse", "lpc-tricycle", "gs", None),  # the axle placed is the body's, L_b behind
])
def test_c_host_runs_the_native_system_without_python(fmu_dir, host, tmp_path, trajectory,
                                                      controller, coupling, start):
    """Both couplings, the three controllers, the default start pose (axle on the first
    point, heading along the tangent; for the tricycle form the body's rear axle) and two
    others (the controlled point there; heading 0)."""
    system = native_system(trajectory, controller, coupling, start=start)
    plan = write_plan(system, tmp_path / "plan")
    proc = run_host(host, plan, tmp_path / "out.csv")  # env -i: an empty environment
    ours = simulate(system)
    expected = {"finished": 0, "track_lost": 1}[ours.reason]
    assert proc.returncode == expected, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == f"{ours.reason} {len(ours.data)}"
    columns, data = read_csv(tmp_path / "out.csv")
    assert columns == ours.columns
    assert np.array_equal(data, ours.data)


def test_the_host_and_the_native_fmus_link_no_python(fmu_dir, host, tmp_path):
    """No binary involved needs libpython: the host links libc/libdl/libm only, and the
    native FMUs' libraries need only libm and libc."""
    plan = write_plan(native_system("lemniscate", stop=0.01), tmp_path / "plan")
    binaries = [host] + sorted((plan.parent / "fmus").glob("*/binaries/linux64/*.so"))
    assert len(binaries) == 6  # host + five distinct native FMUs (one PI for both wheels)
    for b in binaries:
        needed = subprocess.run(["ldd", str(b)], capture_output=True, text=True).stdout
        libs = set(re.findall(r"^\s*(\S+)", needed, re.M))
        assert not any("python" in lib for lib in libs), (b, libs)
        assert libs <= {"linux-vdso.so.1", "libc.so.6", "libm.so.6", "libdl.so.2",
                        "/lib64/ld-linux-x86-64.so.2"}, (b, libs)


def test_a_python_fmu_fails_in_the_c_host_without_libpython(fmu_dir, host, tmp_path):
    """The control: the same plan with the Python plant cannot run in this host (the
    pythonfmu binary needs the CPython C API in the process, docs/interop.md). The FMU's
    library, the fixed-parameter guard, loads; pythonfmu's binary behind it does not, and
    fmi2Instantiate fails with the loader's reason in the log."""
    system = native_system("lemniscate", stop=0.01)
    system.components["plant"].fmu = str(Path(system.components["plant"].fmu).with_name("AgvPlant.fmu"))
    plan = write_plan(system, tmp_path / "plan")
    proc = run_host(host, plan, tmp_path / "out.csv")
    assert proc.returncode == 3
    assert "AgvPlant_pythonfmu.so: undefined symbol: _Py_NoneStruct" in proc.stderr
    assert "plant: fmi2Instantiate failed" in proc.stderr


def test_a_bad_plan_is_a_one_line_error(host, tmp_path):
    plan = tmp_path / "plan.txt"
    plan.write_text("agv-plan 1\nstep 0.001\ncoupling sideways\n")
    proc = run_host(host, plan, tmp_path / "out.csv")
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"{plan}:3: coupling gs|jacobi"
