"""External programs never hang a command (issue #30, items 14 and 18).

:func:`orchestrator.toolchain.run_bounded` runs every program the project does not own (the C
compiler, fmi-check's tools) in a process group of its own, with a timeout and a cap on what
it reads; a ``CC`` that hangs makes the compiler unusable with one line (the callers then
build and run without C, as with no compiler) instead of hanging ``run``.
"""

import os
import stat
import time

import pytest

from orchestrator import toolchain
from orchestrator.errors import BuildError

pytestmark = pytest.mark.subprocess  # tiers.py: not in the fast tier


def _script(path, body):
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return str(path)


def _gone(pid):
    for _ in range(50):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def test_a_hanging_program_and_its_children_are_killed_at_the_timeout(tmp_path):
    pid = tmp_path / "pid"
    t0 = time.monotonic()
    proc = toolchain.run_bounded([_script(tmp_path / "hang", f"sleep 600 & echo $! > {pid}\nsleep 600\n")],
                                 timeout=1)
    assert proc.timed_out and not proc.flooded and time.monotonic() - t0 < 30
    assert _gone(int(pid.read_text()))


def test_children_left_behind_are_killed_when_the_program_ends(tmp_path):
    """A program that exits at once but leaves a child holding its output open: the call
    returns (subprocess.run would wait for the child's end of the pipe) and the child dies."""
    pid = tmp_path / "pid"
    proc = toolchain.run_bounded([_script(tmp_path / "fork", f"sleep 600 & echo $! > {pid}\necho done\n")],
                                 timeout=60)
    assert proc.returncode == 0 and proc.stdout == "done\n" and not proc.timed_out
    assert _gone(int(pid.read_text()))


def test_output_beyond_the_cap_is_not_kept_and_kills_the_program(tmp_path):
    proc = toolchain.run_bounded(["yes"], timeout=60, cap=1000)
    assert proc.flooded and len(proc.stdout) == 1000 and proc.returncode < 0


def test_a_hanging_cc_is_no_compiler_with_one_line(tmp_path, monkeypatch):
    """$CC that never answers --version: BuildError within VERSION_TIMEOUT (every caller
    treats it as no compiler: the guard and the native FMUs are skipped with this reason, the
    master steps with its Python loop), asked once per process."""
    cc = _script(tmp_path / "cc", "sleep 600\n")
    monkeypatch.setenv("CC", cc)
    monkeypatch.setattr(toolchain, "VERSION_TIMEOUT", 1)
    toolchain._version.cache_clear()
    try:
        t0 = time.monotonic()
        with pytest.raises(BuildError, match=f"the C compiler {cc} did not answer --version within 1 s"):
            toolchain.compiler()
        with pytest.raises(BuildError):  # remembered: no second wait
            toolchain.compiler()
        assert time.monotonic() - t0 < 20
    finally:
        toolchain._version.cache_clear()


def test_a_compiler_that_hangs_compiling_is_a_build_error(tmp_path, monkeypatch):
    cc = _script(tmp_path / "cc", 'case "$1" in --version) echo fake 1.0;; *) sleep 600;; esac\n')
    monkeypatch.setattr(toolchain, "COMPILE_TIMEOUT", 1)
    with pytest.raises(BuildError, match=r"compiling x\.c did not finish within 1 s \(the compiler .* was killed\)"):
        toolchain.compile_bounded([cc, "x.c", "-o", "x.so"], "x.c")
    assert toolchain.compiler_version(cc) == "fake 1.0"
