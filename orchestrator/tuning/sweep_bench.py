"""``sweep-bench``: points per second of :func:`orchestrator.sweep`.

The issue's goal: at least 20 points per second for 40 s lemniscate runs on the native FMUs
with 2 workers, 100 points. The figure printed is the points over the wall time of the
points (the workers already started; their start-up is printed beside it), with the FMU
instances reused between the points of a worker (reset, not instantiated again).
"""

GOAL = 20.0  # [points/s]


def sweep_bench(points=100, workers=2, fmus="native", trajectory="lemniscate", out=print):
    """Run ``points`` lemniscate points (tracker.K spread over [0.5, 3]) and print the rate;
    returns ``{"points", "workers", "wall_s", "startup_s", "points_per_s", "goal", "met"}``."""
    from orchestrator.errors import ConfigError
    from orchestrator.tuning.sweep import sweep
    if isinstance(points, bool) or not isinstance(points, int) or points < 1:
        raise ConfigError(f"points must be an integer >= 1, got {points!r}")
    from orchestrator.api import simulate
    ks = [0.5 + 2.5 * i / max(1, points - 1) for i in range(points)]
    probe = simulate(trajectory, fmus=fmus)  # this machine's state: one point's loop, here
    loop = probe.result.wall_loop
    table = sweep(trajectory, grid={"tracker.K": ks}, workers=workers, fmus=fmus, progress=False)
    wall, startup = table.attrs["wall"], table.attrs["startup"]
    rate = points / wall
    done = int(table["completed"].sum())
    row = {"points": points, "workers": workers, "fmus": fmus, "wall_s": wall,
           "startup_s": startup, "points_per_s": rate, "goal": GOAL, "met": rate >= GOAL,
           "completed": done, "loop_s": loop}
    out(f"sweep of {points} points ({trajectory}, 40 s each, {fmus} FMUs) on {table.attrs['where']}: "
        f"{wall:.2f} s -> {rate:.1f} points/s (goal >= {GOAL:g}: "
        f"{'met' if row['met'] else 'missed'}); workers started in {startup:.2f} s; "
        f"{done}/{points} completed; one point's stepping loop in this process {loop * 1e3:.0f} ms "
        f"(the bound for {max(1, workers)} worker(s) without overhead: "
        f"{max(1, workers) / loop:.1f} points/s)")
    return row
