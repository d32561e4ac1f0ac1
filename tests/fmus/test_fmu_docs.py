"""Metadata tools show (issue #19, points 5-6): documentation/index.html, display units,
SourceFiles, and the one sentence a host gets before a pythonfmu FMU it cannot run."""

import math
import re
import xml.etree.ElementTree as ET
import zipfile

import pytest

from orchestrator.cosim.fmi import FmuFile
from orchestrator.cosim.system import NATIVE_TWINS
from orchestrator.errors import FmuFileError

PYTHON = sorted(NATIVE_TWINS)
NATIVE = sorted(NATIVE_TWINS.values())


def _read(fmu_dir, name, member):
    with zipfile.ZipFile(fmu_dir / name) as z:
        return z.read(member)


@pytest.mark.parametrize("name", PYTHON + NATIVE)
def test_documentation_is_generated_from_the_model_description(fmu_dir, name):
    root = ET.fromstring(_read(fmu_dir, name, "modelDescription.xml"))
    page = _read(fmu_dir, name, "documentation/index.html").decode()
    for sv in root.iter("ScalarVariable"):
        unit = next(iter(sv)).get("unit") or ""
        assert f"<td>{sv.get('name')}</td>" in page and f"<td>{unit}</td>" in page
        for eq in re.findall(r"\((\d+)\)", sv.get("description", "")):  # paper's equation numbers
            assert f"({eq})" in page
    assert "canGetAndSetFMUstate=true" in page
    python = name in PYTHON
    assert ("this pythonfmu 0.7.0 FMU" in page) == python
    assert ("no Python" in page) == (not python)


@pytest.mark.parametrize("name", PYTHON + NATIVE)
def test_angles_are_shown_in_degrees(fmu_dir, name):
    root = ET.fromstring(_read(fmu_dir, name, "modelDescription.xml"))
    units = {u.get("name"): u for u in root.iter("Unit")}
    for real in root.iter("Real"):
        if real.get("unit") in ("rad", "rad/s"):
            assert real.get("displayUnit") == {"rad": "deg", "rad/s": "deg/s"}[real.get("unit")]
            du = units[real.get("unit")].find("DisplayUnit")
            assert float(du.get("factor")) == 180.0 / math.pi  # 1 rad = 57.29... deg


@pytest.mark.parametrize("name", NATIVE)
def test_source_files_lists_only_what_is_compiled(fmu_dir, name):
    root = ET.fromstring(_read(fmu_dir, name, "modelDescription.xml"))
    files = [f.get("name") for f in root.iter("File")]
    assert files and all(f.endswith(".c") for f in files)
    with zipfile.ZipFile(fmu_dir / name) as z:
        assert all(f"sources/{f}" in z.namelist() for f in files)
        assert "sources/agv_fmu.h" in z.namelist()  # headers are shipped, not listed


def _with_requirement(fmu_dir, tmp_path, old, new):
    target = tmp_path / "PiSpeedController.fmu"
    with zipfile.ZipFile(fmu_dir / "PiSpeedController.fmu") as zin, \
            zipfile.ZipFile(target, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml" and old:
                data, n = re.subn(old, new, data)
                assert n == 1, old
            zout.writestr(item, data)
    return target


def test_the_built_fmus_say_what_python_they_need(fmu_dir):
    FmuFile(str(fmu_dir / "PiSpeedController.fmu"))  # this Python can: no error
    root = ET.fromstring(_read(fmu_dir, "PiSpeedController.fmu", "modelDescription.xml"))
    host = root.find("VendorAnnotations/Tool[@name='agv-cosim']/PythonHost")
    assert re.fullmatch(r"3\.\d+", host.get("cpython")) and host.get("requiresPython")
    assert ET.fromstring(_read(fmu_dir, "PiSpeedControllerC.fmu", "modelDescription.xml")) \
        .find("VendorAnnotations") is None


@pytest.mark.parametrize("old,new,libc,problem", [
    (rb'requiresPython="[^"]*"', b'requiresPython="&gt;=3.99"', None, "this is CPython 3."),
    (rb'requiresPython="[^"]*"', b'requiresPython="&lt;3.11,&gt;=3.8"', None, "this is CPython 3."),
    (b"", b"", "glibc 2.17", "this system has glibc 2.17"),  # what RHEL 7 would say
])
def test_a_python_the_fmu_cannot_use_gets_one_sentence_before_loading(fmu_dir, tmp_path, monkeypatch,
                                                                    old, new, libc, problem):
    import os
    path = _with_requirement(fmu_dir, tmp_path, old, new)
    if libc:
        monkeypatch.setattr(os, "confstr", lambda name: libc)
    with pytest.raises(FmuFileError) as err:
        FmuFile(str(path))
    text = str(err.value)
    assert "\n" not in text and problem in text
    assert "libpython3.X.so" in text and "glibc >= 2." in text and "GLIBCXX_3." in text


@pytest.mark.parametrize("version, spec, ok", [
    ((3, 11), "<3.14,>=3.11", True), ((3, 13), "<3.14,>=3.11", True), ((3, 14), "<3.14,>=3.11", False),
    ((3, 10), "<3.14,>=3.11", False), ((3, 12), ">=3.11", True), ((3, 12), "==3.12", True),
    ((3, 12), "!=3.12", False), ((3, 12), "~=3.11", False),  # a form it cannot read: not met
])
def test_the_host_check_reads_pythons_version_specifiers(version, spec, ok):
    """requiresPython is pyproject's requires-python (e.g. ``<3.14,>=3.11``): every clause
    must hold, each compared on the parts it names."""
    from orchestrator.cosim.binaries import _satisfies
    assert _satisfies(version, spec) is ok
