"""``python -m orchestrator paper``: the reproduction of the paper, regenerated into
``results/paper/``.

:func:`run_paper` runs the jobs of :mod:`orchestrator.reports.paper.jobs` through the master like any
other run (on local Dask workers, :func:`orchestrator.tuning.evaluators.map_tasks`) and hands their
results to :mod:`orchestrator.reports.paper.report` (Table 3, the readings evidence, the tricycle
comparison, REPORT.md, every verdict computed from the numbers) and
:mod:`orchestrator.reports.paper.figures` (Figures 7-18 and the steering-limit figures).

An interrupted ``paper`` keeps what finished: the completed runs' metrics go to
``<out>.partial/`` (``out`` itself, the committed results, is left alone).
"""

import sys
import time

from orchestrator.cosim.system import check_trajectories
from orchestrator.paths import RESULTS_DIR
from orchestrator.reports.paper.jobs import CURVES, jobs, run_job

PAPER_DIR = RESULTS_DIR / "paper"


def run_paper(curves=None, gains="tuned", out=None, progress=True, workers=None, fmus=None):
    """Run every job of the reproduction and write ``out`` atomically.

    Parameters
    ----------
    curves : sequence of str, optional
        Trajectories (default all three).
    gains : str
        Gains file for the PID and PI controllers (``tuned``, ``paper`` or a path).
    out : path, optional
        Output directory (new, empty or an earlier result; default ``results/paper``).
    progress : bool
        Show a progress bar on stderr.
    workers : int, optional
        Local Dask worker processes for the runs (default one per core; 0 = in this
        process).
    fmus : str, optional
        The FMU set: ``python`` (default) or ``native`` (the C twins, bitwise the same runs).

    Returns
    -------
    tuple
        ``(rows, results, wall, out)``: Table 3 rows, every job's result by key, the wall
        time [s] and the directory written.
    """
    from orchestrator.building import build as fmu_build
    from orchestrator.files import check_output_dir
    from orchestrator.outputs.results import git_state
    from orchestrator.reports.paper.report import write_paper, write_partial
    from orchestrator.tuning.evaluators import map_tasks
    git_state()  # the commit and the tree's state as the paper starts (cached for the process)
    curves = check_trajectories(curves) if curves else CURVES
    out = check_output_dir(out if out is not None else PAPER_DIR, kind="paper")
    partial = check_output_dir(out.parent / f"{out.name}.partial", kind="paper-partial")
    from orchestrator.config import make_system
    for c in curves:  # a bad gains file, or one without a curve's PID table, is refused
        make_system(c, controller="pid", gains=gains)  # before anything runs
    fmu_build.ensure_built(log=lambda m: print(m, file=sys.stderr))
    t0 = time.perf_counter()
    todo = jobs(curves, gains)
    if fmus is not None:
        for j in todo:
            j.options["fmus"] = fmus
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(todo), desc="paper runs", unit="run", file=sys.stderr)
    done = {}

    def finished(result):
        done[result["key"]] = result
        if bar:
            bar.update()
    try:
        map_tasks(run_job, todo, workers, on_result=finished)
    except KeyboardInterrupt:
        if bar:
            bar.close()
            bar = None
        write_partial(partial, done, len(todo), time.perf_counter() - t0)
        print(f"interrupted: {len(done)} of {len(todo)} runs finished; their metrics are in "
              f"{partial.name}/ ({out.name}/ is unchanged)", file=sys.stderr)
        raise
    finally:
        if bar:
            bar.close()
    from orchestrator.signals import deferred_signals
    try:  # a signal while the report is written waits until it is complete; a second one
        with deferred_signals() as stop:  # interrupts it, and the finished runs are kept
            rows = write_paper(out, done, curves, gains, time.perf_counter() - t0)
    except KeyboardInterrupt:
        with deferred_signals():
            write_partial(partial, done, len(todo), time.perf_counter() - t0)
        print(f"interrupted while writing {out.name}/: the {len(done)} finished runs' metrics "
              f"are in {partial.name}/ ({out.name}/ is unchanged)", file=sys.stderr)
        raise
    if stop[0]:
        print(f"interrupted while writing; {out.name}/ was completed first", file=sys.stderr)
        raise KeyboardInterrupt
    return rows, done, time.perf_counter() - t0, out
