"""FMI co-simulation master for AGV trajectory-tracking control.

The public API (docs/api.md)::

    from orchestrator import simulate
    run = simulate("lemniscate")          # what `python -m orchestrator run lemniscate` runs
    run.metrics["MAE"], run["tracker.e"], run.provenance

- :func:`simulate` runs one system and returns a :class:`Run` (columns by name, metrics,
  provenance, ``save()``);
- :func:`sweep` runs a grid of settings (local processes or Dask) and returns a table;
- :func:`make_system` is the configuration layer behind it and behind every command;
- :data:`DEFAULTS` the built-in defaults of the run settings.

The orchestrator knows the FMUs only through FMI: their model descriptions and the FMI 2.0
co-simulation calls. It never imports ``sources/``. Importing this package is cheap: the
names above load their modules on first use.
"""

__version__ = "0.2.0"  # pyproject.toml and CHANGELOG.md say the same
__all__ = ["simulate", "sweep", "make_system", "Run", "DEFAULTS", "ConfigError", "SUPPORTED_PYTHON"]

# The CPython versions (major, minor) the suite passes on and whose runs are compared byte for
# byte (docs/interop.md, "Numbers"); pyproject.toml's requires-python and classifiers say the same.
SUPPORTED_PYTHON = ((3, 11), (3, 12), (3, 13))

_LAZY = {"simulate": "api", "Run": "api", "make_system": "config", "DEFAULTS": "defaults",
         "ConfigError": "errors", "sweep": "tuning.sweep"}


def unsupported_python(implementation=None, version=None):
    """The one-line reason why this interpreter is not supported, or None if it is.

    Parameters
    ----------
    implementation, version : str, tuple, optional
        ``platform.python_implementation()`` and ``sys.version_info`` (the default: this
        interpreter's).
    """
    import platform
    import sys
    implementation = implementation or platform.python_implementation()
    version = tuple(version or sys.version_info)
    if implementation == "CPython" and version[:2] in SUPPORTED_PYTHON:
        return None
    first, last = SUPPORTED_PYTHON[0], SUPPORTED_PYTHON[-1]
    return (f"agv-cosim supports CPython {first[0]}.{first[1]} to {last[0]}.{last[1]}, this is "
            f"{implementation} {'.'.join(str(v) for v in version[:3])} (use another interpreter, "
            f"e.g. python3.{last[1]} -m venv venv)")


def __getattr__(name):
    if name in _LAZY:
        reason = unsupported_python()
        if reason:
            raise ImportError(reason)
        import importlib
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_LAZY))
