"""GA tuning and many simulations of one system.

Owns :mod:`.tune` (the ``tune`` and ``tune-bench`` commands), :mod:`.ga` (DEAP generation
loop and its checkpoint), :mod:`.fitness` (fitness (44) and (19)), :mod:`.gains` (the gains
files), :mod:`.evaluators` (in-process and Dask evaluation, shared with the studies and
sweeps) and :mod:`.sweep` + :mod:`.sweep_output` + :mod:`.sweep_bench` (parameter sweeps,
their files and their points per second: every sweep module is here, the command in
:mod:`orchestrator.commands.sweep`).

May import: the base layer, :mod:`orchestrator.config`, :mod:`orchestrator.cosim`,
:mod:`orchestrator.building`, :mod:`orchestrator.outputs` (and :mod:`orchestrator.api`, which
``sweep_bench`` compares against).
"""
