"""FMI co-simulation master for AGV trajectory-tracking control.

The orchestrator knows the FMUs only through FMI: their model descriptions and
the FMI 2.0 co-simulation calls. It never imports ``sources/``.
"""

__version__ = "0.1.0"
