"""Physics and control laws of the AGV co-simulation (standard library only).

These modules are bundled into the FMUs built from ``sources/``; the
orchestrator never imports them. Equation numbers refer to the seed paper,
"Trajectory Tracking Nonlinear Hybrid Control of Automated Guided Vehicles".
"""

# All submodules are imported eagerly. pythonfmu FMUs share one interpreter in
# the host process, and every FMU bundles its own copy of this package under
# the same name: the first FMU loaded provides ``agv_laws`` to all the others.
# Loading every submodule at once keeps later imports from looking into the
# first FMU's extraction directory, which the host may already have deleted.
from . import arith, control, curves, fmi_adapter, params, plant, tracker_interface, tricycle  # noqa: F401
