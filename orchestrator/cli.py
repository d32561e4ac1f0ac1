"""Command line: ``python -m orchestrator COMMAND`` (``--help`` lists the commands).

Each command is one module of :mod:`orchestrator.commands` with a ``register(sub)`` that adds
its parser and a ``cmd_*`` that turns the arguments into a keyword call of a library function
(:func:`orchestrator.api.simulate`, :func:`orchestrator.tuning.tune.tune`,
:func:`orchestrator.reports.paper.run.run_paper`, ...); the option groups they share are in
:mod:`orchestrator.commands.options`. This module registers them, runs the chosen one and maps
errors onto exit codes. No library module imports this one, nor any command module.

Exit codes: 0 run finished (or command succeeded); 1 the run did not complete (track lost,
diverged, FMU fault), a build failed or a cluster was lost; 2 bad input (nothing simulated,
nothing written); 130 interrupted (what was finished is saved).
"""

import argparse
import signal
import sys
import time

from orchestrator.commands import (animate, build, dev, export_ssp, paper, run, studies, sweep,
                                   trackers, tune, wiring)
from orchestrator.commands.options import (EXIT_INCOMPLETE, EXIT_INTERRUPTED, EXIT_OK,  # noqa: F401
                                           EXIT_USAGE)
from orchestrator.errors import AgvCosimError, BuildError, ConfigError

# the commands in the order of the help (dev's tools: their old names are hidden aliases;
# wiring: a hidden alias of run --dry-run)
COMMANDS = (run, animate, sweep, wiring, build, export_ssp, tune, paper, studies, trackers, dev)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit code 2."""

    def error(self, message):
        raise ConfigError(message)


def make_parser():
    p = _Parser(prog="python -m orchestrator",
                description="FMI co-simulation of AGV trajectory-tracking control "
                            "(Lyapunov and PID trackers, PI wheel-speed loops, hybrid AGV plant).",
                epilog="exit codes: 0 done; 1 run not completed (track lost, diverged, FMU "
                       "fault), build failed or cluster lost; 2 bad input (nothing run or "
                       "written); 130 interrupted (finished work saved)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for command in COMMANDS:
        command.register(sub)
    return p


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    """Entry point; returns the exit code."""
    # SIGTERM and SIGHUP (the terminal closed) stop a command as Ctrl-C does: what is finished
    # is saved (a SIGHUP that the shell ignores, nohup, stays ignored)
    previous = {s: signal.signal(s, _on_sigterm) for s in (signal.SIGTERM, signal.SIGHUP)
                if signal.getsignal(s) is not signal.SIG_IGN}
    t0 = time.perf_counter()
    try:
        args = make_parser().parse_args(argv)
        return args.func(args)
    except ConfigError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except BuildError as exc:
        print(f"build error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_INCOMPLETE
    except AgvCosimError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_INCOMPLETE
    except KeyboardInterrupt:
        print(f"interrupted after {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


MAX_ERROR = 400  # characters of an error line


def _one_line(exc):
    """The exception's text on one bounded line."""
    text = " ".join(str(exc).split())
    return text if len(text) <= MAX_ERROR else text[:MAX_ERROR - 4] + " ..."

