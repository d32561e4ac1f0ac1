"""Warm starts: FMU instances kept initialised between runs, restored from their saved state.

``tune`` and ``studies`` simulate the same system many times with a few parameters changed.
Instantiating and initialising every FMU again for each run costs time (the planner builds
its arc-length tables at initialisation: tens of milliseconds in Python); every FMU of this
project supports FMU state (canGetAndSetFMUstate, its whole state: issue #19), so a run with
``simulate(..., warm=True)`` takes each component from this process's pool instead:

- the pool keeps, per component name, one instance and the FMU state saved right after its
  initialisation, keyed by what that state depends on: the FMU file (path, size, time,
  GUID), the parameter values set before initialisation (bitwise) and the stop time;
- a run whose component has the same key restores that state (fmi2SetFMUstate) in place of
  fmi2Instantiate, fmi2SetupExperiment, the parameter writes and initialisation; a key that
  differs only in the parameters or the stop time (a tuned gene, a sweep's point) resets the
  instance (fmi2Reset) and initialises it again, then saves its new state (so a changed
  component costs an initialisation, not an instantiation, and the others are restored);
  another FMU file frees the entry and instantiates as always;
- an instance whose run failed is dropped (freed unless fmi2Fatal, see ``Slave.free``).

Only an FMU whose model description allows it is pooled (:func:`poolable`, the one check
made before any FMU-state call): it declares ``canGetAndSetFMUstate="true"`` (so its saved
state is its whole state) and not ``canBeInstantiatedOnlyOncePerProcess`` (the pool keeps
an instance alive beside cold runs). Any other FMU, another tool's or a stock pythonfmu FMU
(which declares no state support, and whose ``fmi2GetFMUstate`` saves only its registered
variables, not its private attributes), runs cold within a warm run: instantiated,
initialised and freed each time, as without ``warm``.

The restored state is the whole state, so a warm run gives bitwise the results of a cold
one (tests/fmus/test_warm.py); ``python -m orchestrator bench-warm`` prints the speed-up. The
pool lives in this process (each Dask worker has its own) and is freed at its exit.
"""

import atexit
import os
from dataclasses import dataclass


def poolable(fmu_file):
    """True if the pool may keep an instance of ``fmu_file`` and save and restore its state:
    its model description declares ``canGetAndSetFMUstate`` and not
    ``canBeInstantiatedOnlyOncePerProcess`` (the module docstring). Every FMU-state call of
    the pool is behind this check (:meth:`WarmPool.key` gives None otherwise)."""
    cs = fmu_file.md.coSimulation
    return bool(cs.canGetAndSetFMUstate) and not cs.canBeInstantiatedOnlyOncePerProcess


@dataclass
class _Entry:
    key: tuple
    slave: object
    state: object
    in_use: bool = True


class WarmPool:
    """Initialised instances and their saved states, one per component name."""

    def __init__(self):
        self._entries = {}

    @staticmethod
    def key(fmu_file, values, stop):
        """What an initialised state depends on (see the module docstring); None if
        ``fmu_file`` cannot be pooled (:func:`poolable`): :meth:`take` and :meth:`keep` then
        make no FMU-state call and the instance runs cold."""
        if not poolable(fmu_file):
            return None
        st = os.stat(fmu_file.path)
        params = tuple(sorted((k, type(v).__name__, repr(v)) for k, v in values.items()))
        return (os.path.realpath(fmu_file.path), st.st_size, st.st_mtime_ns, fmu_file.md.guid,
                params, repr(stop))

    def take(self, name, key):
        """The pooled instance of ``name``: restored to its initialised state when ``key``
        matches; reset (``fmi2Reset``) for a new initialisation when only the parameters or
        the stop time differ (``keep`` then saves its new state); else None (an entry of
        another FMU file, or of a ``key`` of None, is freed)."""
        e = self._entries.get(name)
        if e is None or e.in_use:
            return None
        if key is None:  # an FMU that cannot be pooled now has this name
            self._drop(name)
            return None
        s = e.slave
        if e.key != key:
            if e.key[:4] != key[:4] or not self._reset(e):
                self._drop(name)
                return None
            e.in_use = True
            return s
        try:
            s.fmu.setFMUstate(e.state)
        except Exception:
            s.failed = True
            self._drop(name)
            return None
        s.log.clear()
        s.time = 0.0
        s.failed = s.fatal = False
        s.initialized = True
        e.in_use = True
        return s

    @staticmethod
    def _reset(e):
        """Free ``e``'s saved state and reset its instance; True if it is ready for a new
        initialisation (state Instantiated)."""
        try:
            e.slave.fmu.freeFMUstate(e.state)
        except Exception:
            return False
        e.state = None
        return e.slave.reset()

    def keep(self, name, key, slave):
        """Save the state of ``slave`` (just initialised) under ``name``; False if it is not
        pooled (``key`` is None: the FMU cannot be; another run holds that name's entry; or
        the state cannot be saved)."""
        if key is None:
            return False
        e = self._entries.get(name)
        if e is not None and e.slave is not slave:
            if e.in_use:
                return False
            self._drop(name)
            e = None
        try:
            state = slave.fmu.getFMUstate()
        except Exception:
            if e is not None:  # a reset instance whose new state cannot be saved: not pooled
                self._entries.pop(name)
                e.in_use = False
            return False
        self._entries[name] = _Entry(key, slave, state)
        return True

    def owns(self, slave):
        return any(e.slave is slave for e in self._entries.values())

    def release(self, slave):
        """End of a run: the instance returns to the pool, or is dropped if its run failed."""
        for name, e in list(self._entries.items()):
            if e.slave is slave:
                if slave.failed:
                    self._drop(name)
                else:
                    e.in_use = False

    def _drop(self, name):
        e = self._entries.pop(name)
        if not e.slave.fatal and e.state is not None:
            try:
                e.slave.fmu.freeFMUstate(e.state)
            except Exception:
                pass
        e.slave.free()

    def close(self):
        """Free every pooled instance."""
        for name in list(self._entries):
            self._drop(name)


_POOL = []


def pool():
    """This process's pool (created on first use, freed at exit)."""
    if not _POOL:
        _POOL.append(WarmPool())
        atexit.register(_POOL[0].close)
    return _POOL[0]
