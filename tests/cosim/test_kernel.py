"""The C stepping kernel (orchestrator/cosim/kernel.py, orchestrator/cosim/csrc/agv_kernel.c).

The kernel is a second implementation of the master's loop. It must make the same FMI
calls with the same arguments in the same order as the Python loop, so every comparison
here is exact (``np.array_equal``, no tolerance): any difference in call order, time
values, held outputs, gathers or Jacobi buffering would show up as a different bit in
some output of the closed loop within a few steps.
"""

import math

import numpy as np
import pytest

from orchestrator.cosim import kernel
from orchestrator.cosim.master import simulate
from orchestrator.cosim.figure2 import figure2_system
from orchestrator.errors import BuildError, ConfigError


def system(trajectory="lemniscate", stop=2.0, **changes):
    s = figure2_system(trajectory)
    s.stop = stop
    every = changes.pop("every", {})
    for name, n in every.items():
        s.components[name].every = n
    for k, v in changes.items():
        setattr(s, k, v)
    return s


def both(s, **kw):
    a = simulate(s.copy(), loop="python", **kw)
    b = simulate(s.copy(), loop="c", **kw)
    assert (a.loop, b.loop) == ("python", "c")
    return a, b


def same_run(a, b):
    assert (a.reason, a.completed, a.message) == (b.reason, b.completed, b.message)
    assert a.t_end == b.t_end
    assert a.columns == b.columns
    assert np.array_equal(a.data, b.data)


@pytest.mark.subprocess
@pytest.mark.parametrize("coupling", ["gs", "jacobi"])
@pytest.mark.parametrize("every", [{}, {"planner": 10, "tracker": 10, "ik": 10},
                                   {"planner": 3, "tracker": 7, "pi_left": 2}])
def test_kernel_and_python_loop_give_bitwise_the_same_run(fmu_dir, coupling, every):
    # tracker inputs are gathered from two blocks (planner, plant): the gather path is used;
    # 2.1 s = 2100 steps is a whole number of steps of every rate (lcm(3, 7, 2) = 42)
    a, b = both(system(stop=2.1, coupling=coupling, every=every))
    assert a.reason == "finished" and len(a.data) == 2100
    same_run(a, b)


@pytest.mark.subprocess
def test_kernel_chunks_at_recording_and_progress_boundaries(fmu_dir):
    # 7-row chunks (many spills to disk) and a progress report every 10 steps: the kernel
    # returns to Python at both kinds of boundary and must not lose or repeat a row
    calls = {"c": [], "python": []}
    s = system(stop=1.0)
    a = simulate(s.copy(), loop="python", chunk_rows=7,
                 progress=lambda d, n: calls["python"].append(d))
    b = simulate(s.copy(), loop="c", chunk_rows=7, progress=lambda d, n: calls["c"].append(d))
    same_run(a, b)
    assert b.recording.spilled and len(b.recording) == 1000
    assert calls["c"] == calls["python"] == list(range(0, 1001, 10))  # 0: before the first step


@pytest.mark.subprocess
def test_kernel_without_recording_ends_with_the_same_state(fmu_dir):
    a = simulate(system(stop=0.5), loop="python", record=False)
    b = simulate(system(stop=0.5), loop="c", record=False)
    assert (a.reason, a.t_end) == (b.reason, b.t_end) == ("finished", 0.5)
    assert len(b.data) == 0


@pytest.mark.subprocess
def test_track_lost_stops_both_loops_at_the_same_step(fmu_dir):
    # the LPC's controlled point starts a = 8 cm from hd(0) (e = 0.08 m at t = 0, the default
    # start: axle on the first point): a 5 cm limit on that error trips at once
    s = system(stop=1.0, monitor=("tracker", "e", 0.05))
    a, b = both(s)
    assert a.reason == "track_lost"
    assert 0 < a.t_end < 1.0 and "exceeded 0.05 m" in a.message
    same_run(a, b)


@pytest.mark.subprocess
def test_divergence_stops_both_loops_at_the_same_step(fmu_dir):
    # PI gain far beyond the sampled-loop bound Kp < 2 m R_h / h (README, "Coupling and the PI gains"): the wheel loop
    # oscillates with growing amplitude until some output passes 1e12 or becomes non-finite
    s = system(stop=2.0, monitor=("planner", "e_gui", math.inf))  # no track-loss stop first
    for pi in ("pi_left", "pi_right"):
        s.components[pi].parameters["Kp"] = 1e5
    a, b = both(s)
    assert a.reason == "diverged" and a.t_end < 2.0
    same_run(a, b)


@pytest.mark.subprocess
def test_unknown_loop_is_a_config_error():
    with pytest.raises(ConfigError, match=r"unknown loop 'fast'; allowed: auto, c, python"):
        simulate(system(), loop="fast")


@pytest.mark.subprocess
def test_loop_c_without_a_kernel_is_a_config_error_and_auto_falls_back(fmu_dir, monkeypatch):
    monkeypatch.setattr(kernel, "load", lambda: None)
    monkeypatch.setattr(kernel, "_reason", ["no C compiler found"])
    with pytest.raises(ConfigError, match="C stepping kernel is not available: no C compiler"):
        simulate(system(stop=0.01), loop="c")
    r = simulate(system(stop=0.01))
    assert r.loop == "python" and r.reason == "finished"


@pytest.mark.subprocess
def test_kernel_that_does_not_compile_is_a_build_error(tmp_path, monkeypatch):
    bad = tmp_path / "agv_kernel.c"
    bad.write_text("this is not C\n")
    monkeypatch.setattr(kernel, "SOURCE", bad)
    monkeypatch.setattr(kernel, "KERNEL_DIR", tmp_path / "k")
    with pytest.raises(BuildError, match=r"compiling agv_kernel\.c failed: .*error"):
        kernel.compile_kernel()
    assert [p.name for p in (tmp_path / "k").iterdir()] == []  # no partial library left


@pytest.mark.subprocess
def test_kernel_library_name_follows_its_source(tmp_path, monkeypatch):
    # a changed source compiles to a new file: a stale library is never loaded
    src = tmp_path / "agv_kernel.c"
    src.write_bytes(kernel.SOURCE.read_bytes())
    monkeypatch.setattr(kernel, "SOURCE", src)
    monkeypatch.setattr(kernel, "KERNEL_DIR", tmp_path / "k")
    first = kernel.compile_kernel()
    assert first.is_file() and kernel.compile_kernel() == first
    src.write_bytes(src.read_bytes() + b"\n/* changed */\n")
    second = kernel.compile_kernel()
    assert second != first and second.is_file()


def test_component_struct_matches_the_c_layout(fmu_dir):
    # kernel.Component mirrors agv_component by hand; load() refuses a library whose layout
    # differs, and here the two are compared field by field (LP64: 15 fields of 8 bytes)
    lib = kernel.load()
    assert lib is not None, kernel.unavailable()
    size, offsets = kernel.layout(lib)
    assert (size, offsets) == kernel.python_layout()
    assert size == 15 * 8 and offsets == [8 * i for i in range(15)]


@pytest.mark.subprocess
def test_instrumented_pass_times_every_component_inside_the_loop(fmu_dir):
    # the timers sit inside the stepping loop, so their sum cannot exceed the loop's wall time
    r = simulate(system(stop=0.5), instrument=True)
    assert r.loop == "c" and r.reason == "finished" and r.t_end == 0.5
    assert set(r.component_times) == set(r.order)
    assert all(t > 0 for t in r.component_times.values())
    assert sum(r.component_times.values()) <= r.wall_loop
    with pytest.raises(ConfigError, match="instrument=True times the calls inside the C kernel"):
        simulate(system(stop=0.5), instrument=True, loop="python")


@pytest.mark.subprocess
def test_the_c_coupling_rule_is_the_python_one(tmp_path):
    """Both C masters take the step-visibility rule from one header (agv_coupling.h), and it
    is the Python loop's rule (stepping._due): compiled here and compared over every base
    step of two periods, every = 1..5, Gauss-Seidel and Jacobi."""
    import subprocess

    from orchestrator.building import build_c
    from orchestrator.cosim.stepping import _due
    header = kernel.COUPLING_HEADER
    host = build_c.C_SOURCES / "hosts" / "agv_system_host.c"
    for src in (kernel.SOURCE, host):  # the rule once: included, not restated
        text = src.read_text()
        assert '#include "agv_coupling.h"' in text and "% c->every ==" not in text \
            and "% k->every ==" not in text, src.name
    prog = tmp_path / "rule.c"
    prog.write_text('#include <stdio.h>\n#include "agv_coupling.h"\nint main(void) {\n'
                    '    for (int j = 0; j < 2; j++) for (long e = 1; e <= 5; e++)\n'
                    '        for (long n = 0; n < 2 * e; n++)\n'
                    '            printf("%d %ld %ld %d %d\\n", j, e, n, agv_steps_at(n, e),\n'
                    '                   agv_gets_at(n, e, j));\n    return 0;\n}\n')
    exe = tmp_path / "rule"
    subprocess.run([build_c.compiler(), "-std=c99", f"-I{header.parent}", str(prog), "-o",
                    str(exe)], check=True, capture_output=True)
    lines = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split("\n")
    expected = []
    for jacobi in (0, 1):
        for e in range(1, 6):
            for n in range(2 * e):
                due = _due(["c"], [e], n, bool(jacobi))
                steps, gets = (int(due[0][1]), int(due[0][2])) if due else (0, 0)
                expected.append(f"{jacobi} {e} {n} {steps} {gets}")
    assert lines[:-1] == expected
