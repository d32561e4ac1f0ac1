"""GA fitness functions (44) and (19), and the one-simulation evaluation a worker runs.

Both sums of the paper are read as time-weighted by the communication step
``h`` (the samples are t_i = h, 2h, ..., t_end), the way the tracking metrics
(45)-(49) are:

(44) guidance fitness of the PID tracker, ``e_MAX = 0.40 m``:
    track lost at t_i (|e(t_i)| > e_MAX)      ->  1 + (T_sim - t_i)/T_sim      (in (1, 2])
    completed (t_i = T_sim, |e| < e_MAX)      ->  sum_i |e(t_i)| h / (T_sim e_MAX) = MAE/e_MAX
  A run that stops early for another reason (diverged, FMU fault) counts as a
  lost track at the time it stopped.

(19) speed fitness of the PI wheel-speed gains:
    f_cv = sum_i |u(t_i) - V_h(t_i)| h / T_sim   [m/s], the mean speed-tracking error.
  The paper prints the sum without ``h``, which would scale with 1/h; it gives no
  rule for a run that does not complete. Here a run that stops early (track lost,
  diverged, fault) gets the (44) penalty ``1 + (T_sim - t_end)/T_sim``, so any
  completed run (f_cv is far below 1 m/s for V_amp = 1 m/s) beats any failed one.

Lower is better for both. ``evaluate`` runs one simulation through
``orchestrator.master.simulate`` (FMI only) and returns the fitness with the
reason the run ended.
"""

import atexit
import hashlib
import os
import shutil
import tempfile

import numpy as np

from .system import E_MAX

KINDS = ("pid", "pi")
# genes of each kind -> the component parameters they set
GENES = {
    "pid": (("Kp", ("tracker",)), ("Ki", ("tracker",)), ("Kd", ("tracker",))),
    "pi": (("Kp", ("pi_left", "pi_right")), ("Ki", ("pi_left", "pi_right"))),
}


def lost_penalty(t_end, t_sim):
    """First row of (44): ``1 + (T_sim - t_i)/T_sim`` for a track lost at ``t_i = t_end``."""
    return 1.0 + (t_sim - t_end) / t_sim


def fitness_44(e, h, t_sim, completed, t_end=None, e_max=E_MAX):
    """(44) from the tracking-error samples ``e`` [m] at t = h, 2h, ... (see module doc)."""
    e = np.asarray(e, dtype=float)
    if t_end is None:
        t_end = len(e) * h
    if not completed or (e.size and not np.all(np.abs(e) <= e_max)):
        return lost_penalty(t_end, t_sim)
    return float(np.sum(np.abs(e)) * h / (t_sim * e_max))


def fitness_19(u, v_h, h, t_sim, completed, t_end=None):
    """(19) from the speed command ``u`` and the drive-unit speed ``V_h`` [m/s] (see module doc)."""
    u = np.asarray(u, dtype=float)
    v_h = np.asarray(v_h, dtype=float)
    if t_end is None:
        t_end = len(u) * h
    if not completed:
        return lost_penalty(t_end, t_sim)
    return float(np.sum(np.abs(u - v_h)) * h / t_sim)


def set_genes(system, kind, genes):
    """Write the gene values into the component parameters of ``system`` (in place)."""
    for (name, comps), value in zip(GENES[kind], genes):
        for comp in comps:
            system.components[comp].parameters[name] = float(value)


def run_fitness(system, kind):
    """Simulate ``system`` once; return ``(fitness, reason, t_end)``."""
    from .master import InitError, simulate
    try:
        result = simulate(system, record=True)
    except InitError:  # an FMU refused the gains: as bad as losing the track at t = 0
        return lost_penalty(0.0, system.stop), "init_error", 0.0
    if result.reason == "interrupted":
        raise KeyboardInterrupt
    if kind == "pid":
        f = fitness_44(result.column("tracker.e"), system.step, system.stop,
                       result.completed, result.t_end)
    else:
        f = fitness_19(result.column("tracker.u"), result.column("plant.V_h"), system.step,
                       system.stop, result.completed, result.t_end)
    return f, result.reason, result.t_end


# --- FMU files shipped through Dask -------------------------------------------------------

def pack_fmus(system):
    """Read the system's FMU files: returns ``(system_with_keys, blobs)``.

    ``blobs`` maps a key (``"<sha256-prefix>-<file name>"``) to the file's bytes; the
    returned copy of the system names each FMU by its key, so a worker with no access
    to this machine's files can rebuild it with ``unpack_fmus``.
    """
    shipped = system.copy()
    blobs, keys = {}, {}
    for comp in shipped.components.values():
        path = os.path.abspath(comp.fmu)
        if path not in keys:
            with open(path, "rb") as f:
                data = f.read()
            key = f"{hashlib.sha256(data).hexdigest()[:16]}-{os.path.basename(path)}"
            keys[path] = key
            blobs[key] = data
        comp.fmu = keys[path]
    return shipped, blobs


def _store():
    """Per-process store of written FMU directories: on the Dask worker object when in one."""
    try:
        from distributed import get_worker
        worker = get_worker()
    except (ImportError, ValueError):
        worker = None
    holder = worker if worker is not None else _store
    if not hasattr(holder, "_agv_fmu_dirs"):
        holder._agv_fmu_dirs = {}
    return holder._agv_fmu_dirs


def unpack_fmus(shipped, blobs):
    """A copy of ``shipped`` whose FMU keys point to files written in a private temp dir.

    Each distinct set of FMU files is written once per worker process and removed
    when the process exits.
    """
    store = _store()
    ident = hashlib.sha256("\n".join(sorted(blobs)).encode()).hexdigest()
    d = store.get(ident)
    if d is None or not os.path.isdir(d):
        d = tempfile.mkdtemp(prefix="agv-fmus-")
        atexit.register(shutil.rmtree, d, True)
        for key, data in blobs.items():
            tmp = os.path.join(d, f".{key}.part")
            with open(tmp, "wb") as f:
                f.write(data)
            os.replace(tmp, os.path.join(d, key))
        store[ident] = d
    system = shipped.copy()
    for comp in system.components.values():
        comp.fmu = os.path.join(d, comp.fmu)
    return system


def evaluate(shipped, blobs, kind, genes):
    """The Dask task: one simulation with ``genes``; returns ``(fitness, reason, t_end)``."""
    system = unpack_fmus(shipped, blobs)
    set_genes(system, kind, genes)
    return run_fitness(system, kind)
