"""The reproduction of the paper and the studies beyond it (``paper``, ``studies``).

Owns :mod:`.paper` (the reproduction of the paper: its runs, claims, verdicts, report, figures
and animations), :mod:`.studies`, :mod:`.studies_report` and :mod:`.studies_partial` (what an
interrupted ``studies`` keeps), :mod:`.realism` and :mod:`.realism_report` (the comparison
under a real AGV's sensing and actuation), and :mod:`.trackers` (Table 3 with the standard
geometric trackers beside the LPC and the PID).

May import: everything below it: the base layer, :mod:`orchestrator.config`,
:mod:`orchestrator.cosim`, :mod:`orchestrator.building`, :mod:`orchestrator.outputs`,
:mod:`orchestrator.tuning`.
"""
