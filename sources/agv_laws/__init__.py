"""Physics and control laws of the AGV co-simulation (standard library only).

These modules are bundled into the FMUs built from ``sources/``; the
orchestrator never imports them. Equation numbers refer to the seed paper,
"Trajectory Tracking Nonlinear Hybrid Control of Automated Guided Vehicles".
"""
