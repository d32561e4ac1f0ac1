"""Scenario files: the choices of a run as TOML data (docs/running.md, "Scenario files").

A scenario holds the keys of :data:`orchestrator.defaults.SCENARIO_KEYS`: the trajectory, the
run settings of :data:`orchestrator.defaults.OPTIONS` (among them ``fmus = "native"``, the
FMU set), and the tables ``[parameters.COMP]`` (``variable = number``), ``[replace]``
(``component = "path.fmu"``, relative to the file: the keyword ``replace=``, the CLI's
``--replace``) and ``[every]`` (``component = N``); the tables are the keywords of
:func:`orchestrator.config.make_system`. Anything else is a one-line error naming the key;
values of the wrong type are refused here, before anything is simulated.
"""

import tomllib

from orchestrator.defaults import OPTION, SCENARIO_KEYS
from orchestrator.errors import ConfigError

MAX_TEXT = 80  # characters of a bad value quoted in an error line


def quote(value):
    """``repr(value)``, cut to ``MAX_TEXT`` characters: error lines stay one short line."""
    text = repr(value)
    return text if len(text) <= MAX_TEXT else text[:MAX_TEXT - 5] + " ...)"


def read_toml(path, what, hint=""):
    """Parse the TOML file ``path`` (a regular file of at most ``READ_LIMITS[what]`` bytes,
    read by :func:`orchestrator.bounds.read_bounded`); ConfigError naming ``what`` it is if that
    fails."""
    from orchestrator.bounds import read_bounded
    data = read_bounded(path, what, hint=hint)
    try:
        return tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"{what} {path} is not valid TOML: {first[:MAX_TEXT]}") from None
    except RecursionError:
        raise ConfigError(f"{what} {path} is nested too deeply to be a scenario") from None


def _number(path, key, value, integer=False):
    if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"scenario file {path}: {key} must be {kind}, got {quote(value)}")
    return value


def load_scenario(path):
    """Read a TOML scenario file into a dict with only known keys and checked types."""
    data = read_toml(path, "scenario file")
    unknown = sorted(set(data) - set(SCENARIO_KEYS))
    if unknown:
        raise ConfigError(f"scenario file {path}: unknown key {quote(unknown[0])}; "
                          f"allowed: {', '.join(SCENARIO_KEYS)}")
    if isinstance(data.get("fmus"), dict):
        raise ConfigError(f"scenario file {path}: fmus is the FMU set (\"python\" or "
                          "\"native\"); name component files in a [replace] table "
                          "(component = \"path.fmu\")")
    for key in ("parameters", "replace", "every"):
        if key in data and not isinstance(data[key], dict):
            raise ConfigError(f"scenario file {path}: [{key}] must be a table")
    if "trajectory" in data and not isinstance(data["trajectory"], str):
        raise ConfigError(f"scenario file {path}: trajectory must be a string, "
                          f"got {quote(data['trajectory'])}")
    for key, o in OPTION.items():  # each setting's kind (TOML writes infinity as inf)
        if key in data and not o.kind.accepts(data[key]):
            raise ConfigError(f"scenario file {path}: {key} must be {o.kind.toml}, "
                              f"got {quote(data[key])}")
    for comp, table in data.get("parameters", {}).items():
        if not isinstance(table, dict):
            raise ConfigError(f"scenario file {path}: [parameters.{comp}] must be a table of "
                              "variable = number")
        for var, value in table.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{comp}.{var} must be a number, got {quote(value)}")
    for comp, value in data.get("replace", {}).items():
        if not isinstance(value, str):
            raise ConfigError(f"scenario file {path}: [replace] {comp} must be a path string, "
                              f"got {quote(value)}")
    for comp, value in data.get("every", {}).items():
        _number(path, f"[every] {comp}", value, integer=True)
    return data
