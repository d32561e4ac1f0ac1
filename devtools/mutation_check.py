"""Mutation check of the laws, their C twins, the metrics and the fitness functions.

    python devtools/mutation_check.py [--only NAME ...] [--list] [--sample N [--offset K]]
                                   [--out FILE]

Each mutant changes one operator, number or function name on one line of a target region
(a Python function or template, a C function) and runs that target's fast tests on a copy
of the project (git ls-files into a temporary directory: the checkout is never changed);
the mutant is *killed* if a test fails, a *survivor* if all pass. The C targets rebuild
their FMU through the tests' own fixture (the copy's FMU directory persists across mutants,
so only the mutated FMU is rebuilt). Prints each survivor and the score, and with
``--out`` writes them as a Markdown table. Run from the project root with the test extras
installed; a full run takes about 30-60 min on 2 cores.
"""

import argparse
import ast
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Target:
    """Regions of one file (function names, or module-level names for templates) and the
    tests that must kill every mutant in them."""

    name: str
    path: str
    regions: tuple
    tests: tuple


LAW_TESTS = ("tests/laws/test_plant_laws.py",)
TARGETS = (
    Target("plant", "sources/agv_laws/plant.py",
           ("sgn", "derivatives", "rk4_step", "clamp_steering", "advance", "constants",
            "_STAGE", "_STATE", "_UPDATE", "_FAST", "fast_source"), LAW_TESTS),
    Target("control", "sources/agv_laws/control.py",
           ("tracking_errors", "controlled_point", "lpc", "lpc_step", "inverse_kinematics"),
           ("tests/laws/test_control_laws.py",)),
    Target("tricycle", "sources/agv_laws/tricycle.py",
           ("body_point", "jacobian", "jacobian_inverse", "tricycle_lpc", "drive_speed",
            "steering_reference", "steering_rate", "tricycle_step"),
           tuple(f"tests/laws/test_tricycle.py::test_{t}" for t in (
               "jacobian_29_times_its_inverse_is_the_identity", "30_hand_worked_heading_zero",
               "30_hand_worked_quarter_turn",
               "30_realised_gives_the_commanded_point_velocity_and_31_form_1_is_consistent",
               "31_both_forms_hand_worked", "32_at_rest_holds_the_present_steering_angle",
               "32_for_u1_negative_keeps_the_half_plane",
               "32_no_full_turn_across_the_atan2_branch_cut",
               "steering_reference_is_saturated_to_the_limits", "steering_loop_hand_worked",
               "fused_step_is_bitwise_the_readable_laws"))),
    Target("plant-c", "sources/c/AgvPlantC.c", ("STAGE", "step", "outputs", "initialize"),
           ("tests/native/test_native.py::test_plant_computes_the_same_doubles",)),
    Target("lpc-c", "sources/c/LpcTrackerC.c", ("step",),
           ("tests/native/test_native.py::test_trackers_compute_the_same_doubles",)),
    Target("tricycle-c", "sources/c/LpcTricycleTrackerC.c", ("step",),
           ("tests/native/test_native.py::test_trackers_compute_the_same_doubles",
            "tests/native/test_native.py::test_tricycle_twins_hold_the_steering_angle_at_rest")),
    Target("pi", "sources/agv_laws/control.py", ("PiController",),
           ("tests/laws/test_control_laws.py::test_pi_15_17_hand_worked_with_conditional_integration",)),
    Target("pid", "sources/agv_laws/control.py", ("PidTracker",),
           ("tests/laws/test_control_laws.py::test_pid_43_hand_worked",)),
    Target("planner", "sources/agv_laws/curves.py",
           ("circle", "ellipse", "lemniscate", "arc_length_closed_form", "ArcLengthCurve",
            "signed_distance", "foot_newton", "_foot_bracketed", "closest_global", "_before",
            "_f", "PathProjection", "_chebyshev_to_monomial", "_gauss_legendre_length",
            "unwrap"), ("tests/laws/test_curves.py",)),
    Target("guidance", "sources/agv_laws/guidance.py", ("GuidanceSensor",),
           ("tests/laws/test_curves.py",)),
    Target("pi-c", "sources/c/PiSpeedControllerC.c", ("step",),
           ("tests/native/test_c_pi.py::test_c_and_python_pi_give_identical_torques_step_by_step",
            "tests/native/test_c_pi.py::test_c_and_python_pi_agree_at_the_limits")),
    Target("pid-c", "sources/c/PidTrackerC.c", ("step",),
           tuple(f"tests/native/test_native.py::test_trackers_compute_the_same_doubles"
                 f"[PidTracker.fmu-parameters{k}]" for k in (2, 3, 4))),
    Target("planner-c", "sources/c/TrajectoryPlannerC.c",
           ("deriv", "frame", "speed", "length", "segment", "tau_newton", "chebyshev_fit",
            "segment_inverse", "tau_at", "sample", "segment_forward", "arc_length_of",
            "signed_distance", "foot_f", "foot_bracketed", "before", "closest_global",
            "project", "arc_length", "publish", "sensed_point", "step"),
           ("tests/native/test_native.py::test_planner_computes_the_same_doubles",
            "tests/native/test_native.py::test_planner_guidance_computes_the_same_doubles")),
    Target("metrics", "orchestrator/outputs/metrics.py", ("tracking_metrics", "block_metrics"),
           ("tests/outputs/test_metrics.py",)),
    Target("fitness", "orchestrator/tuning/fitness.py",
           ("lost_penalty", "fitness_44", "fitness_19"), ("tests/tuning/test_fitness.py",)),
)

# (pattern, replacement) on the code part of a line; each match is one mutant
OPERATORS = (
    (r" \+ ", " - "), (r" - ", " + "), (r" \* ", " / "), (r" / ", " * "), (r" \*\* ", " * "),
    (r" < ", " <= "), (r" <= ", " < "), (r" > ", " >= "), (r" >= ", " > "),
    (r" == ", " != "), (r" != ", " == "), (r"\band\b", "or"), (r"\bor\b", "and"),
    (r"\bcos\(", "sin("), (r"\bsin\(", "cos("), (r"\bmin\(", "max("), (r"\bmax\(", "min("),
    (r"(?:\bnp\.|\bmath\.|\b)(?:abs|fabs|tanh|sqrt)\(", "("),
)
NUMBER = re.compile(r"(?<![\w.])(\d+\.\d*(?:e-?\d+)?)(?![\w.])")


def python_regions(text, names):
    """Line ranges (1-based, inclusive) of the named functions / module-level assignments,
    without docstrings."""
    tree = ast.parse(text)
    lines = set()
    for node in ast.walk(tree):
        name = getattr(node, "name", None)
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            name = node.targets[0].id
        if name in names and hasattr(node, "end_lineno"):
            span = set(range(node.lineno, node.end_lineno + 1))
            for inner in ast.walk(node):  # the docstrings of the node and of its methods
                body = getattr(inner, "body", None)
                if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                        and isinstance(body[0].value, ast.Constant):
                    span -= set(range(body[0].lineno, body[0].end_lineno + 1))
                if isinstance(inner, (ast.FunctionDef, ast.ClassDef)):
                    span.discard(inner.lineno)  # the def / class line
            lines |= span
    return lines


def c_regions(text, names):
    """Line ranges of the named C functions or macros (to the closing brace at column 0 or
    the macro's last continued line)."""
    lines, src = set(), text.splitlines()
    for name in names:
        for i, line in enumerate(src):
            if re.match(rf"(static .*\b{name}\(|#define {name}\()", line):
                j = i
                if line.startswith("#define"):
                    while src[j].rstrip().endswith("\\"):
                        j += 1
                else:
                    while src[j] != "}":
                        j += 1
                lines |= set(range(i + 2, j + 2))  # body lines, 1-based
                break
    return lines


def code_part(line, c):
    """The line without its comment (and without string literals in Python but inside
    the generated-code templates, which are code)."""
    if c:
        line = re.sub(r"/\*.*?(\*/|$)", "", line)
        return line.split("//")[0]
    return line.split("  #")[0]


def mutants(target, root=ROOT):
    """``(line number, original line, mutated line)`` of every mutant of ``target`` in the
    project at ``root``."""
    text = (root / target.path).read_text()
    c = target.path.endswith(".c")
    lines = (c_regions if c else python_regions)(text, set(target.regions))
    src = text.splitlines()
    out = []
    for n in sorted(lines):
        line = src[n - 1]
        code = code_part(line, c)
        if not code.strip() or code.strip().startswith(("#", "\"\"\"", "*", "/*")):
            continue
        if re.search(r"\b(agv_fail|raise|ValueError|f\"|return agv_fail)", code):
            continue  # messages: checked by the error tests, not the numbers
        for pattern, repl in OPERATORS:
            for m in re.finditer(pattern, code):
                out.append((n, line, line[:m.start()] + repl + line[m.end():]))
        for m in NUMBER.finditer(code):
            value = float(m.group(1))
            new = repr(value + 1.0) if value != 1.0 else "2.0"
            out.append((n, line, line[:m.start()] + new + line[m.end():]))
    return out


def copy_project(dest):
    """The tracked files of the checkout, with the working tree's contents."""
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for f in filter(None, files):
        if (ROOT / f).is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, dest / f)


def run_tests(work, tests, env, timeout=900):
    """True if every test passes (the mutant survives) within ``timeout`` seconds."""
    r = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                        "-m", "not slow", *tests], cwd=work, env=env, capture_output=True,
                       timeout=timeout)
    return r.returncode == 0


HANG = 5.0  # a mutant's tests taking this many times the unmutated run (at least 60 s) hang


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="target names (default: all)")
    ap.add_argument("--list", action="store_true", help="list the mutants, run nothing")
    ap.add_argument("--out", help="write the score and survivors as Markdown here")
    ap.add_argument("--sample", type=int, default=1, metavar="N",
                    help="run every N-th mutant only (a quicker, deterministic sample)")
    ap.add_argument("--offset", type=int, default=0, metavar="K",
                    help="with --sample N, start at the K-th mutant (0 <= K < N): runs with "
                         "offsets 0..N-1 together cover every mutant once")
    args = ap.parse_args(argv)
    targets = [t for t in TARGETS if not args.only or t.name in args.only]
    if args.list:
        for t in targets:
            for n, _old, new in mutants(t):
                print(f"{t.path}:{n}: {new.strip()}")
        return 0
    work = Path(tempfile.mkdtemp(prefix="agv-mutation-"))
    try:
        copy_project(work)
        env = dict(os.environ, AGV_COSIM_FMU_DIR=str(work / "fmus-mutation"),
                   PYTHONPATH=os.pathsep.join([str(work), str(work / "sources")]))
        limit = {}
        for t in targets:  # the unmutated project must pass first (its time sets the limit)
            t_start = time.time()
            if not run_tests(work, t.tests, env):
                print(f"{t.name}: the tests fail without a mutation", file=sys.stderr)
                return 2
            limit[t.name] = max(60.0, HANG * (time.time() - t_start))
        rows, killed, total, t0 = [], 0, 0, time.time()
        for t in targets:
            path = work / t.path
            original = path.read_text()
            src = original.splitlines(keepends=True)
            t_killed = t_total = 0
            for n, old, new in mutants(t, work)[args.offset::args.sample]:  # the copy's lines
                mutated = src[:n - 1] + [new + "\n"] + src[n:]
                path.write_text("".join(mutated))
                try:
                    survived = run_tests(work, t.tests, env, limit[t.name])
                except subprocess.TimeoutExpired:
                    survived = False  # a mutant that hangs the tests is detected (killed)
                finally:
                    path.write_text(original)
                t_total += 1
                if survived:
                    rows.append((t.name, f"{t.path}:{n}", old.strip(), new.strip()))
                    print(f"SURVIVED {t.path}:{n}: {new.strip()}", flush=True)
                else:
                    t_killed += 1
            print(f"{t.name}: {t_killed}/{t_total} killed", flush=True)
            killed += t_killed
            total += t_total
        score = 100.0 * killed / max(total, 1)
        print(f"mutation score {score:.1f} % ({killed}/{total} killed) in "
              f"{time.time() - t0:.0f} s")
        if args.out:
            with open(args.out, "w") as f:
                f.write(f"Mutation score: {score:.1f} % ({killed} of {total} mutants killed; "
                        f"targets {', '.join(t.name for t in targets)}"
                        + (f"; every {args.sample}th mutant from the {args.offset}th"
                           if args.sample > 1 else "")
                        + ").\n\n")
                f.write("| target | line | original | mutant |\n|---|---|---|---|\n")
                for name, where, old, new in rows:
                    f.write(f"| {name} | {where} | `{old}` | `{new}` |\n")
        return 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
