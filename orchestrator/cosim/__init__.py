"""The co-simulation core: the system as data, FMU loading and FMI calls, the master's loop.

Owns :mod:`.system` (components, connections, steps), :mod:`.figure2` (the paper's
Figure 2 and its trackers, declared on it), :mod:`.values` (parameter values
against their variables), :mod:`.wiring` (inputs fed by name,
held inputs, the wiring listing), :mod:`.fmi`, :mod:`.binaries` and :mod:`.model_checks`
(checking, extracting and calling FMUs), :mod:`.master` and :mod:`.stepping` (the fixed-step
Gauss-Seidel/Jacobi/multi-rate loop), :mod:`.kernel` with ``csrc/`` (the same loop in C),
:mod:`.recording` (bounded-memory rows), :mod:`.warm` (initialised instances restored from
saved FMU states) and :mod:`.plan` (a system as a plan for the C host).

May import: the base layer (``orchestrator.errors``, ``paths``, ``files``, ``defaults``,
``signals``). Nothing here imports another subpackage.
"""
