"""The render time of an animation (``python -m orchestrator dev bench``; alone with
``bench --animation``): the 40 s lemniscate, simulated on the native FMUs and written as a
result directory, rendered by :func:`orchestrator.outputs.animate.animate` into a GIF at
the defaults (real time, 25 frames per second: 1000 frames), in a fresh subprocess. The
figure is the wall time of the render (loading the directory, blitted frames and their
encoding), the best of ``repeat``; the target is 30 s. Its CPU time (the same on a busy
machine, where the wall time is not) and the peak RSS of the process are printed beside it.
"""

import shutil
import time
from pathlib import Path

TARGET_S = 30.0  # [s] 1000 frames


def work(args):
    """Subprocess side: simulate, save, render ``repeat`` times; the timings."""
    import resource

    from orchestrator.api import simulate
    from orchestrator.outputs.animate import animate
    from orchestrator.files import private_tmpdir
    tmp = Path(private_tmpdir("bench-anim"))
    try:
        run = simulate("lemniscate", fmus="native", stop=args["stop"], build=False)
        out = run.save(tmp / "run", plot=False)
        walls, cpus, r = [], [], None
        for _ in range(args["repeat"]):
            t0, c0 = time.perf_counter(), time.process_time()
            r = animate(out, tmp / "run.gif")
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        return {"render_s": walls, "cpu_s": cpus, "frames": r.frames, "fps": r.fps, "mb": r.size / 1e6,
                "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def report(run_worker, repeat, quick, fig):
    """Run the worker, print the figure, add it to ``fig`` (for ``--json``)."""
    from orchestrator.benchmarking.floor import mark
    stop = 4.0 if quick else 40.0  # [s] simulated: 100 or 1000 frames
    a = run_worker("animate", {"stop": stop, "repeat": repeat})
    best, cpu = min(a["render_s"]), min(a["cpu_s"])
    fig.update(animation_frames=a["frames"], animation_render_s=best, animation_cpu_s=cpu,
               animation_gif_mb=a["mb"], animation_rss_mb=a["rss_mb"])
    per_1000 = best / a["frames"] * 1000
    print(f"animation: {stop:g} s lemniscate, GIF at {a['fps']:g} fps: {a['frames']} frames "
          f"rendered in {best:.1f} s ({1000 * best / a['frames']:.1f} ms/frame, CPU {cpu:.1f} s, "
          f"{a['mb']:.2f} MB GIF, peak RSS {a['rss_mb']:.0f} MB) "
          f"[{mark(per_1000 <= TARGET_S)} <= {TARGET_S:g} s per 1000 frames]")
