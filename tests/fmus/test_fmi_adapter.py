"""The FMU adapters' fast fmi2GetReal/fmi2SetReal (sources/agv_laws/fmi_adapter.py), and
the declaration of each ``Var`` kind in both FMI versions (agv_laws.interface.DECLARATIONS).

A unit test on the adapter in-process (the FMUs run the same code through pythonfmu's C++
wrapper, tested end to end everywhere else). Every answer of the fast path is compared with
pythonfmu's own ``Fmi2Slave.get_real`` on the same instance: the independent route.
"""


import pytest
from pythonfmu import Fmi2Slave

from agv_laws.fmi_adapter import (INPUT, LOCAL, OUTPUT, PARAMETER, Var, fast_get_real, fast_set_real, register,
                                  tuple_outputs)
from agv_laws.interface import declaration


class Probe(Fmi2Slave):
    get_real = fast_get_real
    set_real = fast_set_real

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 2.0
        self.n = 3
        self.a = self.b = self.c = 0.0
        self.y1 = self.y2 = 0.0
        register(self, (Var("k", PARAMETER, "1", "gain"), Var("n", PARAMETER, "1", "count"),
                        Var("a", INPUT, "m", "a"), Var("b", INPUT, "m", "b"),
                        Var("c", INPUT, "m", "c"), Var("y1", OUTPUT, "m", "k*a"),
                        Var("y2", OUTPUT, "m", "b+c")))

    def do_step(self, t, h):
        self.y1 = self.k * self.a
        self.y2 = self.b + self.c
        return True


def instance(cls):
    """An in-process instance of slave class ``cls`` with ``vr``: name -> value reference."""
    p = cls(instance_name=cls.__name__, resources=".", logger=None)
    p.vr = {v.name: v.value_reference for v in p.vars.values()}
    return p


@pytest.fixture
def probe():
    return instance(Probe)


def reference(p, names):
    return Fmi2Slave.get_real(p, [p.vr[n] for n in names])


def test_repeated_list_is_specialised_and_reads_live_values(probe):
    ins = [probe.vr[n] for n in ("a", "b", "c")]
    outs = [probe.vr[n] for n in ("y1", "y2")]
    for step in range(3):  # the master's pattern: same lists every step, new values
        probe.set_real(list(ins), [1.0 + step, 2.0, 0.5 * step])
        probe.do_step(0.0, 1e-3)
        assert probe.get_real(list(outs)) == reference(probe, ["y1", "y2"])
        assert probe.get_real(list(outs)) == [2.0 * (1.0 + step), 2.0 + 0.5 * step]
    # after the first call each accessor is the instance's own closure
    assert "get_real" in probe.__dict__ and "set_real" in probe.__dict__


def test_other_lists_after_the_first_still_answer_correctly(probe):
    probe.set_real([probe.vr["a"], probe.vr["b"], probe.vr["c"]], [1.0, 2.0, 3.0])
    probe.do_step(0.0, 1e-3)
    assert probe.get_real([probe.vr["y1"], probe.vr["y2"]]) == [2.0, 5.0]
    for names in (["y2"], ["y2", "y1"], ["a", "y1", "c"], ["k"]):
        assert probe.get_real([probe.vr[n] for n in names]) == reference(probe, names)
    probe.set_real([probe.vr["c"], probe.vr["a"]], [10.0, -1.0])  # another list, reordered
    assert (probe.a, probe.b, probe.c) == (-1.0, 2.0, 10.0)
    probe.set_real([probe.vr["b"]], [7.0])
    assert probe.get_real([probe.vr["b"], probe.vr["c"]]) == [7.0, 10.0]


def test_errors_are_those_of_pythonfmu(probe):
    probe.get_real([probe.vr["y1"]])  # specialise first: the closure must not hide errors
    with pytest.raises(TypeError, match=r"valueReference=\d+ is not of type Real"):
        probe.get_real([probe.vr["n"]])
    with pytest.raises(KeyError):
        probe.get_real([999])
    with pytest.raises(KeyError):
        probe.set_real([999], [1.0])


@tuple_outputs(("y1", "y2"))
class TupleProbe(Fmi2Slave):
    """Probe with its outputs in one tuple (agv_laws.fmi_adapter.tuple_outputs)."""
    get_real = fast_get_real
    set_real = fast_set_real

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a = 0.0
        self._y = (0.0, 0.0)
        register(self, (Var("a", INPUT, "m", "a"), Var("y1", OUTPUT, "m", "a"),
                        Var("y2", OUTPUT, "m", "2a")))

    def do_step(self, t, h):
        self._y = (self.a, 2.0 * self.a)
        return True


@pytest.fixture
def tprobe():
    return instance(TupleProbe)


def test_tuple_outputs_answer_every_request_like_pythonfmu(tprobe):
    p, vr = tprobe, tprobe.vr
    full = [vr["y1"], vr["y2"]]
    for a in (1.5, -2.0):
        p.set_real([vr["a"]], [a])
        p.do_step(0.0, 1e-3)
        assert p.get_real(list(full)) == [a, 2.0 * a] == Fmi2Slave.get_real(p, full)
        # other lists (reordered, partial, mixed with an input) take pythonfmu's path
        for names in (["y2", "y1"], ["y2"], ["a", "y1"]):
            refs = [vr[n] for n in names]
            assert p.get_real(refs) == Fmi2Slave.get_real(p, refs)
        assert (p.y1, p.y2) == (a, 2.0 * a)  # properties of the tuple


def test_tuple_output_start_values_can_be_set_before_initialisation(tprobe):
    # FMI 2.0 lets a host set outputs with initial="exact" before initialisation
    p, vr = tprobe, tprobe.vr
    p.set_real([vr["y2"]], [7.0])
    assert p._y == (0.0, 7.0) and p.get_real([vr["y1"], vr["y2"]]) == [0.0, 7.0]


# The declarations both versions must write (the FMI 2.0 and 3.0 model descriptions of every
# FMU before the table agv_laws.interface.DECLARATIONS replaced the two adapters' own chains):
# name -> (causality, variability, initial; None: not declared)
DECLARED = {"k": ("parameter", "fixed", None), "n": ("parameter", "fixed", None),
            "a": ("input", "continuous", None), "y1": ("output", "continuous", "exact"),
            "y2": ("output", "continuous", "calculated"), "s": ("local", "continuous", "exact")}
KINDS = (Var("k", PARAMETER, "1", "gain"), Var("n", PARAMETER, "1", "count"), Var("a", INPUT, "m", "a"),
         Var("y1", OUTPUT, "m", "y1"), Var("y2", OUTPUT, "m", "y2"), Var("s", LOCAL, "m", "s"))


def _declared(base):
    class Kinds(base):
        INITIAL_OUTPUTS = {"y2": None}

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.k, self.n, self.a, self.y1, self.y2, self.s = 2.0, 3, 0.0, 0.0, 0.0, 0.0
            register(self, KINDS)

        def do_step(self, t, h):
            return True
    p = Kinds(instance_name="kinds", resources=".", logger=None)
    return {v.name: (type(v).__name__, v.causality.name, v.variability.name,
                     v.initial.name if v.initial is not None else None)
            for v in p.vars.values() if v.name != "time"}


def test_both_versions_declare_each_kind_from_the_one_table():
    """FMI 2.0 (pythonfmu) and FMI 3.0 (pythonfmu3, through the same ``register``) give
    every kind the same causality, variability and initial, and the types of their version."""
    from pythonfmu3 import Fmi3Slave
    two, three = _declared(Fmi2Slave), _declared(Fmi3Slave)
    assert {n: d[1:] for n, d in two.items()} == DECLARED
    assert {n: d[1:] for n, d in three.items()} == DECLARED
    assert {n: d[0] for n, d in two.items()} == {"k": "XsdReal", "n": "Integer", "a": "Real",
                                                 "y1": "Real", "y2": "Real", "s": "Real"}
    assert {n: d[0] for n, d in three.items()} == {"k": "Float64", "n": "Int32", "a": "Float64",
                                                   "y1": "Float64", "y2": "Float64", "s": "Float64"}


def test_an_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="unknown variable kind 'state' for x"):
        declaration(Var("x", "state", "m", "x"))
