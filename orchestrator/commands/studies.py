"""The ``studies`` command: coupling and friction (``results/studies``) or the realism study
(``results/realism``), each a keyword call of its library function."""

from orchestrator.commands.options import EXIT_OK, add_cluster_options, add_setting, integer, security
from orchestrator.cosim.system import TRAJECTORIES
from orchestrator.errors import ConfigError
from orchestrator.paths import relative
from orchestrator.reports.studies import DEFAULT_SAMPLES, DEFAULT_SEED, STUDIES, STUDIES_DIR, run_studies


def cmd_studies(args):
    if args.study and "realism" in args.study:
        return _realism(args)
    out = args.out or STUDIES_DIR
    meta = run_studies(curves=args.only or tuple(TRAJECTORIES), studies=args.study or STUDIES,
                       samples=args.samples, seed=args.seed, workers=args.workers,
                       scheduler=args.scheduler, security=security(args), out=out,
                       progress=not args.no_progress,
                       **{k: v for k, v in (("gains", args.gains), ("fmus", args.fmus)) if v})
    print(f"wrote {relative(out)}; wall time {meta['wall_s']:.1f} s")
    return EXIT_OK


def _realism(args):
    # imported here, not at the top: the realism report needs scipy (over 1 s of start-up
    # for every command, as the CLI imports each command's module)
    from orchestrator.reports.realism import DEFAULT_SEEDS, REALISM_DIR, run_realism
    if len(set(args.study)) > 1:
        raise ConfigError("--study realism writes its own directory (results/realism): run it "
                          "alone, without --study coupling or friction")
    if args.gains:
        raise ConfigError("--study realism re-tunes the PID itself and uses the tuned PI "
                          "gains; --gains applies to coupling and friction only")
    out = args.out or REALISM_DIR
    seeds = DEFAULT_SEEDS if args.seeds is None else args.seeds
    meta = run_realism(curves=args.only or tuple(TRAJECTORIES), seeds=seeds,
                       workers=args.workers, scheduler=args.scheduler, security=security(args),
                       out=out, progress=not args.no_progress, fmus=args.fmus or "native")
    print(f"wrote {relative(out)}; wall time {meta['wall_s']:.1f} s")
    return EXIT_OK


def register(sub):
    """Add ``studies`` to the subparsers ``sub``."""
    st = sub.add_parser("studies", help="coupling, friction Monte-Carlo and realism studies",
                        description="Studies beyond the paper: communication step and "
                                    "coupling; friction Monte-Carlo through Dask; the "
                                    "comparison under a real AGV's sensing and actuation.")
    st.add_argument("--study", action="append", choices=STUDIES + ("realism",),
                    help="run only this study (repeatable; default coupling and friction); "
                         "realism: the comparison under scenarios/realistic.toml, written "
                         "to results/realism (run alone)")
    st.add_argument("--seeds", type=integer, default=None,
                    help="realism: noise seeds per configuration (default "
                         "orchestrator.reports.realism.DEFAULT_SEEDS)")
    st.add_argument("--only", action="append", metavar="TRAJECTORY", help="only these trajectories")
    st.add_argument("--samples", type=integer, default=DEFAULT_SAMPLES,
                    help=f"Monte-Carlo samples per controller and curve (default {DEFAULT_SAMPLES})")
    st.add_argument("--seed", type=integer, default=DEFAULT_SEED,
                    help=f"sampling seed (default {DEFAULT_SEED})")
    add_cluster_options(st)
    add_setting(st, "gains")
    add_setting(st, "fmus")
    st.add_argument("--out", metavar="DIR", help="output directory (default results/studies; "
                                                  "realism: results/realism)")
    st.add_argument("--no-progress", action="store_true")
    st.set_defaults(func=cmd_studies)
