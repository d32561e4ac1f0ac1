"""The Python API: one call runs what ``python -m orchestrator run`` runs.

    from orchestrator import simulate
    run = simulate("lemniscate", stop=5.0)
    run.completed, run.metrics["MAE"]     # outcome, metrics (45)-(49) [m]
    run["tracker.e"]                       # any column by name, a numpy array

``simulate`` takes the same keywords as :func:`orchestrator.config.make_system` (the one
configuration layer, with the same defaults, gains file and precedence as the CLI), builds
the project's FMUs first if they are missing or stale, and returns a :class:`Run`.
"""

from pathlib import Path

from orchestrator.config import make_system

__all__ = ["Run", "simulate", "make_system"]


class Run:
    """One simulation's outcome: columns by name, metrics and provenance.

    Attributes
    ----------
    system : System
        The configured system that ran (components, parameters, connections, settings).
    result : RunResult
        The master's raw result (``columns``, ``data``, outcome, parameters read back).
    completed : bool
        True if the run reached its stop time.
    reason : str
        ``finished``, ``track_lost``, ``diverged``, ``fault`` or ``interrupted``.
    message : str
        What stopped the run early (empty when finished).
    t_end : float
        Simulated time reached [s].
    metrics : dict
        MAE, RMSE, ME, STD, MAX [m] of the run's error (45)-(49) and YAR [rad/s].
    errors : dict
        The same metrics for every error definition the run records (``tracking``,
        ``guidance``, ``along``: the lag behind hd(t) along the path).
    errors_late : dict
        ``errors`` over the samples after the start-up only (t > 5 s,
        ``orchestrator.outputs.metrics.STARTUP``).
    parameters : dict
        ``{component: {parameter: value}}`` as the FMUs report them after initialisation.
    """

    def __init__(self, system, result):
        from orchestrator.outputs.metrics import all_late_metrics, all_metrics, error_of
        self.system = system
        self.result = result
        self.errors = all_metrics(result)  # one pass over the recording per definition
        self.errors_late = all_late_metrics(result)
        self.metrics = self.errors.get(error_of(result), {})

    completed = property(lambda self: self.result.completed)
    reason = property(lambda self: self.result.reason)
    message = property(lambda self: self.result.message)
    t_end = property(lambda self: self.result.t_end)
    parameters = property(lambda self: self.result.parameters)

    @property
    def columns(self):
        """``time``, then ``component.variable`` for every output, in recording order."""
        return list(self.result.columns)

    def __contains__(self, name):
        return name in self.result.columns

    def __getitem__(self, name):
        """The column ``name`` (e.g. ``"tracker.e"``, ``"time"``) as a read-only numpy array
        (``.copy()`` it to change it: the recording stays what ``save`` writes)."""
        if name not in self.result.columns:
            raise KeyError(f"no column {name!r}; columns: time, "
                           + ", ".join(self.result.columns[1:6]) + ", ...")
        col = self.result.column(name).view()
        col.flags.writeable = False
        return col

    def frame(self):
        """All columns as a pandas DataFrame indexed by time [s] (a copy of the data)."""
        import pandas as pd
        # a copy: changing the frame cannot change the recording that ``save`` writes
        return pd.DataFrame(self.result.data, columns=self.result.columns,
                            copy=True).set_index("time")

    @property
    def provenance(self):
        """Settings, FMU files (path, GUID, SHA-256), versions, commit and dirty flag."""
        from orchestrator.outputs.results import run_record
        rec = run_record(self.result, self.metrics, settings=self.system.settings)
        return {k: rec[k] for k in ("settings", "fmus", "versions", "step", "stop", "coupling",
                                    "every", "order", "e_max", "loop", "error")}

    def save(self, out=None, plot=True, command=None):
        """Write timeseries.csv, metrics.json (and the plots) into ``out`` (default
        ``results/<label>``) atomically; return the directory."""
        from orchestrator.outputs.results import write_run
        from orchestrator.paths import RESULTS_DIR
        target = Path(out) if out is not None else RESULTS_DIR / self.system.label
        return write_run(target, self.result, self.metrics, plot=plot, command=command,
                         errors=self.errors, settings=self.system.settings,
                         late=self.errors_late)

    def __repr__(self):
        mae = self.metrics.get("MAE")
        return (f"<Run {self.system.label}: {self.reason} at t = {self.t_end:g} s"
                + (f", MAE {mae:.4g} m>" if mae is not None else ">"))


def simulate(trajectory=None, *, loop="auto", progress=None, build=True, **options):
    """Simulate one system and return a :class:`Run` (what ``python -m orchestrator run``
    does, without writing files; ``Run.save`` writes them).

    Parameters
    ----------
    trajectory : str, optional
        ``circle``, ``ellipse`` or ``lemniscate`` (or given by ``scenario``).
    loop : str
        Stepping loop: ``auto`` (the C kernel when a compiler is available), ``c`` or
        ``python``; the results are the same.
    progress : callable, optional
        ``progress(done, total)``: once with ``done = 0`` when every FMU is initialised
        and before the first step, then about every 1 % of the steps.
    build : bool
        Build the project's FMUs first if they are missing or stale (default True).
    **options
        The keywords of :func:`orchestrator.config.make_system`: ``scenario``, ``system``,
        ``parameters``, ``replace``, ``every``, ``fmu_dir`` and the run settings of
        :data:`orchestrator.defaults.OPTIONS` (``controller``, ``stop``, ``fmus``, ...).

    Returns
    -------
    Run
        Columns by name, metrics and provenance. A run that ends early (track lost,
        diverged, FMU fault, interrupted) is returned too: check ``run.completed``.

    Raises
    ------
    orchestrator.errors.ConfigError
        Bad input, before anything is simulated.
    """
    from orchestrator.building import build as fmu_build
    from orchestrator.cosim import fmu_store
    from orchestrator.cosim.master import simulate as run_master
    from orchestrator.outputs.results import git_state
    from orchestrator.config import KEYWORDS
    from orchestrator.errors import ConfigError
    from orchestrator.keywords import check_run_keywords
    unknown = sorted(set(options) - set(KEYWORDS))
    if unknown:
        raise ConfigError(f"unknown keyword {unknown[0]!r}; allowed: loop, progress, build, "
                          + ", ".join(KEYWORDS))
    check_run_keywords(loop, progress, build)
    git_state()  # the commit and the tree's state as the run starts (cached for the process)
    system = make_system(trajectory, **options)
    if build and fmu_store.uses_project_fmus(system):
        fmu_build.ensure_built()
    result = run_master(system, lock=lambda: fmu_store.fmu_lock(shared=True), progress=progress,
                        loop=loop)
    result.label = system.label
    return Run(system, result)
