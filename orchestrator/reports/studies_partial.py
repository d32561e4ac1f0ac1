"""What an interrupted ``studies`` keeps: every finished piece, in ``<out>.partial/``.

A piece is one run of the coupling study (a curve, a coupling, a step) or one finished
Monte-Carlo batch of the friction study (a curve and a controller, all its samples: the
batch is one evaluation on the cluster). ``<out>`` itself, the committed results, is left
as it was. :func:`keeping_finished` wraps the studies' loop and their writing: a signal that
lands in a run keeps the pieces finished before it; one that lands while ``<out>`` is being
written waits until it is complete (a second one interrupts the writing, and the pieces go
to ``<out>.partial/`` instead).
"""

import contextlib
import json
import os
import shlex
import sys
import time
from pathlib import Path

from orchestrator.files import atomic_dir, check_output_dir
from orchestrator.outputs.results import jsonable

KIND = "studies-partial"


def rerun_command(study_args, out, default_out):
    """The command line that runs the same study again: ``python -m orchestrator studies``
    with ``study_args`` (the options that choose the study and its size) and ``--out`` if
    ``out`` is not the default."""
    from orchestrator.paths import relative
    words = ["python", "-m", "orchestrator", "studies", *study_args]
    if Path(os.path.abspath(out)) != Path(os.path.abspath(default_out)):
        words += ["--out", str(relative(out))]
    return " ".join(shlex.quote(str(w)) for w in words)


def partial_dir(out):
    """``<out>.partial`` beside ``out``, checked as an output directory (before anything runs)."""
    out = Path(out)
    return check_output_dir(out.parent / f"{out.name}.partial", kind=KIND)


def finished_in(partial):
    """The finished runs an earlier ``<out>.partial/`` of this project holds (0 if none or
    not readable as one: bounded read)."""
    from orchestrator.errors import ConfigError
    from orchestrator.bounds import read_bounded
    from orchestrator.files import owns_file
    rows = Path(partial) / "rows.json"
    if not owns_file(rows):
        return 0
    try:
        n = json.loads(read_bounded(rows, "rows.json").decode("utf-8")).get("finished_runs")
    except (ConfigError, ValueError, UnicodeDecodeError, AttributeError, RecursionError):
        return 0
    return n if isinstance(n, int) and not isinstance(n, bool) and n > 0 else 0


def write_partial(partial, pieces, total, wall, command):
    """Write the finished ``pieces`` (``{study: [row, ...]}``) of ``total`` runs into the
    directory ``partial`` (atomically; its own marker, kind ``studies-partial``), unless it
    already holds more finished runs (an earlier interrupted run of the same command got
    further: that one is kept). ``command`` (the command line that runs the same study
    again) is what PARTIAL.md advises. Returns ``(done, kept)``: the runs this run finished
    and those an earlier one left in ``partial`` (0 when this run's replaced it)."""
    done = sum(len(rows) for rows in pieces.values())
    earlier = finished_in(partial)
    if earlier > done:
        return done, earlier
    with atomic_dir(partial, KIND) as tmp:
        (tmp / "rows.json").write_text(json.dumps(
            jsonable({"finished_runs": done, "of": total, "wall_s": wall, "command": command,
                      "rows": pieces}),
            indent=1, sort_keys=True, default=str, allow_nan=False) + "\n")
        counts = ", ".join(f"{study} {len(rows)}" for study, rows in pieces.items())
        (tmp / "PARTIAL.md").write_text(
            f"# Interrupted studies run\n\n{done} of {total} runs finished in {wall:.0f} s "
            f"({counts}); their rows are in rows.json. Run `{command}` again for the full "
            "results of this study.\n")
    return done, 0


class _Keeper:
    """What :func:`keeping_finished` yields: :meth:`write` writes the complete result."""

    def __init__(self):
        self.stop = [False]

    def write(self, writer, *args):
        """``writer(*args)`` (the complete result) with signals deferred: a first signal waits
        until it is complete, a second one interrupts it (the pieces are kept then)."""
        from orchestrator.signals import deferred_signals
        with deferred_signals() as self.stop:
            return writer(*args)


@contextlib.contextmanager
def keeping_finished(out, partial, pieces, total, command):
    """Run the block (the studies, then ``keeper.write(...)`` of ``out``); on
    KeyboardInterrupt write the rows finished so far (``pieces``, ``{study: rows}`` filled in
    place by the block) into ``partial`` (:func:`write_partial`: never over a fuller one;
    ``command`` runs the same study again), say so on one line of stderr and raise it again.
    A signal deferred while ``out`` was written raises KeyboardInterrupt after it is complete
    (and ``partial`` is not written: ``out`` holds everything)."""
    from orchestrator.signals import deferred_signals
    t0 = time.perf_counter()
    keeper = _Keeper()
    try:
        yield keeper
    except KeyboardInterrupt:
        with deferred_signals():  # the partial result is written whole
            done, kept = write_partial(partial, pieces, total, time.perf_counter() - t0,
                                       command)
        if kept:
            print(f"interrupted: {done} of {total} studies runs finished; "
                  f"{Path(partial).name}/ keeps the {kept} an earlier run finished "
                  f"({Path(out).name}/ is unchanged)", file=sys.stderr)
        else:
            print(f"interrupted: {done} of {total} studies runs finished; their rows are in "
                  f"{Path(partial).name}/ ({Path(out).name}/ is unchanged)", file=sys.stderr)
        raise
    if keeper.stop[0]:
        print(f"interrupted while writing; {Path(out).name}/ was completed first",
              file=sys.stderr)
        raise KeyboardInterrupt
