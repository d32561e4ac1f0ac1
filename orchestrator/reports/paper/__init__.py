"""The reproduction of the paper (``python -m orchestrator paper``).

Owns :mod:`.run` (:func:`~orchestrator.reports.paper.run.run_paper`) and :mod:`.jobs` (the
runs), :mod:`.claims` (the rules and their named thresholds), :mod:`.verdicts` (each claim as
data), :mod:`.readings`, :mod:`.gains` (the results against the unpublished K and K_gamma),
:mod:`.report` (with the sections of REPORT.md in :mod:`.sections`) and :mod:`.figures`
(their text and figures, verdicts computed from the numbers) and :mod:`.animations` (one
LPC-vs-PID GIF per curve).

May import: what :mod:`orchestrator.reports` may import. ``orchestrator.reports.paper.run_paper``
names :func:`~orchestrator.reports.paper.run.run_paper` (loaded on first use).
"""


def __getattr__(name):
    if name in ("run_paper", "PAPER_DIR"):
        from orchestrator.reports.paper import run
        return getattr(run, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
