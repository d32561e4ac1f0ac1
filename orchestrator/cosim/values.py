"""Parameter values against their FMU variables: what may be set, and as what (the checks
:func:`orchestrator.cosim.system.validate` and the sweeps apply before anything runs)."""

import math
import sys

from orchestrator.errors import ConfigError

TRAJECTORIES = {"circle": 1, "ellipse": 2, "lemniscate": 3}  # planner.curve (cosim.system
# re-exports it; declared here so that check_fixed needs no import of system.py: no cycle)

INT_RANGE = (-2**31, 2**31 - 1)  # fmi2Integer is a 32-bit int


def check_value(comp, var, variable, value):
    """Check a parameter value against the variable's type; return the value to set."""
    where = f"{comp}.{var}"
    if isinstance(value, bool):
        raise ConfigError(f"{where} must be a number, got {value!r}")
    if variable.type == "Integer":
        if isinstance(value, float) and not value.is_integer():
            raise ConfigError(f"{where} is an Integer, got {value!r}")
        if not INT_RANGE[0] <= value <= INT_RANGE[1]:
            raise ConfigError(f"{where} = {value!r} is out of the Integer range "
                              f"[{INT_RANGE[0]}, {INT_RANGE[1]}]")
        return int(value)
    if variable.type != "Real":
        raise ConfigError(f"{where} has type {variable.type}; only Real and Integer can be set")
    x = float(value)
    if math.isnan(x):
        raise ConfigError(f"{where} must be a finite number, got nan")
    start = float(variable.start) if variable.start is not None else 0.0
    # "no limit": a default of +-inf or +-the largest double (the project's FMUs); there
    # +-inf and +-the largest double mean the same, no limit
    no_limit = abs(start) >= sys.float_info.max and (x > 0) == (start > 0)
    if math.isinf(x):
        if not no_limit:
            raise ConfigError(f"{where} must be finite, got {value!r} (inf is allowed only "
                              "where the default is inf or the largest double, meaning no limit)")
        return x
    if abs(x) == sys.float_info.max and no_limit:
        return x
    if abs(x) > 1e15:
        raise ConfigError(f"{where} = {value!r} is out of range (|value| <= 1e15)")
    return x


def check_fixed(system, name, value, what="parameter"):
    """ConfigError if setting ``name`` (``comp.var``) to ``value`` contradicts what the
    system's own choice fixed (``System.fixed``: a curve parameter of the Figure 2 system is
    its trajectory's, and a run or a sweep labelled ``lemniscate`` must run the lemniscate).
    Every setting of a run (``make_system``) and of a sweep's points passes here."""
    if name not in system.fixed:
        return
    trajectory = system.fixed[name]
    fixed = TRAJECTORIES[trajectory]
    if isinstance(value, bool) or value != fixed:
        choices = ", ".join(f"{t} {n}" for t, n in TRAJECTORIES.items())
        raise ConfigError(f"{what} {name} = {value!r} contradicts the trajectory {trajectory} "
                          f"({name} {fixed}): the curve is chosen by the trajectory argument "
                          f"({choices}), not by a setting (a sweep runs one curve: sweep each "
                          "curve on its own)")
