"""The CPython versions the project supports are declared once and said everywhere:
``orchestrator.SUPPORTED_PYTHON``, pyproject.toml's requires-python and classifiers, the
README; an interpreter outside them gets a one-line error at start (exit code 2) and pip
refuses to install (requires-python). That runs are byte-identical on each of them is
checked by .ci/run, which runs the suite under every supported CPython it finds."""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from orchestrator import SUPPORTED_PYTHON, unsupported_python

ROOT = Path(__file__).resolve().parents[2]


def _satisfies(spec, version):
    """``version`` (major, minor) meets a requires-python made of >=, < clauses."""
    ops = {">=": lambda a, b: a >= b, "<": lambda a, b: a < b, ">": lambda a, b: a > b,
           "<=": lambda a, b: a <= b}
    for clause in spec.split(","):
        op, major, minor = re.fullmatch(r"\s*(>=|<=|<|>)\s*(\d+)\.(\d+)\s*", clause).groups()
        if not ops[op](version, (int(major), int(minor))):
            return False
    return True


def test_pyproject_declares_exactly_the_supported_versions():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    spec = project["requires-python"]
    candidates = [(3, minor) for minor in range(6, 20)]
    assert [v for v in candidates if _satisfies(spec, v)] == list(SUPPORTED_PYTHON)
    listed = [tuple(int(x) for x in c.rsplit(":: ", 1)[1].split("."))
              for c in project["classifiers"] if re.fullmatch(r"Programming Language :: Python :: 3\.\d+", c)]
    assert listed == list(SUPPORTED_PYTHON)
    assert "Programming Language :: Python :: Implementation :: CPython" in project["classifiers"]


def test_readme_states_the_supported_versions():
    first, last = SUPPORTED_PYTHON[0], SUPPORTED_PYTHON[-1]
    assert f"CPython {first[0]}.{first[1]} to {last[0]}.{last[1]}" in (ROOT / "README.md").read_text()


@pytest.mark.parametrize("impl, version, ok", [
    ("CPython", (3, 11, 7), True), ("CPython", (3, 12, 1), True), ("CPython", (3, 13, 0), True),
    ("CPython", (3, 10, 13), False), ("CPython", (3, 14, 0), False), ("PyPy", (3, 11, 0), False),
])
def test_unsupported_interpreters_are_named(impl, version, ok):
    reason = unsupported_python(impl, version)
    assert (reason is None) == ok
    if not ok:
        assert f"{impl} {'.'.join(map(str, version))}" in reason and "3.11 to 3.13" in reason
    assert unsupported_python() is None  # this one (the suite runs on supported versions only)


@pytest.mark.subprocess
@pytest.mark.parametrize("fake", [(3, 10, 13), (3, 14, 0)])
def test_the_cli_refuses_an_unsupported_version_in_one_line(fake):
    """The check runs before anything else is imported (on 3.10 the CLI's own imports, e.g.
    tomllib, would fail with a traceback), so a faked sys.version_info shows it here."""
    code = (f"import sys; sys.version_info = {fake!r}; import runpy; "
            "runpy.run_module('orchestrator', run_name='__main__')")
    proc = subprocess.run([sys.executable, "-c", code, "run", "lemniscate"], capture_output=True,
                          text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("error: agv-cosim supports CPython 3.11 to 3.13, this is CPython "
                                  + ".".join(map(str, fake)))
    assert proc.stdout == ""


def test_the_api_refuses_an_unsupported_version(monkeypatch):
    import orchestrator
    monkeypatch.setattr(sys, "version_info", (3, 14, 0))
    with pytest.raises(ImportError, match=r"supports CPython 3\.11 to 3\.13, this is CPython 3\.14\.0"):
        orchestrator.simulate
