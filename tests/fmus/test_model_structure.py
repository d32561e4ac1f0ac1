"""ModelStructure as the FMUs behave (issue #19, point 3), both sets.

Declared: every output ``dependencies=""`` (no direct feedthrough); InitialUnknowns are the
outputs with initial="calculated", each with the parameters it is computed from. Checked
against behaviour, the second route: inputs set after a step leave every output unchanged
until the next step; after initialisation an "exact" output still has its start value
whatever the parameters, and a calculated one does not move when a parameter outside its
dependencies changes (and moves for one inside).
"""

import math
import random
import struct

import pytest
from fmpy import read_model_description

from orchestrator.cosim.fmi import FmuFile, Slave, extraction_for
from orchestrator.cosim.system import NATIVE_TWINS

ALL = sorted(NATIVE_TWINS) + sorted(NATIVE_TWINS.values())
H = 1e-3


def _md(fmu_dir, name):
    return read_model_description(str(fmu_dir / name))


def _outputs_after_init(fmu_dir, name, parameters):
    md = _md(fmu_dir, name)
    f = FmuFile(str(fmu_dir / name))
    s = Slave("s", f, extraction_for(f))
    vr = {v.name: v for v in md.modelVariables}
    try:
        s.call("setupExperiment", None, 0.0)
        for n, value in parameters.items():
            if vr[n].type == "Integer":
                s.fmu.setInteger([vr[n].valueReference], [value])
            else:
                s.fmu.setReal([vr[n].valueReference], [value])
        s.call("enterInitializationMode")
        s.call("exitInitializationMode")
        s.initialized = True
        outs = [v for v in md.modelVariables if v.causality == "output"]
        return dict(zip((v.name for v in outs), s.fmu.getReal([v.valueReference for v in outs])))
    finally:
        s.free()


@pytest.mark.parametrize("name", ALL)
def test_declared_structure(fmu_dir, name):
    md = _md(fmu_dir, name)
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [u.variable for u in md.outputs] == outputs
    assert all(u.dependencies == [] for u in md.outputs)  # dependencies=""
    calculated = [v for v in outputs if v.initial == "calculated"]
    assert [u.variable for u in md.initialUnknowns] == calculated  # FMI 2.0: exactly these
    for u in md.initialUnknowns:
        assert u.dependencies and all(d.causality == "parameter" for d in u.dependencies)


@pytest.mark.parametrize("name", ALL)
def test_no_output_depends_directly_on_an_input(fmu_dir, name):
    md = _md(fmu_dir, name)
    inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    f = FmuFile(str(fmu_dir / name))
    s = Slave("s", f, extraction_for(f))
    rng = random.Random(7)
    try:
        s.call("setupExperiment", None, 0.0)
        s.call("enterInitializationMode")
        s.call("exitInitializationMode")
        s.initialized = True
        for k in range(20):
            s.fmu.setReal(inputs, [rng.uniform(-1, 1) for _ in inputs])
            s.call("doStep", k * H, H)
            before = struct.pack(f"{len(outputs)}d", *s.fmu.getReal(outputs))
            s.fmu.setReal(inputs, [rng.uniform(-1, 1) for _ in inputs])
            assert struct.pack(f"{len(outputs)}d", *s.fmu.getReal(outputs)) == before
    finally:
        s.free()


def _perturbed(v):
    """A valid other value of parameter ``v``: 1.1 times a finite start (infinite limits
    stay), the previous code of an Integer (codes count from 1)."""
    if v.type == "Integer":
        return int(v.start) - 1 if int(v.start) > 1 else int(v.start) + 1
    x = float(v.start)
    return x if math.isinf(x) else (x * 1.1 if x else 0.05)


@pytest.mark.parametrize("name", ["AgvPlant.fmu", "AgvPlantC.fmu", "TrajectoryPlanner.fmu",
                                  "TrajectoryPlannerC.fmu"])
def test_initial_unknowns_depend_on_what_they_declare(fmu_dir, name):
    md = _md(fmu_dir, name)
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    start = {v.name: float(v.start) for v in md.modelVariables
             if v.causality == "output" and v.initial == "exact"}
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns}
    base = _outputs_after_init(fmu_dir, name, {})
    moved = set()
    for p in params:
        value = _perturbed(p)
        if name.startswith("AgvPlant") and p.name in ("x0", "y0", "phi0"):
            value = 0.3  # start 0: a pose that moves every coordinate
        if value == type(value)(p.start):
            continue
        out = _outputs_after_init(fmu_dir, name, {p.name: value})
        for n, x in start.items():
            assert out[n] == x, (p.name, n)  # an exact output keeps its start value
        for n, d in deps.items():
            if p.name not in d:
                assert out[n] == base[n], (p.name, n)
            elif out[n] != base[n]:
                moved.add(n)
    assert moved == set(deps) - {"hitch"}  # hitch is ~0 for every pose (rounding only)
