"""Gains files: the PI wheel-speed gains and the PID tracker gains as TOML data.

A gains file holds ``[pi] Kp, Ki`` (fitness (19)) and, per tracker with tuned gains
(:data:`TRACKER_GAINS`), ``[pid.<trajectory>] Kp, Ki, Kd``, ``[pure-pursuit.<trajectory>]
L_ahead``, ``[stanley.<trajectory>] k, k_soft``, ``[lpc.<trajectory>] K`` and
``[lpc-tricycle.<trajectory>] K, K_gamma`` (fitness (44)); other keys of a table record how the
values were obtained. ``tuned``
names ``gains/tuned.toml`` (found by ``tune``, the default of every run), ``paper`` names
``gains/paper.toml`` (Table 2; the paper gives no PI gains). In the configuration layer a
gains file fills only what the scenario and the explicit parameters leave unset
(:mod:`orchestrator.config`).
"""

import json
import math
from pathlib import Path

from orchestrator.errors import ConfigError
from orchestrator.files import atomic_write
from orchestrator.paths import GAINS_DIR, relative, require_checkout
from orchestrator.scenario import read_toml

GAINS_PRESETS = {"tuned": GAINS_DIR / "tuned.toml", "paper": GAINS_DIR / "paper.toml"}
PI_COMPONENTS = ("pi_left", "pi_right")
# controller -> the tracker gains a gains file holds for it per trajectory (tuned by (44))
TRACKER_GAINS = {"pid": ("Kp", "Ki", "Kd"), "pure-pursuit": ("L_ahead",),
                 "stanley": ("k", "k_soft"), "lpc": ("K",), "lpc-tricycle": ("K", "K_gamma")}
# trackers whose tuned gains a run never takes from the gains file by itself: the Lyapunov
# trackers keep the paper's K (the reproduction; the tricycle loop the project's K_gamma);
# their tuned gains are the comparison's own row (orchestrator.reports.trackers: tuned_gains)
PAPER_GAINS_FIRST = ("lpc", "lpc-tricycle")


def gains_path(spec):
    """The file that gains ``spec`` (``tuned``, ``paper`` or a path) names."""
    if spec in GAINS_PRESETS:
        require_checkout(f"--gains {spec}")
    return Path(GAINS_PRESETS.get(spec, spec))


def load_gains(spec):
    """``{"path", "pi", "pid"}`` from ``paper``, ``tuned`` or a TOML file path (ConfigError if
    unreadable); ``path`` is relative to the project root for the project's own files."""
    path = gains_path(spec)
    data = read_toml(path, "gains file", " (expected paper, tuned or a TOML file)")
    for key in data:
        if key != "pi" and key not in TRACKER_GAINS:
            raise ConfigError(f"gains file {relative(path)}: unknown table [{key}]; expected "
                              "[pi] and [<tracker>.<trajectory>] for a tracker of: "
                              + ", ".join(TRACKER_GAINS))
    return {"path": relative(path), "pi": data.get("pi"),
            **{k: data.get(k, {}) for k in TRACKER_GAINS}}


def numbers(table, names, where):
    """The finite numbers ``names`` of a gains table, as floats (ConfigError otherwise)."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table with {', '.join(names)}")
    out = {}
    for n in names:
        v = table.get(n)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{where}.{n} must be a finite number, got {v!r}")
        out[n] = float(v)
    return out


def apply_gains(system, spec, trajectory, controller):
    """Set the PI gains and the tracker's gains of ``system`` from gains ``spec``, keeping
    every value already set on a component (lower precedence than the scenario and explicit
    parameters). The Lyapunov trackers (``PAPER_GAINS_FIRST``) keep their defaults.
    A missing ``[<tracker>.<trajectory>]`` table is an error only where the tracker's gains
    are not all set already (``tune`` sets them itself)."""
    gains = load_gains(spec)
    path = gains["path"]
    if gains["pi"] is not None:
        pi = numbers(gains["pi"], ("Kp", "Ki"), f"{path}: [pi]")
        for comp in PI_COMPONENTS:
            if comp in system.components:
                for k, v in pi.items():
                    system.components[comp].parameters.setdefault(k, v)
    if controller not in TRACKER_GAINS or controller in PAPER_GAINS_FIRST:
        return  # a user's tracker, or a Lyapunov tracker with the paper's K
    names = TRACKER_GAINS[controller]
    params = system.components["tracker"].parameters
    table = gains[controller].get(trajectory) if isinstance(gains[controller], dict) else None
    if table is None:
        if all(k in params for k in names):
            return
        raise ConfigError(f"gains file {path} has no [{controller}.{trajectory}] table "
                          f"(expected {', '.join(names)} for {controller} on the {trajectory})")
    for k, v in numbers(table, names, f"{path}: [{controller}.{trajectory}]").items():
        params.setdefault(k, v)


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(v, int):
        return str(v)
    return json.dumps(str(v))


def format_gains(data, header):
    """TOML text of ``{"pi": {...}, "pid": {curve: {...}}}`` (deterministic order) under the
    comment lines ``header``."""
    lines = ["" if h is None else f"# {h}" if h else "#" for h in header] + [""]
    if data.get("pi"):
        lines.append("[pi]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in data["pi"].items()]
        lines.append("")
    for kind in TRACKER_GAINS:
        for curve in sorted(data.get(kind) or {}):
            lines.append(f"[{kind}.{curve}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in data[kind][curve].items()]
            lines.append("")
    return "\n".join(lines)


def header_lines(text):
    """The comment lines before a gains file's first table, without the ``#`` markers
    (blank lines kept as empty strings, trailing ones dropped)."""
    out = []
    for line in text.splitlines():
        if line.startswith("["):
            break
        if line.startswith("#"):
            out.append(line[2:] if line.startswith("# ") else line[1:])
        elif not line.strip():
            out.append(None)
    while out and out[-1] is None:
        out.pop()
    return out


def merge_gains(path, kind, trajectory, values):
    """Write ``values`` into gains file ``path`` ([pi] or [pid.<trajectory>]) atomically,
    keeping the other tables and the file's leading comment block."""
    path = Path(path)
    data = {"pi": None, **{k: {} for k in TRACKER_GAINS}}
    header = []
    if path.exists():
        g = load_gains(str(path))
        data["pi"] = g["pi"]
        data.update({k: dict(g[k]) for k in TRACKER_GAINS})
        header = header_lines(path.read_text())
    if kind == "pi":
        data["pi"] = values
    else:
        data[kind][trajectory] = values
    atomic_write(path, format_gains(data, header or GAINS_HEADER).encode())


def section(gains, kind, trajectory):
    """The table of ``kind`` (``pi`` or ``pid``) for ``trajectory`` in loaded ``gains``, or
    None."""
    if kind == "pi":
        return gains["pi"]
    tables = gains[kind] if isinstance(gains[kind], dict) else {}
    return tables.get(trajectory)


GAINS_HEADER = (
    "Gains tuned by this project's GA (python -m orchestrator tune ...); read by",
    "`python -m orchestrator run` by default (--gains tuned).",
    "[pi]: PI wheel-speed gains Kp [N.m.s/m], Ki [N.m/m], tuned with fitness (19).",
    "[pid.<curve>]: PID tracker (43) gains on e_lat, Kp [rad/(s.m)], Ki [rad/(s2.m)],",
    "Kd [rad/m], tuned with fitness (44). Other keys record how each was obtained.",
)
