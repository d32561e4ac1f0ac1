"""Names vulture (80 % confidence) reports as unused that an interface requires; each with
the reason. Checked by tests/project/test_dead_code.py (``vulture orchestrator sources tests
bench_models devtools devtools/vulture_whitelist.py --min-confidence 80`` reports nothing)."""

signum  # orchestrator/cli.py _on_sigterm, orchestrator/signals.py handler: signal.signal's
#         handler signature (signum, frame)
category  # orchestrator/cosim/fmi.py _route: the FMI 2.0 logger callback's arguments
agv_fmus  # orchestrator/pytest_plugin.py agv_run: a fixture argument (builds the FMUs first)
session  # orchestrator/pytest_plugin.py pytest_sessionfinish: pytest's hook signature
stop_time  # sources/trajectory_planner.py setup_experiment: pythonfmu passes them by name
tolerance  # the same
