"""Type checks of the configuration keywords: the Python API behaves like the CLI.

The CLI can only pass what its parser made (strings, numbers, ``{name: value}`` tables);
the API can be given anything. :func:`check_keywords` refuses a keyword of the wrong type
with a one-sentence :class:`~orchestrator.errors.ConfigError` naming the keyword, what it
got and what is allowed, before anything is read, built or simulated: a string where a
number belongs (``parameters={"tracker.K": "1.5"}`` is refused, not converted), ``None`` or
a list where a table belongs, an integer where a path belongs (``scenario=5`` would open
file descriptor 5).
"""

import numbers
import os
from collections.abc import Mapping

from orchestrator.defaults import NAME, OPTIONS, PATH, is_number
from orchestrator.errors import ConfigError

# make_system's keywords besides the run settings of OPTIONS, and their kinds (the tables
# parameters, replace and every are checked by _table)
_OTHERS = {"trajectory": NAME, "scenario": PATH, "system": PATH, "fmu_dir": PATH}


def _show(value):
    text = repr(value)
    return (text if len(text) <= 60 else text[:57] + "...") + f" ({type(value).__name__})"


def _table(name, value, check, allowed):
    if value is None:
        return
    if not isinstance(value, Mapping):
        raise ConfigError(f"{name} must be a mapping {allowed}, got {_show(value)}")
    for key, item in value.items():
        if not isinstance(key, str):
            raise ConfigError(f"{name}: keys must be strings {allowed}, got {_show(key)}")
        if not check(item):
            raise ConfigError(f"{name}[{key!r}] must be {allowed.split(': ')[-1].rstrip(')')}, "
                              f"got {_show(item)}")


def check_keywords(**kw):
    """ConfigError unless every keyword of :func:`orchestrator.config.make_system` given in
    ``kw`` (None counts as not given) has an allowed type: the kind of its row of
    :data:`orchestrator.defaults.OPTIONS` for a run setting."""
    kinds = {**_OTHERS, **{o.name: o.kind for o in OPTIONS}}
    for name, kind in kinds.items():
        v = kw.get(name)
        if v is not None and not kind.accepts(v):
            raise ConfigError(f"{name} must be {kind.phrase}, got {_show(v)}")
    _table("parameters", kw.get("parameters"), is_number,
           '({"component.variable": value}: a number)')
    _table("replace", kw.get("replace"), lambda x: isinstance(x, (str, os.PathLike)),
           '({"component": path}: a path to an .fmu file)')
    _table("every", kw.get("every"), lambda x: isinstance(x, numbers.Integral)
           and not isinstance(x, bool), '({"component": n}: an integer)')


def check_run_keywords(loop, progress, build):
    """ConfigError unless :func:`orchestrator.api.simulate`'s own keywords have allowed
    values."""
    if loop not in ("auto", "c", "python"):
        raise ConfigError(f"loop must be 'auto', 'c' or 'python', got {_show(loop)}")
    if progress is not None and not callable(progress):
        raise ConfigError(f"progress must be a callable progress(done, total) or None, "
                          f"got {_show(progress)}")
    if not isinstance(build, bool):
        raise ConfigError(f"build must be True or False, got {_show(build)}")
