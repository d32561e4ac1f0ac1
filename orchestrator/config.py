"""One configuration layer: every run's system is built here, from keyword arguments.

``make_system(trajectory, controller=..., parameters=..., ...)`` is the only place where a
run is configured. The CLI, ``tune``, ``export-ssp``, ``paper``, ``studies``, ``bench`` and
the Python API (:func:`orchestrator.simulate`) all call it with keywords; none of them
passes an argparse namespace. The run settings are declared once, as the rows of
:data:`orchestrator.defaults.OPTIONS`: make_system's ``**settings`` (:data:`KEYWORDS`), their
type and value checks, the CLI's options and help and the docs' option table come from them.

Precedence (highest first), the same for every setting:

1. the keyword argument (on the command line: the option, ``--set``, ``--replace``,
   ``--every``);
2. the scenario file (``scenario=``: its keys and its ``[parameters]``, ``[replace]``,
   ``[every]`` tables), or the SSD/SSP system (``system=``: its parameter sets, step,
   coupling and monitor);
3. the gains file (``gains=``, PI and PID gains only);
4. what a reading implies (``start``: the plant's initial pose; ``error``: the PID's error
   signal; linked parameters such as the planner's sensor offset = the tracker's ``a``);
5. the built-in default of ``OPTIONS``, and for component parameters the FMU's own start
   value.

A keyword given as ``None`` counts as not given.
"""

import os
import re
from pathlib import Path

from orchestrator.defaults import DEFAULTS, OPTION, check_setting
from orchestrator.errors import ConfigError
from orchestrator.paths import FMU_DIR, relative, require_checkout

# make_system's keywords: what the system is made of, then one per run setting (OPTIONS)
KEYWORDS = ("scenario", "system", "parameters", "replace", "every", "fmu_dir") + tuple(OPTION)
# the settings an SSD system takes (the rest are fixed by the SSD: its components, their
# parameters and the monitor; the gains file, start and error readings apply to the built-in
# Figure 2 system only)
SYSTEM_SETTINGS = tuple(o.name for o in OPTION.values() if o.ssd)


def make_system(trajectory=None, *, scenario=None, system=None, parameters=None, replace=None,
                every=None, fmu_dir=FMU_DIR, **settings):
    """The :class:`~orchestrator.cosim.system.System` of one run, from keyword arguments.

    Parameters
    ----------
    trajectory : str, optional
        ``circle``, ``ellipse`` or ``lemniscate`` (or given by the scenario file).
    scenario : str or path, optional
        A TOML scenario file (docs/running.md); its paths are relative to the file.
    system : str or path, optional
        An SSD file, a folder holding ``SystemStructure.ssd`` or a ``.ssp`` archive, instead
        of the built-in Figure 2 system (then ``trajectory``, ``scenario`` and the settings
        of the built-in system must not be given).
    parameters : mapping, optional
        ``{"component.variable": value}``: parameters to set before initialisation.
    replace : mapping, optional
        ``{"component": "path/to/other.fmu"}``: another FMU file for a component.
    every : mapping, optional
        ``{"component": n}``: step the component every ``n`` base steps (multi-rate).
    fmu_dir : path, optional
        Where the built-in system's FMUs are (default the project's ``fmus/``).
    **settings
        The run settings, one keyword per row of :data:`orchestrator.defaults.OPTIONS` (the
        table "Options of run" in docs/running.md gives each one's type, unit, default and
        meaning), e.g. ``controller="pid"``, ``stop=5.0``, ``e_max=math.inf``,
        ``fmus="native"``, ``sensor=True``; a ``sensor.*`` parameter, replacement or rate
        implies ``sensor=True``, and ``start`` leaves ``plant.x0``, ``plant.y0``,
        ``plant.phi0`` set explicitly at their values.

    Returns
    -------
    System
        Not yet validated against the FMU files (the master does that before anything is
        instantiated); ``system.label`` names the run, ``system.settings`` holds the
        resolved settings.
    """
    from orchestrator.keywords import check_keywords
    unknown = sorted(set(settings) - set(OPTION))
    if unknown:
        raise ConfigError(f"unknown keyword {unknown[0]!r}; allowed: {', '.join(KEYWORDS)}")
    check_keywords(trajectory=trajectory, scenario=scenario, system=system, parameters=parameters,
                   replace=replace, every=every, fmu_dir=fmu_dir, **settings)  # before anything is read
    from orchestrator.cosim import system as system_model
    from orchestrator.cosim.values import check_fixed
    from orchestrator.tuning import gains as gains_files
    given = {name: settings.get(name) for name in OPTION}
    if system is not None:
        sysm, data, base, settings = _ssd_system(system, given, trajectory=trajectory,
                                                 scenario=scenario)
        label = sysm.label
    else:
        trajectory, data, base, settings = _scenario_settings(
            trajectory, scenario, given, parameters=parameters, replace=replace, every=every)
        from orchestrator.cosim import figure2
        sysm = figure2.figure2_system(trajectory, settings["controller"],
                                      Path(fmu_dir) / "fmi3" if settings["fmi"] == 3 else fmu_dir,
                                      start=settings["start"], error=settings["error"],
                                      fmus=settings["fmus"], sensor=settings["sensor"])
        label = sysm.label if scenario is None else _scenario_label(
            Path(scenario).stem, data, trajectory, given["controller"])
        label += "-fmi3" if settings["fmi"] == 3 else ""  # FMI 3.0 set: fmu_dir/fmi3 (#32)
    sysm.stop, sysm.step, sysm.coupling = settings["stop"], settings["step"], settings["coupling"]
    sysm.step_timeout = settings["step_timeout"]
    sysm.monitor = (sysm.monitor[0], sysm.monitor[1], check_setting("e_max", settings["e_max"]))
    # component files: keyword > scenario [replace]
    for comp, path in data.get("replace", {}).items():
        system_model.component(sysm, comp).fmu = str(base / path)
    for comp, path in (replace or {}).items():
        if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
            raise ConfigError(f"replace: {comp} needs a path to an .fmu file, got {path!r}")
        system_model.component(sysm, comp).fmu = os.path.abspath(os.fspath(path))
    if replace:
        label = _replaced_label(label, replace, None if system is not None or scenario is not None
                                else f"{trajectory}-{settings['controller']}")
    if settings["plant"] == "me":  # Model Exchange (orchestrator.cosim.model_exchange, #32)
        system_model.component(sysm, "plant").interface = "me"
        label += "-me"
    # multi-rate: keyword > scenario [every]
    for comp, n in {**(data.get("every") or {}), **(every or {})}.items():
        system_model.component(sysm, comp).every = n
    # parameters: keyword > scenario > (SSD parameter sets, already on the components)
    for layer in (_scenario_parameters(data), parameters or {}):  # lowest first
        for name, value in layer.items():
            comp, var = system_model.split_name(name, "parameter name")
            check_fixed(sysm, name, value)
            system_model.component(sysm, comp).parameters[var] = value
    if system is None:  # the gains file fills what is still unset
        gains_files.apply_gains(sysm, settings["gains"], trajectory, settings["controller"])
    sysm.label = _label(label)
    for name in ("fmi", "plant"):  # recorded only when chosen: the records of FMI 2.0
        if settings.get(name) == DEFAULTS[name]:  # co-simulation runs stay as they were
            settings = {k: v for k, v in settings.items() if k != name}
    sysm.settings = dict(settings, trajectory=trajectory,
                         scenario=scenario and relative(scenario),
                         system=system and relative(system))
    return sysm


def _resolve(given, file_settings, names=tuple(OPTION)):
    """``{name: value}`` of the settings ``names``: the keyword's value, else the file's,
    else the default; each checked against its row (:func:`check_setting`)."""
    settings = {}
    for name in names:
        value = given[name] if given[name] is not None else file_settings.get(name, DEFAULTS[name])
        check_setting(name, value)
        settings[name] = value
    return settings


def _ssd_system(system, given, *, trajectory, scenario):
    """``(System, {}, Path("."), settings)`` of the SSD/SSP ``system``: its step, stop,
    coupling and monitor unless a keyword gives them; ConfigError if a keyword gives a
    setting of the built-in system."""
    others = {"trajectory": trajectory, "scenario": scenario,
              **{n: v for n, v in given.items() if n not in SYSTEM_SETTINGS}}
    for name, value in others.items():
        if value is not None:
            what = "gains file" if name == "gains" else name
            raise ConfigError(f"give either a system (--system) or a {what}, not both "
                              "(edit the SSD instead)")
    from orchestrator.ssp.read import read_system
    sysm = read_system(system)
    file_settings = {"stop": sysm.stop, "step": sysm.step, "coupling": sysm.coupling,
                     "e_max": sysm.monitor[2]}
    sysm.label = _label(sysm.label)
    return sysm, {}, Path("."), _resolve(given, file_settings, SYSTEM_SETTINGS)


def _scenario_settings(trajectory, scenario, given, *, parameters, replace, every):
    """``(trajectory, scenario data, its folder, settings)`` of the built-in system:
    keyword > scenario file > default; a ``sensor.*`` setting implies the sensor."""
    require_checkout("the built-in Figure 2 system")
    from orchestrator.cosim.system import TRAJECTORIES
    from orchestrator.scenario import load_scenario
    data = load_scenario(scenario) if scenario is not None else {}
    base = Path(os.path.abspath(scenario)).parent if scenario is not None else Path(".")
    trajectory = trajectory if trajectory is not None else data.get("trajectory")
    if trajectory is None:
        raise ConfigError(f"no trajectory given; allowed: {', '.join(TRAJECTORIES)}")
    if _names_sensor(data, parameters, replace, every):  # a sensor.* setting implies it
        given = dict(given, sensor=True)
    return trajectory, data, base, _resolve(given, {k: data[k] for k in OPTION if k in data})


def _scenario_label(stem, data, trajectory, controller):
    """A scenario run's label: the file's stem, plus the trajectory and the controller where a
    keyword chose them over the file (``realistic-circle-pid``), so runs of one scenario with
    other controllers land in results directories of their own."""
    parts = [stem]
    if trajectory != data.get("trajectory"):
        parts.append(trajectory)
    if controller is not None and controller != data.get("controller", DEFAULTS["controller"]):
        parts.append(controller)
    return "-".join(parts)


def _names_sensor(data, parameters, replace, every):
    """True if a keyword or the scenario sets something of the component ``sensor``."""
    names = list(_scenario_parameters(data)) + list(parameters or {})
    comps = list(data.get("replace") or {}) + list(replace or {}) + list(data.get("every") or {}) \
        + list(every or {})
    return any(n.partition(".")[0] == "sensor" for n in names) or "sensor" in comps


def _scenario_parameters(data):
    out = {}
    for comp, table in (data.get("parameters") or {}).items():
        for var, value in table.items():
            out[f"{comp}.{var}"] = value
    return out


def _model_name(path):
    """The modelName of an FMU file, or its file name's stem when it cannot be read (the
    file is checked, with a proper error, before anything runs)."""
    try:
        from orchestrator.cosim.fmi import FmuFile
        return FmuFile(os.fspath(path)).md.modelName or Path(path).stem
    except Exception:
        return Path(path).stem


def _replaced_label(label, replace, prefix):
    """Labels name what ran: a replaced tracker of the Figure 2 system turns the label's
    ``prefix`` ``<trajectory>-<controller>`` into ``<trajectory>-<its modelName>``; every other
    replacement (and a tracker replaced under a scenario's or an SSD's name) adds
    ``+comp=<file stem>``."""
    rest = dict(replace)
    if prefix is not None and "tracker" in rest and label.startswith(prefix):
        trajectory = prefix.split("-", 1)[0]  # no trajectory name has a '-'
        label = f"{trajectory}-{_model_name(rest.pop('tracker'))}" + label[len(prefix):]
    if rest:
        label += "+" + "+".join(f"{c}={Path(p).stem}" for c, p in sorted(rest.items()))
    return label


_LABEL_CHARS = re.compile(r"[^A-Za-z0-9._+=-]+")


def _label(text):
    """A run's label as a safe directory name: never a path (no separators, no '..'). A name
    that had to be changed to be safe gets 8 hex digits of its own SHA-256, so two names
    never collide silently (``my run`` and ``my_run`` name two results)."""
    text = str(text)
    label = _LABEL_CHARS.sub("_", text).strip("._")[:120] or "system"
    if label != text:
        import hashlib
        label += "-" + hashlib.sha256(text.encode("utf-8", "surrogateescape")).hexdigest()[:8]
    return label


def parse_value(text):
    """A value written on the command line: an integer or a float (inf and nan are parsed;
    checks against the FMU come later)."""
    t = text.strip()
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        raise ConfigError(f"value must be a number, got {text!r}") from None


def parse_assignments(items, what, convert=parse_value):
    """``["name=value", ...]`` (command-line form) as ``{name: convert(value)}``."""
    out = {}
    for item in items or ():
        name, eq, value = item.partition("=")
        if not eq or not name.strip() or not value.strip():
            raise ConfigError(f"{what} expects NAME=VALUE, got {item!r}")
        out[name.strip()] = convert(value)
    return out
