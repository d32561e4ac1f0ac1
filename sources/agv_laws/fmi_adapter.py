"""Declarative registration of FMU variables for the pythonfmu adapters.

Each FMU class declares its interface as a tuple of ``Var`` rows at the top of
its file; ``register(slave, interface)`` turns them into pythonfmu variables
with causality, variability, ``initial`` and the unit in the description, so
that ``fmpy.validation.validate_fmu`` reports no problems.
"""

from collections import namedtuple

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Variability, Integer, Real

Var = namedtuple("Var", "name kind unit text")

_XSD_SPECIAL = {"inf": "INF", "-inf": "-INF", "nan": "NaN"}


class XsdReal(Real):
    """Real whose non-finite start values are written as xs:double spells them (INF, -INF).

    pythonfmu writes ``inf``, which the FMI schema rejects; "no limit" parameters
    such as ``gamma_max`` default to +INF.
    """

    def to_xml(self):
        parent = super().to_xml()
        for child in parent.iter("Real"):
            start = child.get("start")
            if start in _XSD_SPECIAL:
                child.set("start", _XSD_SPECIAL[start])
        return parent

PARAMETER = "parameter"
INPUT = "input"
OUTPUT = "output"
LOCAL = "local"


def register(slave, interface):
    """Register every ``Var`` of ``interface`` on ``slave``; the start value is the attribute."""
    for v in interface:
        desc = f"{v.text} [{v.unit}]"
        if v.kind == PARAMETER:
            cls = Integer if isinstance(getattr(slave, v.name), int) else XsdReal
            var = cls(v.name, causality=Fmi2Causality.parameter,
                      variability=Fmi2Variability.fixed, description=desc)
        elif v.kind == INPUT:
            var = Real(v.name, causality=Fmi2Causality.input,
                       variability=Fmi2Variability.continuous, description=desc)
        elif v.kind == OUTPUT:
            var = Real(v.name, causality=Fmi2Causality.output,
                       variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact,
                       description=desc)
        elif v.kind == LOCAL:
            var = Real(v.name, causality=Fmi2Causality.local,
                       variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact,
                       description=desc)
        else:
            raise ValueError(f"unknown variable kind {v.kind!r} for {v.name}")
        slave.register_variable(var)


def set_outputs(slave, values):
    """Copy a name -> value mapping onto the slave's output attributes."""
    for name, value in values.items():
        setattr(slave, name, value)
