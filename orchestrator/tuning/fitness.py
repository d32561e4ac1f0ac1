"""GA fitness functions (44) and (19), and the one-simulation evaluation a worker runs.

Both sums of the paper are read as time-weighted by the communication step
``h`` (the samples are t_i = h, 2h, ..., t_end), the way the tracking metrics
(45)-(49) are:

(44) guidance fitness of the PID tracker, on the run's error (the signal the track-loss
  test watches: the tracking error to hd(t) or the guidance error) and its ``e_MAX``
  (0.40 m):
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

Lower is better for both. ``run_fitness`` runs one simulation through
``orchestrator.cosim.master.simulate`` (FMI only) and returns the fitness with the
reason the run ended.
"""

import numpy as np

from orchestrator.cosim import master  # master.simulate: looked up at each call
from orchestrator.cosim.system import E_MAX
from orchestrator.tuning.ga import DEFAULT_BOUNDS

# genes of each kind -> the component parameters they set
PI_COMPONENTS = ("pi_left", "pi_right")  # the PI gains are the same in both wheels' PIs


def genes_of(kind, names=None):
    """``((gain, components), ...)`` of a tuning ``kind`` in the order of its bounds
    (:data:`orchestrator.tuning.ga.DEFAULT_BOUNDS`, where each kind's genes are declared, or
    ``names`` for a kind without defaults: a tracker of the user's own): the PI's gains go to
    both wheels' PIs, a tracker's to the tracker (pure pursuit's L_ahead is linked to
    planner.L_ahead)."""
    comps = PI_COMPONENTS if kind == "pi" else ("tracker",)
    return tuple((name, comps) for name in (DEFAULT_BOUNDS[kind] if names is None else names))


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


def set_genes(system, kind, genes, names=None):
    """Write the gene values into the component parameters of ``system`` (in place)."""
    for (name, comps), value in zip(genes_of(kind, names), genes):
        for comp in comps:
            system.components[comp].parameters[name] = float(value)


def run_fitness(system, kind):
    """Simulate ``system`` once; return ``(fitness, reason, t_end)``."""
    try:
        result = master.simulate(system, record=True, warm=True)  # orchestrator.cosim.warm
    except master.InitError:  # an FMU refused the gains: as bad as losing the track at t = 0
        return lost_penalty(0.0, system.stop), "init_error", 0.0
    if result.reason == "interrupted":
        raise KeyboardInterrupt
    if kind != "pi":  # a tracker's gains: (44) on the run's error (the track-loss monitor) and its e_MAX
        comp, var, e_max = system.monitor
        f = fitness_44(result.column(f"{comp}.{var}"), system.step, system.stop,
                       result.completed, result.t_end, e_max)
    else:
        f = fitness_19(result.column("tracker.u"), result.column("plant.V_h"), system.step,
                       system.stop, result.completed, result.t_end)
    return f, result.reason, result.t_end


def evaluate_genes(system, item):
    """The task of a tuning evaluation (:mod:`orchestrator.tuning.evaluators`): ``item = (kind,
    genes)`` (or ``(kind, genes, names)`` for a kind without default bounds); returns
    ``(fitness, reason, t_end)``."""
    kind, genes, *names = item
    set_genes(system, kind, genes, names[0] if names else None)
    return run_fitness(system, kind)
