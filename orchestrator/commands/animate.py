"""``animate``: render result directories into a GIF, MP4 or HTML animation."""

from orchestrator.commands.options import EXIT_OK, number
from orchestrator.outputs.animate import FOLLOW, FPS, SPEED, animate


def cmd_animate(args):
    print(animate(args.results, args.out, fps=args.fps, speed=args.speed, start=args.anim_start,
                  stop=args.anim_stop, layout=args.layout, follow=args.follow).summary())
    return EXIT_OK


def register(sub):
    """Add the ``animate`` command to the subparsers ``sub``."""
    a = sub.add_parser(
        "animate", help="render result directories into a GIF, MP4 or HTML animation",
        description="Watch runs move: the reference, the path so far, the drive unit and the "
                    "body (from each run's own recorded geometry), the controlled point, hd(t) "
                    "and the guidance error with a cursor, several runs on one clock. Frames "
                    "show recorded rows (no interpolation).")
    a.add_argument("results", nargs="+", metavar="RESULT_DIR",
                   help="result directories written by `run` (timeseries.csv, metrics.json)")
    a.add_argument("--out", required=True, metavar="FILE.gif|.mp4|.html",
                   help="the animation; .gif (Pillow), .mp4 (needs ffmpeg), .html (one "
                        "self-contained file with matplotlib's JavaScript player)")
    a.add_argument("--fps", type=number, default=FPS, help=f"frames per second (default {FPS:g})")
    a.add_argument("--speed", type=number, default=SPEED,
                   help=f"simulated seconds per second of movie (default {SPEED:g}: real time)")
    a.add_argument("--start", dest="anim_start", type=number, metavar="T",
                   help="first simulated time shown [s] (default the first row)")
    a.add_argument("--stop", dest="anim_stop", type=number, metavar="T",
                   help="last simulated time shown [s] (default the last row)")
    a.add_argument("--follow", type=number, nargs="?", const=FOLLOW, metavar="METRES",
                   help="add a camera panel centred on the (first) run's controlled point, "
                        f"METRES to each side (default {FOLLOW:g} m: millimetre errors show)")
    a.add_argument("--layout", choices=("overlay", "side"), default="overlay",
                   help="several runs in one path panel (overlay, default) or one each (side)")
    a.set_defaults(func=cmd_animate)
