"""FMU state and fixed parameters of every FMU, pythonfmu and native (issue #19, points 1-2).

State: save at a step, run on, restore (the same handle, and from the serialised bytes into a
fresh instance of the same FMU), run the same inputs again: the continuation must be bitwise
the first one (same doubles: the state is the whole state, nothing recomputed). Fixed
parameters: a write after initialisation is refused with fmi2Error and a log line naming the
parameter, and the FMU keeps computing with its value (native: the runtime's check; pythonfmu:
the guard in front of pythonfmu's binary, orchestrator/building/guard.py, since pythonfmu 0.7.0
would answer fmi2Fatal).
"""

import random
import struct

import pytest
from fmpy import read_model_description

from orchestrator.cosim.fmi import FmuCallError, FmuFile, Slave, extraction_for
from orchestrator.cosim.system import NATIVE_TWINS

PYTHON = sorted(NATIVE_TWINS)
NATIVE = sorted(NATIVE_TWINS.values())
H = 1e-3  # [s] communication step


def _slave(fmu_dir, name, instance="s"):
    f = FmuFile(str(fmu_dir / name))
    return Slave(instance, f, extraction_for(f))


def _variables(fmu_dir, name):
    md = read_model_description(str(fmu_dir / name))
    return md, {c: [v for v in md.modelVariables if v.causality == c]
                for c in ("parameter", "input", "output")}


def _init(s, start=0.0):
    s.call("setupExperiment", None, start)
    s.call("enterInitializationMode")
    s.call("exitInitializationMode")
    s.initialized = True


def _bits(values):
    return struct.pack(f"<{len(values)}d", *values)  # bitwise: -0.0 != 0.0, NaN == NaN


def _run(s, inputs, outputs, t0, n, seed):
    """n steps from t0 with seeded random inputs in [-1, 1]; the outputs' bits."""
    rng = random.Random(seed)
    vin = [v.valueReference for v in inputs]
    vout = [v.valueReference for v in outputs]
    out = []
    for k in range(n):
        if vin:
            s.fmu.setReal(vin, [rng.uniform(-1.0, 1.0) for _ in vin])
        s.call("doStep", t0 + k * H, H)
        out.append(_bits(s.fmu.getReal(vout)))
    return out


@pytest.mark.parametrize("name", PYTHON + NATIVE)
def test_state_round_trip_is_bitwise(fmu_dir, name):
    md, var = _variables(fmu_dir, name)
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    a = _slave(fmu_dir, name, "a")
    b = None
    try:
        _init(a)
        _run(a, var["input"], var["output"], 0.0, 150, seed=1)
        state = a.fmu.getFMUstate()
        data = a.fmu.serializeFMUstate(state)
        first = _run(a, var["input"], var["output"], 0.15, 200, seed=2)
        for _ in range(2):  # one state, restored twice
            a.fmu.setFMUstate(state)
            assert _run(a, var["input"], var["output"], 0.15, 200, seed=2) == first
        a.fmu.freeFMUstate(state)
        b = _slave(fmu_dir, name, "b")  # fresh, never initialised: the state brings it all
        restored = b.fmu.deSerializeFMUstate(data)
        b.fmu.setFMUstate(restored)
        b.fmu.freeFMUstate(restored)
        b.initialized = True
        assert _run(b, var["input"], var["output"], 0.15, 200, seed=2) == first
    finally:
        a.free()
        if b is not None:
            b.free()


@pytest.mark.parametrize("name", ["PiSpeedController.fmu", "PiSpeedControllerC.fmu"])
def test_pi_restore_continues_from_the_saved_integral(fmu_dir, name):
    """The issue's case: v_ref = 1, v = 0, Kp = 100, Ki = 1000: M(t) = Kp + Ki*t (16), 1100 N.m
    at 1 s; saved there, run to 2 s (2100), restored: the next step is Kp + Ki*1.001 = 1101
    (hand-derived; 1e-9 relative: 1000 additions of 1e-3 round, the closed form does not)."""
    _, var = _variables(fmu_dir, name)
    vr = {v.name: v.valueReference for c in var.values() for v in c}
    s = _slave(fmu_dir, name)
    try:
        _init(s)
        s.fmu.setReal([vr["v_ref"], vr["v"]], [1.0, 0.0])
        for k in range(1000):
            s.call("doStep", k * H, H)
        assert s.fmu.getReal([vr["M"]])[0] == pytest.approx(1100.0, rel=1e-9)
        state = s.fmu.getFMUstate()
        for k in range(1000, 2000):
            s.call("doStep", k * H, H)
        assert s.fmu.getReal([vr["M"]])[0] == pytest.approx(2100.0, rel=1e-9)
        s.fmu.setFMUstate(state)
        s.call("doStep", 1.0, H)
        assert s.fmu.getReal([vr["M"]])[0] == pytest.approx(1101.0, rel=1e-9)
        s.fmu.freeFMUstate(state)
    finally:
        s.free()


def test_native_refuses_a_state_of_another_fmu(fmu_dir):
    a = _slave(fmu_dir, "PiSpeedControllerC.fmu", "a")
    b = _slave(fmu_dir, "PidTrackerC.fmu", "b")
    try:
        data = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        with pytest.raises(Exception):
            b.fmu.deSerializeFMUstate(data)
        assert "state is of another FMU" in b.log_text()
        with pytest.raises(Exception):
            b.fmu.deSerializeFMUstate(data[:-1])
    finally:
        a.free()
        b.free()


def _fixed_parameters(fmu_dir, name):
    md, var = _variables(fmu_dir, name)
    return [v for v in var["parameter"] if v.variability == "fixed"]


@pytest.mark.parametrize("name", PYTHON + NATIVE)
def test_refuses_fixed_parameters_after_initialisation(fmu_dir, name):
    """Every fixed parameter: fmi2Error and a log line naming it, the value kept, and the
    outputs of the next steps bitwise those of an instance that never got the write."""
    _, var = _variables(fmu_dir, name)
    s = _slave(fmu_dir, name, "s")
    ref = _slave(fmu_dir, name, "ref")
    try:
        _init(s)
        _init(ref)
        for p in _fixed_parameters(fmu_dir, name):
            setter, getter = ("setInteger", "getInteger") if p.type == "Integer" else ("setReal", "getReal")
            kept = getattr(s.fmu, getter)([p.valueReference])
            with pytest.raises(FmuCallError) as err:
                s.call(setter, [p.valueReference], [kept[0] + 1])
            assert err.value.status == "fmi2Error" and p.name in s.log_text(), s.log_text()
            assert getattr(s.fmu, getter)([p.valueReference]) == kept
            s.failed = False
        assert (_run(s, var["input"], var["output"], 0.0, 50, seed=3)
                == _run(ref, var["input"], var["output"], 0.0, 50, seed=3))
    finally:
        s.free()
        ref.free()


@pytest.mark.parametrize("name", PYTHON)
def test_pythonfmu_takes_fixed_parameters_until_initialisation_ends(fmu_dir, name):
    """The guard refuses by the instance's state, not by the variable: the same write is
    accepted in initialisation mode and refused after it; a state saved in initialisation
    mode and restored brings that mode back (the write is accepted), a state saved after it
    refuses again, and after fmi2Reset the write is accepted."""
    params = _fixed_parameters(fmu_dir, name)
    for p in (params[0], params[-1]):
        s = _slave(fmu_dir, name, "s")
        try:
            setter, getter = ("setInteger", "getInteger") if p.type == "Integer" else ("setReal", "getReal")
            s.call("setupExperiment", None, 0.0)
            s.call("enterInitializationMode")
            value = getattr(s.fmu, getter)([p.valueReference])
            s.call(setter, [p.valueReference], value)  # still initialising: accepted
            early = s.fmu.getFMUstate()
            s.call("exitInitializationMode")
            s.initialized = True
            late = s.fmu.getFMUstate()
            with pytest.raises(FmuCallError) as err:
                s.call(setter, [p.valueReference], [value[0] + 1])
            assert err.value.status == "fmi2Error" and p.name in s.log_text()
            s.failed = False
            s.fmu.setFMUstate(early)
            s.call(setter, [p.valueReference], value)  # initialising again: accepted
            s.fmu.setFMUstate(late)
            with pytest.raises(FmuCallError) as err:
                s.call(setter, [p.valueReference], [value[0] + 1])
            assert err.value.status == "fmi2Error"
            s.failed = False
            assert getattr(s.fmu, getter)([p.valueReference]) == value
            s.fmu.freeFMUstate(early)
            s.fmu.freeFMUstate(late)
            s.call("reset")  # instantiated again (what the warm pool does): accepted
            s.call(setter, [p.valueReference], value)
            s.initialized = False
        finally:
            s.free()


# ---- issue #30, item 15: a restored native state has every field checked -----------------

_TAG = b"agv-cosim FMU state 1\n"


class _NativeState:
    """The serialised state of a native twin (sources/c/agv_fmu.c), field by field: the
    header (tag, GUID, size), then the snapshot: r[N] doubles and i[N] ints by value
    reference, the start time, the phase, the model's size, the model's State (last)."""

    def __init__(self, data, md):
        self.data = bytearray(data)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.n = max(self.vr.values()) + 1
        self.head = len(_TAG) + len(md.guid) + 8
        assert self.data.startswith(_TAG)
        start = self.head + (12 * self.n + 7) // 8 * 8
        self.phase_at = start + 8
        (self.size,) = struct.unpack_from("<Q", self.data, start + 16)  # the model's State
        assert len(self.data) == start + 24 + self.size

    def real(self, name, value):
        struct.pack_into("<d", self.data, self.head + 8 * self.vr[name], value)

    def integer(self, name, value):
        struct.pack_into("<i", self.data, self.head + 8 * self.n + 4 * self.vr[name], value)

    def model(self, offset, fmt, *values):
        """Write struct format ``fmt`` at byte ``offset`` of the model's State."""
        struct.pack_into("<" + fmt, self.data, len(self.data) - self.size + offset, *values)


# (FMU, the corruption, the text the refusal must name)
_BAD_FIELDS = [
    # the case: n % every on the next step was SIGFPE
    ("PoseSensorC.fmu", lambda s: s.model(0, "qq", -2**63, -1), "field n (steps done) is -9223372036854775808"),
    ("PoseSensorC.fmu", lambda s: s.model(0, "qq", 5, -1), "field every"),
    ("PoseSensorC.fmu", lambda s: s.model(0, "qq", 5, 0), "field every"),
    ("PoseSensorC.fmu", lambda s: s.real("T_s", -1.0), "T_s must be finite and >= 0"),
    ("PidTrackerC.fmu", lambda s: s.integer("error_signal", 7), "error_signal must be one of [1, 2]"),
    ("PidTrackerC.fmu", lambda s: s.model(16, "i", 2), "field has_previous is 2"),
    ("PidTrackerC.fmu", lambda s: s.model(20, "i", 1), "field guidance is 1"),
    ("TrajectoryPlannerC.fmu", lambda s: s.integer("curve", 9), "curve must be one of [1, 2, 3]"),
    ("TrajectoryPlannerC.fmu", lambda s: s.model(0, "i", -5), "field curve is -5"),
    ("TrajectoryPlannerC.fmu", lambda s: s.model(8, "d", float("nan")), "fields a, b are nan"),
    ("TrajectoryPlannerC.fmu", lambda s: s.model(24 + 8 * 3, "d", 7.0), "field knots[3]"),
    ("LpcTricycleTrackerC.fmu", lambda s: s.integer("speed_form", 0), "speed_form must be one of [1, 2]"),
    ("LpcTricycleTrackerC.fmu", lambda s: s.model(0, "i", 3), "field unused is 3"),
    ("AgvPlantC.fmu", lambda s: s.real("m", -1.0), "m must be finite and > 0 kg"),
    ("AgvPlantC.fmu", lambda s: s.model(0, "d", 9.0), "field half is 9.0"),
    # Model Exchange's mode (FMI 3.0 only; in the padding of the State before x): 0 here
    ("AgvPlantC.fmu", lambda s: s.model(172, "i", 1), "field at_stop is 1 in a co-simulation instance"),
    ("PiSpeedControllerC.fmu", lambda s: s.real("Kp", float("inf")), "Kp must be finite"),
    ("InverseKinematicsC.fmu", lambda s: s.real("L_h", 0.0), "L_h must be finite and > 0"),
    ("LpcTrackerC.fmu", lambda s: s.real("a", 0.0), "a must be finite and > 0"),
    ("PurePursuitTrackerC.fmu", lambda s: s.real("L_ahead", -1.0), "L_ahead must be finite and > 0"),
    ("StanleyTrackerC.fmu", lambda s: s.real("delta_max", 2.0), "delta_max must be in (0, 1.5707963267948966) rad"),
    ("StanleyTrackerC.fmu", lambda s: s.model(0, "i", -1), "field unused is -1"),
    # the runtime's own fields (agv_fmu.c, check_snapshot)
    ("PiSpeedControllerC.fmu", lambda s: struct.pack_into("<i", s.data, s.phase_at, 9), "phase is 9"),
    ("PiSpeedControllerC.fmu", lambda s: struct.pack_into("<d", s.data, s.phase_at - 8, float("nan")),
     "start time is not finite"),
]


@pytest.mark.parametrize("name,corrupt,text", _BAD_FIELDS,
                         ids=[f"{n[:-4]}-{t.split()[1] if t.startswith('field') else t.split()[0]}"
                              for n, _, t in _BAD_FIELDS])
def test_native_refuses_a_restored_state_with_a_field_out_of_range(fmu_dir, name, corrupt, text):
    """Genuine header, GUID and size, one field out of its range: fmi2DeSerializeFMUstate
    answers fmi2Error with a line naming the field (the runtime's check and the model's
    restored(), sources/c/agv_fmu.h); the instance lives on: the genuine bytes restore and
    step as before."""
    md, var = _variables(fmu_dir, name)
    s = _slave(fmu_dir, name)
    try:
        _init(s)
        _run(s, var["input"], var["output"], 0.0, 20, seed=4)
        good = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
        state = _NativeState(good, md)
        corrupt(state)
        assert bytes(state.data) != good and len(state.data) == len(good)
        with pytest.raises(FmuCallError) as err:
            s.call("deSerializeFMUstate", bytes(state.data))
        assert err.value.status == "fmi2Error"
        assert "fmi2DeSerializeFMUstate: refused, the state's" in s.log_text() and text in s.log_text(), \
            s.log_text()
        s.failed = False
        first = _run(s, var["input"], var["output"], 0.02, 5, seed=5)
        restored = s.fmu.deSerializeFMUstate(good)
        s.fmu.setFMUstate(restored)
        assert _run(s, var["input"], var["output"], 0.02, 5, seed=5) == first
    finally:
        s.free()


def test_native_refuses_model_fields_set_before_initialisation(fmu_dir):
    """Before fmi2ExitInitializationMode the model's State is all zero (initialize sets it
    up): a state of that phase with a State byte set is refused."""
    md, _ = _variables(fmu_dir, "PoseSensorC.fmu")
    s = _slave(fmu_dir, "PoseSensorC.fmu")
    try:
        state = _NativeState(s.fmu.serializeFMUstate(s.fmu.getFMUstate()), md)
        state.model(0, "qq", -2**63, -1)
        with pytest.raises(FmuCallError):
            s.call("deSerializeFMUstate", bytes(state.data))
        assert "model fields are set before initialization ended" in s.log_text(), s.log_text()
    finally:
        s.free()


def test_native_length_error_says_which_length(fmu_dir):
    """Issue #30, item 18: a header whose recorded size differs from this FMU's, in bytes of
    the right total length, said '310 bytes, this FMU's state takes 310'."""
    md, _ = _variables(fmu_dir, "PiSpeedControllerC.fmu")
    s = _slave(fmu_dir, "PiSpeedControllerC.fmu")
    try:
        data = bytearray(s.fmu.serializeFMUstate(s.fmu.getFMUstate()))
        at = len(_TAG) + len(md.guid)
        (size,) = struct.unpack_from("<Q", data, at)
        struct.pack_into("<Q", data, at, size + 8)
        with pytest.raises(FmuCallError):
            s.call("deSerializeFMUstate", bytes(data))
        assert s.log_text() == (f"fmi2DeSerializeFMUstate: the state's header records {size + 8} bytes "
                                f"of state, this FMU's state has {size}"), s.log_text()
        with pytest.raises(FmuCallError):
            s.call("deSerializeFMUstate", bytes(data[:-1]))
        assert s.log_text() == (f"fmi2DeSerializeFMUstate: {len(data) - 1} bytes, this FMU's state "
                                f"takes {len(data)}"), s.log_text()
    finally:
        s.free()


# ---- issue #30, item 16: the guarded pythonfmu FMUs answer like the native twins ---------

def _refused(s, function, *args):
    """Call ``function``; it must answer fmi2Error (not fmi2Fatal); the log line."""
    with pytest.raises(FmuCallError) as err:
        s.call(function, *args)
    assert err.value.status == "fmi2Error", (function, err.value)
    s.failed = False
    return s.log_text()


@pytest.mark.parametrize("name", PYTHON + NATIVE)
def test_bad_value_references_are_fmi2error_like_the_native_twins(fmu_dir, name):
    """A wrong-type, unknown, Boolean or String value reference, a NULL array and a write to
    an output after initialisation: fmi2Error with the native runtime's line (pythonfmu
    alone: fmi2Fatal, the instance dead; NULL: a segfault; the output write: accepted); the
    value is kept and the next steps are bitwise those of an instance that got none of it."""
    import ctypes
    md, var = _variables(fmu_dir, name)
    real_vrs = {v.valueReference for v in md.modelVariables if v.type == "Real"}
    out = [v for v in var["output"] if v.initial != "calculated"][-1]
    s = _slave(fmu_dir, name, "s")
    ref = _slave(fmu_dir, name, "ref")
    try:
        _init(s)
        _init(ref)
        n = out.valueReference
        assert n in real_vrs and n not in {v.valueReference for v in md.modelVariables if v.type != "Real"}
        unknown = 10**6
        one = (ctypes.c_double * 1)(0.0)
        expected = [
            (("setInteger", [n], [1]), f"fmi2SetInteger: no Integer variable with value reference {n}"),
            (("getInteger", [n]), f"fmi2GetInteger: no Integer variable with value reference {n}"),
            (("setReal", [unknown], [1.0]), f"fmi2SetReal: no Real variable with value reference {unknown}"),
            (("getReal", [unknown]), f"fmi2GetReal: no Real variable with value reference {unknown}"),
            (("setBoolean", [0], [True]), "fmi2SetBoolean: this FMU has no variables of that type"),
            (("getBoolean", [0]), "fmi2GetBoolean: this FMU has no variables of that type"),
            (("setString", [0], ["x"]), "fmi2SetString: this FMU has no variables of that type"),
            (("getString", [0]), "fmi2GetString: this FMU has no variables of that type"),
            (("fmi2SetReal", s.fmu.component, None, 1, one), "fmi2SetReal: NULL argument"),
            (("fmi2GetReal", s.fmu.component, None, 1, one), "fmi2GetReal: NULL argument"),
            (("setReal", [n], [123.0]),
             f"fmi2SetReal: {out.name} is an output; its start value is settable only before "
             "initialization ends"),
        ]
        kept = s.fmu.getReal([n])
        for call, text in expected:
            assert _refused(s, *call) == text, call
        assert s.fmu.getReal([n]) == kept
        assert (_run(s, var["input"], var["output"], 0.0, 30, seed=6)
                == _run(ref, var["input"], var["output"], 0.0, 30, seed=6))
    finally:
        s.free()
        ref.free()


@pytest.mark.parametrize("name", PYTHON + NATIVE)
def test_a_serialised_early_state_brings_its_phase_back(fmu_dir, name):
    """A state taken before initialisation, serialised and restored (into the same or a
    fresh instance) in initialisation mode: a write to a fixed parameter is legal and
    accepted (the guard refused it: it took every deserialised state as one after
    initialisation); a state taken after initialisation restored the same way refuses it."""
    p = _fixed_parameters(fmu_dir, name)[0]
    setter, getter = ("setInteger", "getInteger") if p.type == "Integer" else ("setReal", "getReal")
    a = _slave(fmu_dir, name, "a")
    b = _slave(fmu_dir, name, "b")
    try:
        early = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        _init(a)
        late = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        for s in (a, b):
            if s is b:
                s.call("setupExperiment", None, 0.0)
                s.call("enterInitializationMode")
            s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(early))
            value = getattr(s.fmu, getter)([p.valueReference])
            s.call(setter, [p.valueReference], value)  # accepted
            s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(late))
            assert "is a fixed parameter" in _refused(s, setter, [p.valueReference], value)
            s.initialized = True
    finally:
        a.free()
        b.free()
