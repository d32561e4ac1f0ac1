"""``bench``: speed and memory figures of the master, the native FMUs and the FMI floor.

Owns :mod:`.bench` (the command and its workers), :mod:`.bench_native` (the native set's
figures: C host, libcosim, Ecos), :mod:`.floor` (the least a master can pay per step),
:mod:`.bench_warm` (``bench-warm``: evaluations restored from saved FMU states) and
:mod:`.bench_fmi` (``fmi-bench``: the loop on the FMI 2.0 against the FMI 3.0 FMUs). The points
per second of a sweep (``sweep-bench``) are measured beside the sweeps, in
:mod:`orchestrator.tuning.sweep_bench`.

May import: anything else in the package (it measures it); nothing imports it but the CLI.
"""
