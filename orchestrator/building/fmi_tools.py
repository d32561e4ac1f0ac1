"""The built FMUs as other FMI tools see them: the FMU Compliance Checker and fmusim.

``python -m orchestrator fmi-check --checker PATH --fmusim PATH`` runs, on every FMU of the
FMU directory, the FMU Compliance Checker (modelica-tools/FMUComplianceChecker, ``fmuCheck``
on FMI Library 2.0.3) and fmusim (modelica/Reference-FMUs), neither of which this project
ships (docs/fmi-notes.md says how they were built and what they reported). Each FMU is
simulated with its inputs at their start values (the tools' default), over its
DefaultExperiment (0 to 40 s) at its 1 ms step:

- checker: ``fmuCheck -l 3 -h 0.001 -e LOG -o CSV FMU``; passed when it exits 0, its summary
  reports 0 warnings and 0 errors from the FMU and from the checker, and the CSV holds the
  501 output rows it writes by default (t = 0 and 500 output points);
- fmusim: ``fmusim --interface-type cs --log-level ok --logging-on --log-file LOG
  --output-file CSV FMU``; passed when it exits 0, logs nothing (not even a warning) and the
  CSV holds 40 001 rows (t = 0, 1 ms, ..., 40 s);
- twins: the native twin's CSV is the pythonfmu FMU's byte for byte, for each tool;
- fmusim, Model Exchange: every FMU that declares ``<ModelExchange>`` (the FMI 3.0 plant)
  also as ``fmusim --interface-type me --solver cvode --tolerance 1e-10 --start-value M_L 0.2
  --start-value M_R 0.6 ...`` (the torques of ME_INPUTS, other inputs at their start values);
  passed as the co-simulation run, but against the project's co-simulation run with the same
  inputs within ME_ABS_TOL + ME_REL_TOL (CVODE against the plant's RK4, see ME_ABS_TOL);
- ``--state`` (fmusim): a state round trip through another host. Input k held at 0.1 (k+1),
  output interval 2^-10 s (every time and step exact): run A from 0 to 1 s writes the FMU
  state (``--final-fmu-state-file``), run B, a new process, restores it
  (``--initial-fmu-state-file``) and runs on to 2 s, run C runs 0 to 2 s at once; passed when
  all three exit 0 and B's rows after 1 s are C's byte for byte. fmusim at Reference-FMUs
  c8d4e6d crashes both state options with every FMU that frees its state as FMI 2.0 says
  (docs/fmi-notes.md: its one-character defect and the fix).

``fmi=3`` (``--fmi 3``): the FMI 3.0 FMUs (``fmus/fmi3/``) in fmusim, which runs FMI 1.0, 2.0
and 3.0 FMUs itself; the checker (FMI Library 2.0.3) reads FMI 1.0 and 2.0 only, so it is
skipped with its reason in the report (:class:`Skipped`). Every FMU must be of the version
asked for (ConfigError naming the first that is not).

A pythonfmu FMU runs in these C hosts only with this interpreter's ``libpython`` preloaded
and ``PYTHONHOME`` set (docs/interop.md); the command sets both from the running
interpreter, which must then be a shared-library build (else, if the directory holds a
pythonfmu FMU, ConfigError before anything runs; native FMUs need neither).
Nothing is written outside a temporary directory, which is removed.
"""

import csv
import functools
import io
import math
import os
import re
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

from orchestrator.building.tool_reference import ABS_TOL, H, REL_TOL, compare, project_reference
from orchestrator.errors import ConfigError, ToolError
from orchestrator.toolchain import run_bounded

CHECKER_ROWS = 501  # fmuCheck's default: 500 output points after t = 0
FMUSIM_ROWS = 40001  # t = 0 and every 1 ms step to the DefaultExperiment's 40 s
TIMEOUT = 900  # [s] default of --timeout: one tool run on one FMU (a pythonfmu FMU takes about 10 s in fmusim)
OUTPUT_CAP = 1 << 20  # [bytes] of a tool's stdout and of its stderr read (more: killed, not passed)
LOG_CAP = 1 << 20  # [bytes] of a tool's log file read (more: not passed)
CSV_CAP = 64 << 20  # [bytes] of a tool's CSV read (fmusim's largest here is about 20 MB)
STATE_SPLIT, STATE_STOP = 1, 2  # [s] run A ends, runs B and C end
STATE_INTERVAL = "0.0009765625"  # [s] 2^-10: exact times and steps in A, B and C
FMI_VERSIONS = {2: "2.0", 3: "3.0"}  # fmi=... -> the fmiVersion every FMU must declare
ME_INPUTS = {"M_L": 0.2, "M_R": 0.6}  # [N m] held in the ME run: docs/fmi3.md's example, a spin-up
ME_TOLERANCE = "1e-10"  # fmusim --tolerance: CVODE rtol (atol rtol x nominal 1); 1e-8 and 1e-12
# give phi_h(2 s) within 2.6e-7 rad of it, so the difference below is the RK4's, not CVODE's
ME_ABS_TOL, ME_REL_TOL = 1e-4, 1e-6  # fmusim's CVODE against the project's co-simulation run,
# the plant's RK4 at 1 ms sub-steps: measured 1.7e-5 rad at most (phi_h at 40 s, 1541 rad;
# 4.4e-6 at 2 s; 3.4e-6 rad/s in phi_h_dot after the first step), so about 6 times the
# largest; fmusim's default tolerance 1e-4 is off by 0.058 rad/s at 2 s (fails), 1e-6 by 4.7e-5
CHECKER_FMI = "the FMU Compliance Checker (FMI Library 2.0.3) reads FMI 1.0 and 2.0 FMUs only"
_SUMMARY = re.compile(r"FMU reported:\s*(\d+) warning\(s\) and error\(s\)\s*Checker reported:\s*"
                      r"(\d+) Warning\(s\)\s*(\d+) Error\(s\)")


@dataclass(frozen=True)
class ToolRun:
    """One tool run on one FMU: exit code, the counts it reported, rows written."""

    tool: str
    fmu: str
    returncode: int
    fmu_problems: int  # checker: warnings and errors the FMU logged; fmusim: log lines
    tool_warnings: int
    tool_errors: int
    rows: int
    expected_rows: int
    csv: bytes
    problem: str = ""  # what else is wrong: its output, the CSV's columns or values
    deviation: float = None  # largest |value - the project's run| (None: not compared)

    @property
    def passed(self):
        """The verdict, from the numbers above."""
        return (self.returncode == 0 and self.fmu_problems == 0 and self.tool_warnings == 0
                and self.tool_errors == 0 and self.rows == self.expected_rows and not self.problem)


@dataclass(frozen=True)
class Skipped:
    """A tool that was given but not run, and why (the checker with ``fmi=3``)."""

    tool: str
    reason: str


def _executable(path, option):
    if path is None:
        return None
    p = Path(path)
    if not (p.is_file() and os.access(p, os.X_OK)):
        raise ConfigError(f"{option} {path}: not an executable file (the FMU Compliance Checker's "
                          "fmuCheck.linux64 or fmusim; docs/fmi-notes.md says how to build them)")
    return str(p.resolve())


def python_host_environment():
    """``LD_PRELOAD`` and ``PYTHONHOME`` that let a C host run this interpreter's pythonfmu
    FMUs (ConfigError if this interpreter has no shared libpython)."""
    lib = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("INSTSONAME") or "")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not lib.is_file():
        raise ConfigError(f"this Python ({sys.executable}) is not a shared-library build "
                          "(Py_ENABLE_SHARED): a C host cannot run the pythonfmu FMUs with it")
    return {"LD_PRELOAD": str(lib), "PYTHONHOME": sys.base_prefix}


def _is_pythonfmu(fmu):
    from fmpy import read_model_description
    tool = read_model_description(str(fmu), validate=False).generationTool or ""
    return tool.startswith("PythonFMU")


def _host_environment(fmus):
    """:func:`python_host_environment`, or nothing if this interpreter cannot host pythonfmu
    FMUs and none of ``fmus`` is one (ConfigError if one is)."""
    try:
        return python_host_environment()
    except ConfigError:
        if any(_is_pythonfmu(f) for f in fmus):
            raise
        return {}


def _read_capped(path, cap):
    """The bytes of ``path`` (b"" if missing), or None if it holds more than ``cap``."""
    try:
        with open(path, "rb") as f:
            data = f.read(cap + 1)
    except FileNotFoundError:
        return b""
    return None if len(data) > cap else data


def _tool(tool, fmu, cmd, work, env, timeout):
    """Run one tool on one FMU (:func:`orchestrator.toolchain.run_bounded`): its own process
    group, killed with everything it started when it ends, prints more than OUTPUT_CAP, or
    runs longer than ``timeout`` (then ToolError)."""
    try:
        proc = run_bounded(cmd, timeout=timeout, cap=OUTPUT_CAP, env=env, cwd=work)
    except OSError as exc:
        raise ToolError(f"fmi-check: cannot run {tool} ({cmd[0]}) on {fmu.name}: {exc}") from None
    if proc.timed_out:
        raise ToolError(f"fmi-check: {tool} on {fmu.name} did not finish within {timeout:g} s "
                        "(--timeout); it was killed with its process group")
    return proc


def _description(fmu):
    """The model description of ``fmu`` (None if it has none that can be read)."""
    from fmpy import read_model_description
    try:
        return read_model_description(str(fmu), validate=False)
    except Exception:  # not an FMU: the tool's own verdict says so
        return None


def _inputs(fmu):
    """The input names of ``fmu`` in model-description order."""
    md = _description(fmu)
    return [] if md is None else [v.name for v in md.modelVariables if v.causality == "input"]


def _outputs(fmu):
    """The output names of ``fmu`` in model-description order (None if it has no readable
    model description)."""
    md = _description(fmu)
    return None if md is None else [v.name for v in md.modelVariables if v.causality == "output"]


def _csv_table(data, outputs):
    """(times, rows of floats, problem) of a tool's CSV: a header of time and the FMU's
    outputs (any quoting, in any order; ``outputs`` None: not checked), then rows of as many
    finite numbers with increasing times; problem "" when all of that holds."""
    if data is None:
        return [], [], f"its CSV is larger than {CSV_CAP} bytes"
    if not data:
        return [], [], "it wrote no CSV"
    try:
        table = list(csv.reader(io.StringIO(data.decode())))
    except (UnicodeDecodeError, csv.Error) as exc:
        return [], [], f"its CSV cannot be read: {exc}"
    header = [h.strip() for h in table[0]] if table else []
    if not header or header[0] != "time":
        return [], [], f"its CSV's first column is {header[:1]!r}, not 'time'"
    if outputs is not None and sorted(header[1:]) != sorted(outputs):
        return [], [], (f"its CSV's columns are {header[1:]!r}, the FMU's outputs are {outputs!r}")
    times, rows = [], []
    for k, row in enumerate(table[1:], start=2):
        if len(row) != len(header):
            return times, rows, f"CSV line {k} has {len(row)} fields, the header {len(header)}"
        try:
            values = [float(x) for x in row]
        except ValueError:
            return times, rows, f"CSV line {k} holds a field that is not a number: {row!r}"[:300]
        if not all(math.isfinite(v) for v in values):
            return times, rows, f"CSV line {k} holds a value that is not finite: {row!r}"[:300]
        if times and not values[0] > times[-1]:
            return times, rows, f"CSV line {k}: time {values[0]!r} does not increase"
        times.append(values[0])
        rows.append(dict(zip(header[1:], values[1:])))
    return times, rows, ""


def _finish(tool, fmu, proc, counts, csv_path, *, expected_rows, reference, tolerance=(ABS_TOL, REL_TOL)):
    """The :class:`ToolRun` of ``tool`` on ``fmu``: its process ``proc``, the ``counts`` it
    reported (FMU problems, tool warnings, tool errors) and the CSV it wrote, compared with
    the project's own run (``reference``) within ``tolerance`` when it has ``expected_rows``
    rows."""
    data = _read_capped(csv_path, CSV_CAP)
    times, rows, problem = _csv_table(data, _outputs(fmu))
    if proc.flooded:
        problem = f"it printed more than {OUTPUT_CAP} bytes (killed)"
    deviation = None
    if not problem and len(rows) == expected_rows:
        problem, deviation = compare(fmu, times, rows, reference, tolerance)
    fmu_problems, tool_warnings, tool_errors = counts
    return ToolRun(tool=tool, fmu=fmu.name, returncode=proc.returncode, fmu_problems=fmu_problems,
                   tool_warnings=tool_warnings, tool_errors=tool_errors, rows=len(rows),
                   expected_rows=expected_rows, csv=data or b"", problem=problem, deviation=deviation)


def run_checker(checker, fmu, work, env, timeout=TIMEOUT, reference=None):
    """The FMU Compliance Checker on ``fmu`` (a :class:`ToolRun`)."""
    log, csv_path = work / f"{fmu.stem}.chk.log", work / f"{fmu.stem}.chk.csv"
    proc = _tool("the checker", fmu, [checker, "-l", "3", "-h", str(H), "-e", str(log), "-o", str(csv_path),
                                      str(fmu)], work, env, timeout)
    text = (_read_capped(log, LOG_CAP) or b"").decode(errors="replace")
    m = _SUMMARY.search(text)
    counts = tuple(map(int, m.groups())) if m else (-1, -1, -1)  # no summary: not passed
    return _finish("checker", fmu, proc, counts, csv_path, expected_rows=CHECKER_ROWS, reference=reference)


def run_fmusim(fmusim, fmu, work, env, timeout=TIMEOUT, reference=None, *, me=False):
    """fmusim on ``fmu`` (a :class:`ToolRun`; ``fmu_problems``: the lines it logged), as
    co-simulation, or with ``me`` as Model Exchange on CVODE with ME_INPUTS held (tool
    "fmusim ME", compared with ``reference(fmu, times, inputs=...)`` within the ME
    tolerance)."""
    tag, tool, tolerance, mode = "sim", "fmusim", (ABS_TOL, REL_TOL), ["--interface-type", "cs"]
    if me:
        held = {n: v for n, v in ME_INPUTS.items() if n in _inputs(fmu)}
        tag, tool, tolerance = "me", "fmusim ME", (ME_ABS_TOL, ME_REL_TOL)
        mode = ["--interface-type", "me", "--solver", "cvode", "--tolerance", ME_TOLERANCE]
        mode += [w for n, v in held.items() for w in ("--start-value", n, repr(v))]
        if reference is not None and held:
            reference = functools.partial(reference, inputs=held)
    log, csv_path = work / f"{fmu.stem}.{tag}.log", work / f"{fmu.stem}.{tag}.csv"
    proc = _tool(tool, fmu, [fmusim, *mode, "--log-level", "ok", "--logging-on", "--log-file", str(log),
                             "--output-file", str(csv_path), str(fmu)], work, env, timeout)
    text = _read_capped(log, LOG_CAP)
    logged = len(text.splitlines()) if text is not None else LOG_CAP  # a flood: not passed
    printed = len((proc.stdout + proc.stderr).splitlines())
    return _finish(tool, fmu, proc, (logged + printed, 0, 0), csv_path, expected_rows=FMUSIM_ROWS,
                   reference=reference, tolerance=tolerance)


@dataclass(frozen=True)
class StateRun:
    """fmusim's state round trip on one FMU: exit codes of A, B, C, serialised state size,
    B's rows and whether they are C's rows after the split."""

    fmu: str
    returncodes: tuple
    state_bytes: int
    rows: int
    same: bool

    @property
    def passed(self):
        """The verdict, from the numbers above."""
        return self.returncodes == (0, 0, 0) and self.same and self.rows > 0


def _held_inputs(fmu, path):
    """A fmusim input file holding input k of ``fmu`` at 0.1 (k+1) from 0 to STATE_STOP."""
    from fmpy import read_model_description
    names = [v.name for v in read_model_description(str(fmu), validate=False).modelVariables
             if v.causality == "input"]
    values = [repr(0.1 * (k + 1)) for k in range(len(names))]
    path.write_text(",".join(['"time"'] + [f'"{n}"' for n in names]) + "\n" +
                    "".join(",".join([t] + values) + "\n" for t in ("0", str(STATE_STOP))))
    return path


def run_state_round_trip(fmusim, fmu, work, env, timeout=TIMEOUT):
    """Runs A, B and C of ``--state`` on ``fmu`` (a :class:`StateRun`)."""
    stem, state = fmu.stem, work / f"{fmu.stem}.state"
    base = [fmusim, "--interface-type", "cs", "--output-interval", STATE_INTERVAL,
            "--input-file", str(_held_inputs(fmu, work / f"{stem}.in.csv"))]
    runs = {"a": ["--stop-time", str(STATE_SPLIT), "--final-fmu-state-file", str(state)],
            "b": ["--start-time", str(STATE_SPLIT), "--stop-time", str(STATE_STOP),
                  "--initial-fmu-state-file", str(state)],
            "c": ["--stop-time", str(STATE_STOP)]}
    codes, rows = [], {}
    for tag, extra in runs.items():
        out = work / f"{stem}.{tag}.csv"
        proc = _tool(f"fmusim (--state, run {tag.upper()})", fmu,
                     base + ["--output-file", str(out), *extra, str(fmu)], work, env, timeout)
        codes.append(proc.returncode if not proc.flooded else "flooded")
        rows[tag] = (_read_capped(out, CSV_CAP) or b"").splitlines()
    after = [k for k, row in enumerate(rows["c"]) if row.split(b",")[0] == str(STATE_SPLIT).encode()]
    same = bool(after) and len(rows["b"]) > 2 and rows["b"][0] == rows["c"][0] and \
        rows["b"][2:] == rows["c"][after[0] + 1:]  # B's row 1 is its start point, t = 1 s
    return StateRun(fmu.name, tuple(codes), state.stat().st_size if state.is_file() else 0,
                    max(len(rows["b"]) - 2, 0), same)


def _check_versions(fmus, fmi):
    """ConfigError unless every one of ``fmus`` that has a readable model description
    declares the FMI version ``fmi`` (2 or 3) asks for."""
    want = FMI_VERSIONS[fmi]
    for fmu in fmus:
        md = _description(fmu)
        if md is not None and md.fmiVersion != want:
            other = next((k for k, v in FMI_VERSIONS.items() if v == md.fmiVersion), None)
            hint = f" (run fmi-check --fmi {other} on it)" if other else ""
            raise ConfigError(f"fmi-check --fmi {fmi}: {fmu} is an FMI {md.fmiVersion} FMU, not "
                              f"{want}{hint}")


def _model_exchange(fmu):
    """Whether ``fmu`` declares Model Exchange."""
    md = _description(fmu)
    return md is not None and md.modelExchange is not None


def check_fmus(fmu_dir, checker=None, fmusim=None, state=False, timeout=TIMEOUT,
               reference=project_reference, *, fmi=2):
    """Run the given tools on every FMU in ``fmu_dir``.

    Parameters
    ----------
    fmu_dir : path
        A directory of built FMUs (``python -m orchestrator build`` writes ``fmus/`` and
        ``fmus/fmi3/``).
    checker, fmusim : path or None
        The FMU Compliance Checker's executable and fmusim's; at least one (ConfigError).
        With ``fmi=3`` the checker is not run (a :class:`Skipped`), so fmusim is needed.
    state : bool
        Also fmusim's state round trip on every FMU (needs ``fmusim``; ConfigError).
    timeout : float
        [s] Most one tool run on one FMU may take (ToolError naming both, the tool's
        process group killed); finite and > 0 (ConfigError).
    reference : callable or None
        ``reference(fmu, times)``, and ``reference(fmu, times, inputs={name: value})`` for
        the Model Exchange runs: the values each CSV row must hold (default: the project's
        own run, :func:`project_reference`); None: not compared.
    fmi : {2, 3}
        The FMI version every FMU of ``fmu_dir`` must declare (ConfigError naming the
        first that does not).

    Returns
    -------
    list of ToolRun, StateRun and Skipped
        The Skipped tool first; then one ToolRun per tool and FMU (and a "fmusim ME" one
        after the co-simulation run of an FMU that declares Model Exchange), then
        (``state``) one StateRun per FMU, in name order.
    """
    if fmi not in FMI_VERSIONS:
        raise ConfigError(f"fmi-check --fmi must be one of {', '.join(map(str, FMI_VERSIONS))}, got {fmi!r}")
    checker = _executable(checker, "--checker")
    fmusim = _executable(fmusim, "--fmusim")
    if checker is None and fmusim is None:
        raise ConfigError("fmi-check needs --checker PATH (or $AGV_FMUCHECK) or --fmusim PATH "
                          "(or $AGV_FMUSIM): neither tool is part of this project")
    if fmi == 3 and fmusim is None:
        raise ConfigError(f"fmi-check --fmi 3 needs --fmusim PATH (or $AGV_FMUSIM): {CHECKER_FMI}")
    if state and fmusim is None:
        raise ConfigError("fmi-check --state needs --fmusim PATH (or $AGV_FMUSIM)")
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or \
            not (math.isfinite(timeout) and timeout > 0):
        raise ConfigError(f"fmi-check --timeout must be a finite number of seconds > 0, got {timeout!r}")
    fmus = sorted(Path(fmu_dir).resolve().glob("*.fmu"))  # absolute: each tool runs in the temp dir
    if not fmus:
        raise ConfigError(f"no .fmu files in {fmu_dir} (python -m orchestrator build)")
    _check_versions(fmus, fmi)
    runs = []
    if fmi == 3 and checker:
        runs.append(Skipped("checker", f"not run with --fmi 3: {CHECKER_FMI}"))
        checker = None
    env = dict(os.environ, **_host_environment(fmus))
    from orchestrator.files import private_temporary
    with private_temporary("fmi-check") as tmp:  # in this process's private, marked directory
        work = Path(tmp)
        for fmu in fmus:
            if checker:
                runs.append(run_checker(checker, fmu, work, env, timeout, reference))
            if fmusim:
                runs.append(run_fmusim(fmusim, fmu, work, env, timeout, reference))
                if _model_exchange(fmu):
                    runs.append(run_fmusim(fmusim, fmu, work, env, timeout, reference, me=True))
        if state:
            runs += [run_state_round_trip(fmusim, fmu, work, env, timeout) for fmu in fmus]
    return runs


def twin_pairs(runs):
    """``{(tool, python FMU, native FMU): identical CSVs?}`` for every pair in ``runs`` (a
    native twin is the pythonfmu FMU's name with ``C`` before ``.fmu``)."""
    by = {(r.tool, r.fmu): r for r in runs if isinstance(r, ToolRun)}
    out = {}
    for (tool, name), r in sorted(by.items()):
        twin = by.get((tool, name[:-4] + "C.fmu"))
        if twin is not None:
            out[(tool, name, twin.fmu)] = bool(r.csv) and r.csv == twin.csv
    return out


def report(runs):
    """The table of ``runs`` (text) and whether everything passed: every run and every twin
    pair (the verdicts computed from the numbers printed beside them)."""
    states = [r for r in runs if isinstance(r, StateRun)]
    skipped = [f"{r.tool}: {r.reason}" for r in runs if isinstance(r, Skipped)]
    runs = [r for r in runs if isinstance(r, ToolRun)]
    lines = skipped + ([""] if skipped else [])
    lines += ["| tool | FMU | exit | FMU warnings+errors (fmusim: lines logged) | tool warnings "
              "| tool errors | rows (expected) | verdict | max abs. deviation from the project's run |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        lines.append(f"| {r.tool} | {r.fmu} | {r.returncode} | {r.fmu_problems} | "
                     f"{r.tool_warnings} | {r.tool_errors} | {r.rows} ({r.expected_rows}) | "
                     f"{'passed' if r.passed else 'FAILED'} | "
                     f"{'-' if r.deviation is None else f'{r.deviation:.3g}'} |")
    problems = [f"- {r.tool} on {r.fmu}: {r.problem}" for r in runs if r.problem]
    if problems:
        lines += ["", "Not passed besides the numbers:"] + problems
    pairs = twin_pairs(runs)
    lines += ["", "| tool | pythonfmu FMU | native twin | same CSV bytes |", "|---|---|---|---|"]
    lines += [f"| {t} | {p} | {c} | {'yes' if same else 'NO'} |" for (t, p, c), same in pairs.items()]
    if states:
        lines += ["", f"| FMU | exit A/B/C | state [bytes] | rows of B after {STATE_SPLIT} s | "
                  "B = C | verdict |", "|---|---|---|---|---|---|"]
        lines += [f"| {r.fmu} | {'/'.join(map(str, r.returncodes))} | {r.state_bytes} | {r.rows} | "
                  f"{'yes' if r.same else 'NO'} | {'passed' if r.passed else 'FAILED'} |" for r in states]
    ok = all(r.passed for r in runs + states) and all(pairs.values())
    passed = sum(r.passed for r in runs)
    lines += ["", f"{passed} of {len(runs)} tool runs passed, {sum(pairs.values())} of "
              f"{len(pairs)} twin pairs identical"
              + (f", {sum(r.passed for r in states)} of {len(states)} state round trips passed"
                 if states else "") + f": {'all passed' if ok else 'NOT all passed'}"]
    return "\n".join(lines), ok
