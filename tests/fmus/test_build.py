"""Building the FMUs: every FMU validates cleanly; the manifest tracks staleness."""

import json

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from orchestrator.building import build, build_c

# every Python FMU and its native twin (built when a C compiler is present: the test
# machines have one, and a missing twin fails the validation test below)
EXPECTED = tuple(build.PYTHON_FMUS) + tuple(build_c.built_twins().values())


@pytest.mark.parametrize("name", EXPECTED)
def test_every_fmu_passes_validate_fmu(fmu_dir, name):
    path = fmu_dir / name
    assert path.is_file()
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    # importers that refuse needsExecutionTool=true can load them (docs/fmi-notes.md)
    assert not md.coSimulation.needsExecutionTool


def test_units_are_in_every_description(fmu_dir):
    for name in EXPECTED:
        md = read_model_description(str(fmu_dir / name))
        for v in md.modelVariables:
            if v.causality in ("parameter", "input", "output"):
                assert v.description and v.description.rstrip().endswith("]"), (name, v.name)


def test_manifest_records_the_source_hash_and_staleness(fmu_dir):
    manifest = json.loads((fmu_dir / "manifest.json").read_text())
    for name in build.PYTHON_FMUS:
        assert manifest[name] == build.source_hash(name)
    assert build.stale(fmu_dir) == []


def test_a_project_fmu_that_is_not_the_built_file_is_stale_and_refused(fmu_dir, tmp_path):
    """The manifest records each installed FMU's SHA-256: a truncated or edited copy in the
    FMU directory is rebuilt by ensure_built and refused before loading."""
    import shutil

    import pytest

    from orchestrator.cosim.fmu_store import check_installed
    from orchestrator.errors import FmuFileError
    d = tmp_path / "fmus"
    shutil.copytree(fmu_dir, d, ignore=shutil.ignore_patterns(".lock"))
    assert build.stale(d) == []
    check_installed(d / "AgvPlant.fmu", d)  # intact: passes
    data = (d / "AgvPlant.fmu").read_bytes()
    (d / "AgvPlant.fmu").write_bytes(data[: len(data) // 2])
    assert build.stale(d) == ["AgvPlant.fmu"]
    with pytest.raises(FmuFileError, match="fmus/AgvPlant.fmu is not the file the build wrote"):
        check_installed(d / "AgvPlant.fmu", d)


@pytest.mark.subprocess
def test_the_guard_replaces_pythonfmus_linux_binary_only_with_a_c_compiler(fmu_dir, tmp_path,
                                                                           monkeypatch):
    """With a C compiler (the test machines') binaries/linux64/<id>.so of a pythonfmu FMU
    is the fixed-parameter guard and pythonfmu's binary lies beside it unchanged as
    <id>_pythonfmu.so; without one the FMU keeps pythonfmu's binary as <id>.so, and the
    manifest hash tells the two builds apart (a compiler installed later rebuilds)."""
    import zipfile
    from importlib import metadata

    from orchestrator.building import guard
    # the installed package's file: once a pythonfmu FMU ran in this process, ``import
    # pythonfmu`` is the copy bundled in its resources/, which has no binaries
    stock = metadata.distribution("pythonfmu").locate_file(
        "pythonfmu/resources/binaries/linux64/libpythonfmu-export.so").read_bytes()
    name = "PiSpeedController.fmu"
    with zipfile.ZipFile(fmu_dir / name) as z:
        assert z.read("binaries/linux64/PiSpeedController_pythonfmu.so") == stock
        assert z.read("binaries/linux64/PiSpeedController.so") != stock
    monkeypatch.setattr(guard, "cc_or_none", lambda: None)
    d = tmp_path / "fmus"
    assert build.build([name], fmu_dir=d) == [name]
    with zipfile.ZipFile(d / name) as z:
        linux = [n for n in z.namelist() if n.startswith("binaries/linux64/")]
        assert linux == ["binaries/linux64/PiSpeedController.so"]
        assert z.read(linux[0]) == stock
    assert name not in build.stale(d)
    monkeypatch.undo()
    assert name in build.stale(d)
