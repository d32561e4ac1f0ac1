"""``python -m orchestrator``: see :mod:`orchestrator.cli`."""

import atexit
import os
import sys

from orchestrator.cli import main


def run():
    """Run the CLI and leave the process without interpreter finalisation.

    pythonfmu 0.7.0's binaries keep Python objects and threads in C++ statics; after
    many simulations in one process, tearing them down at interpreter exit has
    aborted with heap corruption ("corrupted double-linked list"), intermittently and
    after every result was written. So the Python-level exit handlers run (temporary
    FMU directories are removed, Dask clusters were already closed by the commands),
    the streams are flushed, and the process ends with ``os._exit``.
    """
    code = main()
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code if isinstance(code, int) else 1)


if __name__ == "__main__":
    run()
