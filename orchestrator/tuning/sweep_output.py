"""What the ``sweep`` command leaves: ``sweep.csv`` (the table), ``sweep.png`` (a metric
against one or two settings) and ``sweep.json`` (the settings, where it ran, versions),
written atomically into a result directory (:func:`orchestrator.files.atomic_dir`).

An interrupted sweep keeps the rows of its finished points in ``<out>.partial/``
(:func:`write_partial`: ``sweep.csv`` and ``sweep.json``, kind ``sweep-partial``); ``<out>``,
an earlier complete sweep, is left as it was."""

import json
import math

from orchestrator.errors import ConfigError


def check_metric(table_columns, metric, axes):
    """ConfigError unless ``metric`` and the plot ``axes`` (one or two settings) are columns."""
    if metric not in table_columns:
        metrics = [c for c in table_columns if c.startswith(("guidance.", "tracking."))]
        raise ConfigError(f"unknown metric {metric!r}; allowed: {', '.join(metrics)}")
    for a in axes:
        if a not in table_columns:
            raise ConfigError(f"plot axis {a!r} is not a swept setting")


def write_sweep(table, out, metric, axes, record):
    """Write ``table`` as CSV, the plot of ``metric`` over ``axes`` and ``record`` as JSON
    into ``out``; returns the directory."""
    from orchestrator.files import atomic_dir
    from orchestrator.outputs.results import jsonable
    with atomic_dir(out) as tmp:
        table.to_csv(tmp / "sweep.csv", index=False, float_format="%.10g", lineterminator="\n")
        plot_sweep(table, metric, axes, tmp / "sweep.png")
        (tmp / "sweep.json").write_text(json.dumps(jsonable(record), indent=2, sort_keys=True)
                                        + "\n")
    return out


PARTIAL_KIND = "sweep-partial"


def partial_dir(out):
    """``<out>.partial`` beside ``out``, checked as an output directory (before anything runs)."""
    from pathlib import Path

    from orchestrator.files import check_output_dir
    out = Path(out)
    return check_output_dir(out.parent / f"{out.name}.partial", kind=PARTIAL_KIND)


def write_partial(table, partial, total, record):
    """Write the rows of the finished points (``table``) of a sweep of ``total`` points and
    ``record`` (with ``interrupted``, ``points`` and ``of``) into ``partial``, atomically."""
    from orchestrator.files import atomic_dir
    from orchestrator.outputs.results import jsonable
    record = dict(record, interrupted=True, points=len(table), of=total)
    with atomic_dir(partial, PARTIAL_KIND) as tmp:
        table.to_csv(tmp / "sweep.csv", index=False, float_format="%.10g", lineterminator="\n")
        (tmp / "sweep.json").write_text(json.dumps(jsonable(record), indent=2, sort_keys=True)
                                        + "\n")
    return partial


def shown_value(value):
    """A setting's value as printed: a number by ``:g``, a name or a path as it is."""
    return f"{value:g}" if isinstance(value, (int, float)) else str(value)


def plot_sweep(table, metric, axes, path):
    """``metric`` over the first axis; one line per value of the second axis if given.
    Points that did not complete are drawn as crosses at their metric (or not at all)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    x = axes[0]
    groups = [(None, table)] if len(axes) == 1 else list(table.groupby(axes[1], sort=True))
    for value, part in groups:
        part = part.sort_values(x)
        label = None if value is None else f"{axes[1]} = {shown_value(value)}"
        line, = ax.plot(part[x], part[metric], marker="o", ms=3, label=label)
        bad = part[~part["completed"].astype(bool)]
        if len(bad):
            ax.plot(bad[x], bad[metric], "x", color=line.get_color(), ms=8)
    positive = table[metric][table[metric] > 0]
    if len(positive) and positive.max() / positive.min() > 100 and not math.isnan(positive.max()):
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(f"{metric} [m]" if not metric.endswith("YAR") else f"{metric} [rad/s]")
    ax.set_title(f"sweep: {metric} (x: did not complete)")
    if len(axes) > 1:
        ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
