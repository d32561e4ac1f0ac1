"""The paper's comparison animations: for each curve, the LPC and the PID of Table 3 (the
``main`` runs of :mod:`orchestrator.reports.paper.jobs`) on one clock, written next to the
figures as ``anim_<curve>_lpc_pid.gif`` and linked from REPORT.md.

Small enough to keep in the repository: 4 x real time at 10 frames per second (the 40 s
run in 100 frames, 10 s of playing), the two vehicles overlaid in the path panel, a camera
panel +-2 cm around the LPC's controlled point (where the millimetre difference between
the two shows), and the guidance errors with a cursor (:mod:`orchestrator.outputs.animate`).
"""

from orchestrator.outputs.animate import render, track_from_columns

SPEED, FPS, FOLLOW = 4.0, 10.0, 0.02  # x real time, frames per second, camera half-width [m]
ARMS = (("lpc", "LPC"), ("pid", "PID"))


def animation_name(curve):
    return f"anim_{curve}_lpc_pid.gif"


def write_animations(results, curves, out):
    """Write one comparison GIF per curve into directory ``out``; return their names."""
    names = []
    for c in curves:
        tracks = []
        for ctrl, label in ARMS:
            r = results[("main", c, ctrl)]
            tracks.append(track_from_columns(label, r["columns"], r["parameters"],
                                             {"controller": ctrl}, r["reason"]))
        name = animation_name(c)
        render(tracks, out / name, fps=FPS, speed=SPEED, follow=FOLLOW,
               title=f"{c}: LPC vs PID")
        names.append(name)
    return names


def animations_markdown(curves):
    """The REPORT.md section that links the animations."""
    links = ", ".join(f"[{c}]({animation_name(c)})" for c in curves)
    return ["## Animations", "",
            f"The LPC and the PID of Table 3 driving each curve on one clock ({SPEED:g} x real "
            f"time, {FPS:g} frames per second; `python -m orchestrator animate` draws any "
            f"result directory the same way): {links}. The camera panel follows the LPC's "
            f"controlled point at +-{100 * FOLLOW:g} cm, where the two controllers' "
            "millimetre differences show.", ""]
