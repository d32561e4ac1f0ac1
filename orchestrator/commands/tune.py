"""``tune``: GA tuning of a tracker's gains (fitness (44)) or the PI gains (19)."""

from orchestrator.commands.options import (EXIT_OK, add_cluster_options, add_system_options,
                                           bounds, integer, number, security, system_options)
from orchestrator.cosim.system import TRAJECTORIES
from orchestrator.paths import relative
from orchestrator.tuning import ga
from orchestrator.tuning.tune import KINDS, TRACKER, tune


def cmd_tune(args):
    r = tune(args.kind, args.trajectory or "lemniscate", out=args.out,
             gains_out=None if args.gains_out in (None, "none") else args.gains_out,
             accept_worse=args.accept_worse, resume=args.resume, force=args.force,
             workers=args.workers, scheduler=args.scheduler,
             connect_timeout=args.connect_timeout, security=security(args),
             bounds=bounds(args.bounds), population=args.population,
             generations=args.generations, crossover=args.crossover, mutation=args.mutation,
             elite=args.elite, seed=args.seed, **system_options(args, trajectory=False))
    print(f"{r['label']}: best {', '.join(f'{k} = {v:.6g}' for k, v in r['best'].items())}: "
          f"fitness {r['fitness']:.6g} ({r['reason']} at t = {r['t_end']:g} s); "
          f"{r['evaluations']} simulations in {r['wall_time_s']:.1f} s")
    written = r["gains_written"]
    where = ("not written (no --gains-out)" if written is None else
             f"written to {relative(args.gains_out)}" if written["written"] else
             f"kept in {relative(args.gains_out)} (better there)")
    print(f"  gains {where}; history, convergence plot and checkpoint in {relative(r['out'])}")
    return EXIT_OK


def register(sub):
    """Add ``tune`` to the subparsers ``sub``."""
    d = ga.DEFAULTS
    p = sub.add_parser(
        "tune", help="GA tuning of the PID tracker (fitness (44)) or the PI gains (19)",
        description="Tune the PID tracker gains Kp, Ki, Kd on one trajectory with fitness (44), "
                    "or the PI wheel-speed gains Kp, Ki with fitness (19), by a genetic algorithm "
                    "(DEAP) whose fitness evaluations run on Dask workers.")
    p.add_argument("kind", choices=KINDS + (TRACKER,),
                   help="pi: wheel-speed gains, (19); tracker: the parameters --bounds names of "
                        "the system's tracker as given (e.g. --replace tracker=mine.fmu), (44); "
                        "any other: that tracker's gains, (44)")
    p.add_argument("--trajectory", help=f"one of {', '.join(TRAJECTORIES)} (default lemniscate)")
    p.add_argument("--generations", type=integer, default=None,
                   help=f"generations after the initial population (default {d['generations']}; "
                        "the paper gives none)")
    p.add_argument("--population", type=integer, help=f"individuals (default {d['population']}, the paper's)")
    p.add_argument("--crossover", type=number, help=f"crossover fraction (default {d['crossover']})")
    p.add_argument("--mutation", type=number, help=f"mutation rate (default {d['mutation']})")
    p.add_argument("--elite", type=number, help=f"elite fraction (default {d['elite']} = 5 %%)")
    p.add_argument("--seed", type=integer, help=f"random seed (default {d['seed']})")
    p.add_argument("--bounds", action="append", default=[], metavar="NAME=LOW:HIGH",
                   help="gain bounds (repeatable); defaults: " + "; ".join(
                       f"{k} " + " ".join(f"{n}={lo:g}:{hi:g}" for n, (lo, hi) in b.items())
                       for k, b in ga.DEFAULT_BOUNDS.items()))
    add_cluster_options(p)
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.json")
    p.add_argument("--force", action="store_true", help="start over even if a checkpoint exists")
    p.add_argument("--out", metavar="DIR", help="output directory (default results/tune-<kind>-<trajectory>)")
    p.add_argument("--gains-out", metavar="FILE",
                   help="gains file to update with the best gains if they beat the ones there "
                        "(e.g. gains/tuned.toml; default: write none)")
    p.add_argument("--accept-worse", action="store_true",
                   help="with --gains-out: write the new gains even if worse than those there")
    add_system_options(p, trajectory=False)
    p.set_defaults(func=cmd_tune)
