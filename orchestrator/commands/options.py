"""The option groups and argument parsers the commands share (argparse only).

``number``/``integer`` parse one argument; :func:`add_system_options` adds the options of
:func:`orchestrator.config.make_system` and :func:`system_options` turns them back into its
keywords; :func:`add_cluster_options` and :func:`security` are the Dask cluster's options;
:func:`bounds` reads ``NAME=LOW:HIGH`` items. The exit codes of every command are here too
(:mod:`orchestrator.cli` maps errors onto them).
"""

import argparse
from pathlib import Path

from orchestrator.config import parse_assignments
from orchestrator.defaults import FLAG, INTEGER, NUMBER, OPTION, help_text
from orchestrator.cosim.system import TRAJECTORIES
from orchestrator.errors import ConfigError
from orchestrator.tuning.evaluators import CONNECT_TIMEOUT

EXIT_OK, EXIT_INCOMPLETE, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


def number(text):
    """A float argument (argparse type)."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def integer(text):
    """An int argument (argparse type)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


_PARSERS = {NUMBER: number, INTEGER: integer}  # a setting's kind -> its argparse type (else str)


def add_setting(p, name, **override):
    """Add the option of run setting ``name`` to the parser ``p``, as its row of
    :data:`orchestrator.defaults.OPTIONS` declares it (flag, kind, choices, metavar, help;
    default None: not given, so make_system applies the precedence); ``override`` replaces
    argparse keywords (a command's own default or help)."""
    o = OPTION[name]
    kw = {"dest": o.name, "help": help_text(o.name)}
    if o.kind is FLAG:
        kw.update(action="store_true", default=None)
    else:
        kw.update(type=_PARSERS.get(o.kind), choices=o.choices, metavar=o.metavar)
    kw.update(override)
    p.add_argument(o.option, **{k: v for k, v in kw.items() if v is not None or k == "default"})


def add_system_options(p, trajectory=True):
    """The options of :func:`orchestrator.config.make_system`, shared by every command that
    configures a run: one per run setting (:func:`add_setting`), the trajectory,
    ``--set``, ``--replace``, ``--scenario`` and ``--every``."""
    if trajectory:
        p.add_argument("trajectory", nargs="?", metavar="TRAJECTORY",
                       help=f"one of: {', '.join(TRAJECTORIES)} (or given by --scenario)")
    for name in OPTION:
        add_setting(p, name)
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="COMP.VAR=VALUE",
                   help="override a parameter, e.g. --set plant.L_b=1.2 --set tracker.K=1.0 "
                        "(repeatable; highest precedence)")
    p.add_argument("--replace", action="append", default=[], metavar="COMP=PATH.fmu",
                   help="use another FMU file for a component, e.g. --replace pi_left=my_pi.fmu")
    p.add_argument("--scenario", metavar="FILE.toml",
                   help="TOML file with the run's settings, [parameters.COMP], [replace], [every] "
                        "(see README)")
    p.add_argument("--every", action="append", default=[], metavar="COMP=N",
                   help="step COMP every N base steps (multi-rate), e.g. --every planner=10")


def every(text):
    """N of ``--every COMP=N``."""
    try:
        n = int(text)
    except ValueError:
        raise ConfigError(f"--every expects COMP=N with an integer N >= 1, got {text!r}") from None
    return n


def system_options(args, trajectory=True):
    """The keywords of make_system from the shared options (None = not given)."""
    out = {name: getattr(args, name) for name in OPTION}
    out.update(scenario=args.scenario, parameters=parse_assignments(args.sets, "--set"),
               replace=parse_assignments(args.replace, "--replace", str),
               every=parse_assignments(args.every, "--every", every))
    if getattr(args, "system", None):
        out["system"] = args.system
    return out


def bounds(items, option="--bounds"):
    """``["NAME=LOW:HIGH", ...]`` as ``{NAME: (LOW, HIGH)}``."""
    out = {}
    for item in items:
        name, eq, rng = item.partition("=")
        lo, colon, hi = rng.partition(":")
        if not eq or not colon:
            raise ConfigError(f"{option} expects NAME=LOW:HIGH, e.g. Kp=0:100, got {item!r}")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ConfigError(f"{option} {name.strip()}: LOW and HIGH must be numbers, "
                              f"got {rng!r}") from None
    return out


def security(args):
    """Dask's TLS settings from ``--tls-*`` (None without them)."""
    if not (args.tls_ca_file or args.tls_cert or args.tls_key):
        return None
    if not (args.tls_ca_file and args.tls_cert and args.tls_key):
        raise ConfigError("TLS needs --tls-ca-file, --tls-cert and --tls-key together")
    for f in (args.tls_ca_file, args.tls_cert, args.tls_key):
        if not Path(f).is_file():
            raise ConfigError(f"TLS file not found: {f}")
    from distributed.security import Security  # optional until a tls:// cluster is used; slow
    return Security(tls_ca_file=args.tls_ca_file, tls_client_cert=args.tls_cert,
                    tls_client_key=args.tls_key, require_encryption=True)


def add_cluster_options(p):
    """The Dask cluster's options (``--workers``, ``--scheduler``, TLS)."""
    p.add_argument("--workers", type=integer, default=None,
                   help="worker processes of the local Dask cluster (default: one per core; "
                        "0 = evaluate in this process without Dask)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT|tls://HOST:PORT",
                   help="use this existing Dask scheduler (it runs what its clients send: "
                        "trust it)")
    p.add_argument("--connect-timeout", type=number, default=CONNECT_TIMEOUT,
                   help=f"seconds to reach --scheduler (default {CONNECT_TIMEOUT:g})")
    p.add_argument("--tls-ca-file", metavar="FILE", help="CA certificate for a tls:// scheduler")
    p.add_argument("--tls-cert", metavar="FILE", help="client certificate for a tls:// scheduler")
    p.add_argument("--tls-key", metavar="FILE", help="client key for a tls:// scheduler")
