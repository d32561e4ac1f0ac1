"""The ``sweep`` command: a grid of settings, one run per point (``sweep-bench`` is a
developer command, :mod:`.dev`)."""

import math
import sys
from pathlib import Path

from orchestrator.commands.options import (EXIT_OK, add_cluster_options, add_system_options,
                                           security, system_options)
from orchestrator.config import parse_value
from orchestrator.errors import ConfigError
from orchestrator.files import check_output_dir
from orchestrator.outputs.results import command_line, versions
from orchestrator.paths import RESULTS_DIR, relative
from orchestrator.signals import deferred_signals
from orchestrator.tuning.sweep import AXES, SweepInterrupted, check_point_count, sweep
from orchestrator.tuning.sweep_output import (check_metric, partial_dir, shown_value,
                                              write_partial, write_sweep)


def _grid(items):
    """``["comp.var=v1,v2,...", ...]`` as ``{comp.var: [v1, v2, ...]}`` (or ``LOW:HIGH:N``);
    ``controller=lpc,pid`` and ``tracker=A.fmu,B.fmu`` keep their values as text (names and
    paths, checked by the sweep). Each setting once, finite bounds, and at most ``MAX_POINTS`` points in all (checked
    before a range's values are made)."""
    specs = {}  # name -> [values] or (LOW, HIGH, N)
    for item in items or ():
        name, eq, values = item.partition("=")
        name = name.strip()
        if not eq or not name or not values.strip():
            raise ConfigError(f"--grid expects COMP.VAR=V1,V2,... or COMP.VAR=LOW:HIGH:N (or "
                              f"controller=NAME,... or tracker=PATH.fmu,...), got {item!r}")
        if name in specs:
            raise ConfigError(f"--grid {name} is given twice; give each setting once, with all "
                              "its values (V1,V2,... or LOW:HIGH:N)")
        if name in AXES:
            specs[name] = [v.strip() for v in values.split(",")]
        elif values.count(":") == 2:
            lo, hi, n = (parse_value(v) for v in values.split(":"))
            if not isinstance(n, int) or n < 1:
                raise ConfigError(f"--grid {name}: N of LOW:HIGH:N must be an integer >= 1, got {n!r}")
            for what, bound in (("LOW", lo), ("HIGH", hi)):
                if not math.isfinite(bound):
                    raise ConfigError(f"--grid {name}: {what} of LOW:HIGH:N must be a finite "
                                      f"number, got {bound!r}")
            specs[name] = (lo, hi, n)
        else:
            specs[name] = [parse_value(v) for v in values.split(",")]
    if not specs:
        raise ConfigError("sweep needs at least one --grid COMP.VAR=V1,V2,...")
    check_point_count({k: v[2] if isinstance(v, tuple) else len(v) for k, v in specs.items()})
    return {k: [v[0] + (v[1] - v[0]) * i / max(1, v[2] - 1) for i in range(v[2])]
            if isinstance(v, tuple) else v for k, v in specs.items()}


def cmd_sweep(args):
    grid = _grid(args.grid)
    axes = args.plot or list(grid)[:2]
    if len(axes) > 2:
        raise ConfigError("--plot takes one or two settings (x, then one line per value)")
    options = system_options(args)
    label = f"sweep-{args.trajectory or 'scenario'}-" + "-".join(n.replace(".", "_") for n in grid)
    out = Path(args.out) if args.out else RESULTS_DIR / label
    check_output_dir(out)
    partial = partial_dir(out)  # where an interruption keeps the finished points
    check_metric(list(grid) + [f"{d}.{m}" for d in ("guidance", "tracking")
                                for m in ("MAE", "RMSE", "ME", "STD", "MAX", "YAR")],
                 args.metric, axes)
    record = lambda table: {  # noqa: E731
        "grid": grid, "metric": args.metric, "plot": axes, "where": table.attrs["where"],
        "points": len(table), "completed": int(table["completed"].sum()),
        "wall_s": table.attrs["wall"], "options": options, "versions": versions(),
        "command": command_line()}
    try:
        table = sweep(args.trajectory, grid, workers=args.workers, scheduler=args.scheduler,
                      connect_timeout=args.connect_timeout, security=security(args),
                      progress=not args.no_progress, **options)
    except SweepInterrupted as exc:  # the finished points go beside out, out is unchanged
        with deferred_signals():  # written whole
            write_partial(exc.table, partial, exc.total, record(exc.table))
        print(f"interrupted: {len(exc.table)} of {exc.total} sweep points finished; their rows "
              f"are in {partial.name}/ ({out.name}/ is unchanged)", file=sys.stderr)
        raise KeyboardInterrupt from None
    with deferred_signals() as stop:  # a signal while the result is written waits for it
        write_sweep(table, out, args.metric, axes, record(table))
    if stop[0]:
        print(f"interrupted while writing; {out.name}/ was completed first", file=sys.stderr)
        raise KeyboardInterrupt
    rate = len(table) / table.attrs["wall"] if table.attrs["wall"] > 0 else float("inf")
    best = table.loc[table[args.metric].idxmin()] if table[args.metric].notna().any() else None
    print(f"{len(table)} points on {table.attrs['where']} in {table.attrs['wall']:.2f} s "
          f"({rate:.1f} points/s); {int(table['completed'].sum())} completed", file=sys.stderr)
    if best is not None:
        print(f"lowest {args.metric}: {best[args.metric]:.5g} at "
              + ", ".join(f"{k} = {shown_value(best[k])}" for k in grid))
    print(f"wrote {relative(out)} (sweep.csv, sweep.png, sweep.json)")
    return EXIT_OK


def register(sub):
    """Add ``sweep`` to the subparsers ``sub``."""
    p = sub.add_parser("sweep", help="run a grid of parameter settings; CSV table and plot",
                       description="Simulate every point of a grid of parameters (the Cartesian "
                                   "product of the --grid settings) on Dask workers or in this "
                                   "process; write sweep.csv (one row per point: settings, "
                                   "completed, reason, both error definitions' metrics), "
                                   "sweep.png and sweep.json.")
    add_system_options(p)
    add_cluster_options(p)
    p.add_argument("--grid", action="append", default=[], metavar="COMP.VAR=V1,V2,...",
                   help="a swept parameter (or held input) and its values, or LOW:HIGH:N; "
                        "or controller=NAME,NAME,... or tracker=PATH.fmu,... (repeatable; "
                        "the last varies fastest)")
    p.add_argument("--metric", default="guidance.MAE",
                   help="the plotted metric, <guidance|tracking>.<MAE|RMSE|ME|STD|MAX|YAR> "
                        "(default guidance.MAE)")
    p.add_argument("--plot", action="append", metavar="COMP.VAR",
                   help="the plot's x setting, then optionally one line per value of a second "
                        "(default: the first two --grid settings)")
    p.add_argument("--out", metavar="DIR", help="results directory (default results/sweep-...)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
