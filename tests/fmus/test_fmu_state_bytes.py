"""FMU state bytes are data, never code (issue #30, item 1).

A host may restore a state file it did not write (fmusim ``--initial-fmu-state-file``, a
shared checkpoint), so ``fmi2DeSerializeFMUstate`` of the pythonfmu FMUs must never import,
call or evaluate anything the bytes name. The format (sources/agv_laws/fmi_state.py) is a
header line and JSON of tagged plain values; these tests send it hostile bytes, through the
real FMUs and through the codec directly, and check that each is refused by name and that
nothing ran. The bitwise round trip of genuine states is tests/test_fmu_state.py's.
"""

import ast
import importlib
import io
import json
import pickle
from pathlib import Path

import pytest

from agv_laws import fmi_state
from trajectory_planner import TrajectoryPlanner
from orchestrator.cosim.fmi import FmuCallError, FmuFile, Slave, extraction_for
from orchestrator.cosim.system import NATIVE_TWINS
from orchestrator.paths import ROOT

PYTHON = sorted(NATIVE_TWINS)


class _Os:
    """Pickles to ``os.system(command)``: the classic payload."""

    def __init__(self, command):
        self.command = command

    def __reduce__(self):
        import os
        return os.system, (self.command,)


def _s(text):
    return b"X" + len(text).to_bytes(4, "little") + text.encode()  # BINUNICODE


def _getattr_chain(command):
    """The issue's payload, opcode by opcode: builtins.getattr and the ``importlib`` that
    agv_laws.fmi_state held (both admitted by the old allow-list) reach os.system:
    getattr(getattr(importlib, "import_module")("os"), "system")(command)."""
    getattr_ = b"cbuiltins\ngetattr\n"
    return (b"\x80\x04" + getattr_ + getattr_ + b"cagv_laws.fmi_state\nimportlib\n" + _s("import_module")
            + b"\x86R" + _s("os") + b"\x85R" + _s("system") + b"\x86R" + _s(command)
            + b"\x85R}.")


def _slave(fmu_dir, name, instance="s"):
    f = FmuFile(str(fmu_dir / name))
    return Slave(instance, f, extraction_for(f))


@pytest.mark.parametrize("name", ["LpcTracker.fmu", "TrajectoryPlanner.fmu", "AgvPlant.fmu"])
def test_a_state_that_would_run_a_command_is_refused_and_runs_nothing(fmu_dir, tmp_path, name):
    """Each payload would create a file if anything in it ran; the FMU refuses every one
    (an error status, a log line saying why) and the file is never made."""
    marker = tmp_path / "ran"
    command = f"touch {marker}"
    cls = Path(name).stem
    head_old = b"agv-cosim FMU state 1\n" + f"{cls} CPython 3.11\n".encode()
    head = fmi_state._TAG + f"{cls}\n".encode()
    payloads = {
        "old header, getattr chain": head_old + _getattr_chain(command),
        "old header, reduce": head_old + pickle.dumps(_Os(command)),
        "header, pickle body": head + pickle.dumps(_Os(command)),
        "header, JSON naming os.system": head + json.dumps(
            {"x": {"object": "os.system", "fields": {"command": command}}}).encode(),
        "header, JSON naming a module attribute": head + json.dumps(
            {"x": {"object": "fmi_state.importlib", "fields": {}}}).encode(),
    }
    for k, (what, data) in enumerate(payloads.items()):
        # pythonfmu 0.7.0 answers every Python exception with fmi2Fatal, after which FMI 2.0
        # allows no further call: one instance a payload (Slave.free then frees nothing)
        s = _slave(fmu_dir, name, f"s{k}")
        try:
            with pytest.raises(FmuCallError):
                s.call("deSerializeFMUstate", data)
            assert "cannot restore this FMU state" in s.log_text(), (what, s.log_text())
            assert not marker.exists(), f"{what}: the payload ran"
        finally:
            s.free()


class _AsBefore(pickle.Unpickler):
    """Unpickles as if agv_laws.fmi_state still held ``importlib`` (before 0.2.0)."""

    def find_class(self, module, name):
        if (module, name) == ("agv_laws.fmi_state", "importlib"):
            return importlib
        return super().find_class(module, name)


def test_the_payload_is_real(tmp_path):
    """Unpickled where agv_laws.fmi_state held importlib, the chain runs its command, so
    the refusals above refuse something real."""
    marker = tmp_path / "ran"
    _AsBefore(io.BytesIO(_getattr_chain(f"touch {marker}"))).load()
    assert marker.exists()


@pytest.mark.parametrize("name", PYTHON)
def test_every_state_is_plain_tagged_data(fmu_dir, name):
    """The bytes of a state after 200 steps are the header and JSON whose every object is
    one of the four tagged forms (no other way to name anything), then the fixed-parameter
    guard's trailer of one phase byte (sources/c/hosts/pythonfmu_guard.c), where built."""
    s = _slave(fmu_dir, name)
    try:
        s.call("setupExperiment", None, 0.0)
        s.call("enterInitializationMode")
        s.call("exitInitializationMode")
        s.initialized = True
        for k in range(200):
            s.call("doStep", k * 1e-3, 1e-3)
        data = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
    finally:
        s.free()
    trailer = b"\nagv-cosim guard phase "  # the guard's phase byte after it (guard.py)
    if data[-len(trailer) - 1:-1] == trailer:
        data = data[:-len(trailer) - 1]
    head, cls, body = data.split(b"\n", 2)
    assert head + b"\n" == fmi_state._TAG and cls.decode() == Path(name).stem
    forms = {frozenset({"tuple"}), frozenset({"object", "fields"}), frozenset({"curve"}),
             frozenset({"shape_function"})}

    def walk(v, top=False):
        if isinstance(v, list):
            for x in v:
                walk(x)
        elif isinstance(v, dict):
            if not top:
                assert frozenset(v) in forms, v
                if "object" in v:
                    assert v["object"] in fmi_state.CLASSES
                    v = v["fields"]
            for x in v.values():
                walk(x)
        else:
            assert v is None or isinstance(v, (bool, int, float, str))

    walk(json.loads(body), top=True)


def test_the_codec_imports_nothing_that_runs_code():
    """fmi_state imports neither pickle, marshal nor importlib (the ways code came in)."""
    tree = ast.parse((ROOT / "sources" / "agv_laws" / "fmi_state.py").read_text())
    names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
             for a in n.names}
    names |= {n.module.split(".")[0] for n in ast.walk(tree)
              if isinstance(n, ast.ImportFrom) and n.module}
    assert not names & {"pickle", "marshal", "importlib", "types", "builtins"}, names


# --- the codec directly: one refusal per way of crafting a body --------------------------


def _decode(body):
    data = fmi_state._TAG + b"TrajectoryPlanner\n" + (
        body if isinstance(body, bytes) else json.dumps(body).encode())
    return fmi_state.fmu_state_from_bytes(TrajectoryPlanner, data)


def _nested(depth):
    v = 0.0
    for _ in range(depth):
        v = [v]
    return v


CRAFTED = [
    ({"x": {"object": "builtins.getattr", "fields": {}}}, "is not a law class"),
    ({"x": {"object": "control.PiController", "fields": {"__class__": 1}}}, "is not a field"),
    ({"x": {"object": "control.PiController", "fields": {"step": 1.0}}}, "is not a field"),
    ({"x": {"object": "plant.PlantParams", "fields": {"nope": 1.0}}}, "wrong fields"),
    ({"x": {"eval": "1"}}, "is not a state value"),
    ({"x": {"tuple": [1], "extra": 2}}, "is not a state value"),
    ({"x": {"curve": ["spiral", [1.0], 128, 8]}}, "is not a curve"),
    ({"x": {"curve": ["circle", [float("inf")], 128, 8]}}, "finite parameters"),
    ({"x": {"curve": ["circle", ["0.7"], 128, 8]}}, "finite parameters"),
    ({"x": {"curve": ["circle", [0.7], 10 ** 9, 8]}}, "segments"),
    ({"x": {"curve": ["circle", [0.7, 1.0], 128, 8]}}, "wrong parameters"),
    ({"x": {"shape_function": ["circle", [0.7], "__init__"]}}, "is not a shape function"),
    ({"x": _nested(100)}, "nested deeper"),
    (b"[1, 2]", "not an object"),
    (b"{\"x\": ", "Expecting value"),
    (b"\xff\xfe", "codec can't decode"),
    (b"1" * (fmi_state.MAX_BYTES + 1), "more than the"),
]


@pytest.mark.parametrize("body, message", CRAFTED, ids=[m for _, m in CRAFTED])
def test_crafted_bodies_are_refused_by_name(body, message):
    with pytest.raises(ValueError, match="cannot restore this FMU state into TrajectoryPlanner") as e:
        _decode(body)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_a_state_of_another_fmu_or_format_is_refused():
    for data, message in ((fmi_state._TAG + b"AgvPlant\n{}", "a state of AgvPlant"),
                          (b"agv-cosim FMU state 1\nTrajectoryPlanner CPython 3.11\n", "pickle format"),
                          (b"GIF89a", "not an agv-cosim FMU state")):
        with pytest.raises(ValueError, match=message):
            fmi_state.fmu_state_from_bytes(TrajectoryPlanner, data)


def _planner():
    p = TrajectoryPlanner(instance_name="p", resources=".")
    p.setup_experiment(0.0, None, None)
    p.enter_initialization_mode()
    p.exit_initialization_mode()
    for k in range(20):
        p.do_step(k * 1e-3, 1e-3)
    return p


def test_a_restored_state_must_match_the_instance():
    """A genuine body with an attribute removed, added or of another type is refused by
    set_fmu_state (the restore) before anything of it is used; the genuine one restores."""
    p = _planner()
    state = p._get_fmu_state()
    for change, message in ((lambda s: s.pop("V_amp"), "V_amp"),
                            (lambda s: s.update(do_step=1.0), "do_step"),
                            (lambda s: s.update(V_amp="1"), "V_amp is a str"),
                            (lambda s: s.update(_initialised=1), "not a boolean")):
        bad = dict(state)
        change(bad)
        with pytest.raises(ValueError, match=message):
            p._set_fmu_state(bad)
    restored = fmi_state.fmu_state_from_bytes(type(p), fmi_state.fmu_state_to_bytes(type(p), state))
    p._set_fmu_state(restored)
    assert p._sensor.path is p._path  # one curve, as saved
    assert p._path.cum == _planner()._path.cum  # rebuilt from its parameters: the same tables
