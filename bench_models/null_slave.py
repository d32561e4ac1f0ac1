"""Trivial FMU for the FMI-floor benchmark of ``python -m orchestrator bench``.

This file is a template: the bench writes one copy per project FMU, with the class
renamed ``Null<Model>`` and ``VARIABLES`` filled from that FMU's model description
(same names, causalities, types and order, hence the same value references), and
builds it with ``pythonfmu build`` in a subprocess. ``do_step`` does nothing, so a
loop over these FMUs costs exactly the FMI calls: pythonfmu's C++ wrapper plus the
project's fmi2GetReal/fmi2SetReal path (``agv_laws.fmi_adapter``), as in the real FMUs.
The "stock" flavour drops the two ``fast_*`` lines and measures pythonfmu's own path.
"""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real

from agv_laws.fmi_adapter import fast_get_real, fast_set_real

VARIABLES = ()  # (name, causality, type, start) rows; filled in by the bench


class NullSlave(Fmi2Slave):
    author = "agv-cosim bench"
    description = "FMI-floor benchmark: same interface, do_step does nothing"
    get_real = fast_get_real
    set_real = fast_set_real

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, causality, kind, start in VARIABLES:
            setattr(self, name, start)
            if causality == "parameter":
                var = (Integer if kind == "Integer" else Real)(
                    name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
            elif causality == "input":
                var = Real(name, causality=Fmi2Causality.input,
                           variability=Fmi2Variability.continuous)
            else:
                var = Real(name, causality=Fmi2Causality.output,
                           variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact)
            self.register_variable(var)

    def do_step(self, current_time, step_size):
        return True
