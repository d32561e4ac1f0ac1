"""Shared fixtures: built FMUs (built once per session, in a subprocess) and FMU instances
that are always freed."""

import shutil
import tempfile
from contextlib import contextmanager

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from orchestrator import build
from orchestrator.system import FMU_DIR


@pytest.fixture(scope="session")
def fmu_dir():
    """The project's fmus/ directory with every FMU built and up to date."""
    build.ensure_built()
    return FMU_DIR


@contextmanager
def open_fmu(path, instance="test", parameters=None, start=0.0):
    """An initialised FMU2Slave of ``path``; yields (fmu, vr) and frees it afterwards."""
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    tmp = tempfile.mkdtemp(prefix="agv-test-")
    fmu = None
    try:
        extract(str(path), tmp)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=tmp,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
        fmu.instantiate()
        fmu.setupExperiment(startTime=start)
        for name, value in (parameters or {}).items():
            if types[name] == "Integer":
                fmu.setInteger([vr[name]], [int(value)])
            else:
                fmu.setReal([vr[name]], [float(value)])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        yield fmu, vr
    finally:
        if fmu is not None:
            fmu.terminate()
            fmu.freeInstance()
        shutil.rmtree(tmp, ignore_errors=True)


@pytest.fixture
def fmu_instance():
    """Factory fixture: ``with fmu_instance(path, parameters=...) as (fmu, vr)``."""
    return open_fmu
