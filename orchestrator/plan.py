"""A system as a plan for the plain C host ``sources/c/hosts/agv_system_host.c``.

``write_plan(system, out_dir)`` writes ``out_dir/plan.txt`` and unzips every FMU the system
uses into ``out_dir/fmus/<modelIdentifier>/``, so that the folder runs anywhere the FMUs'
binaries run, with no Python (``agv_system_host out_dir/plan.txt out.csv``). The plan holds
what this project's master would do: the component order (Gauss-Seidel, plant as loop
breaker), parameters (linked ones resolved), the start pose (the plant's initial pose from
the planner's first point, computed by the host after the planner's initialisation, as the
master does), the connections as indices into the output array, the coupling, multi-rate
``every``, the track-loss monitor. The C host then makes the same FMI calls in the same order as the
master, so a run of native FMUs gives the master's numbers (tests/native/test_system_host.py).

    python -m orchestrator.plan lemniscate --fmus native --out my_plan
    sources/c/hosts/agv_system_host my_plan/plan.txt my_plan/timeseries.csv
"""

import argparse
import os
import shutil
import sys
import zipfile
from pathlib import Path

from orchestrator.cosim.system import split_name, start_offset, topological_order, validate
from orchestrator.errors import AgvCosimError, ConfigError


def write_plan(system, out_dir):
    """Write the plan of ``system`` and its unzipped FMUs into ``out_dir``; return the path
    of plan.txt. ConfigError/FmuFileError for an invalid system (nothing written)."""
    system = system.copy()
    files = validate(system)
    order = topological_order(system)
    out_dir = Path(out_dir)
    index, offset = {}, 0
    outputs = {}
    for name in order:
        outs = [v for v in files[name].md.modelVariables
                if v.causality == "output" and v.type == "Real"]
        outputs[name] = outs
        for i, v in enumerate(outs):
            index[f"{name}.{v.name}"] = offset + i
        offset += len(outs)
    n_steps = round(system.stop / system.step)
    lines = ["agv-plan 1", f"# {system.label}: {', '.join(order)}", f"step {system.step!r}",
             f"steps {n_steps}", f"stop {system.stop!r}", f"coupling {system.coupling}"]
    comp, var, limit = system.monitor
    if f"{comp}.{var}" in index:
        lines.append(f"monitor {index[f'{comp}.{var}']} {float(limit)!r}")
    dirs = {}
    for name in order:
        f = files[name]
        c = system.components[name]
        model = f.model_identifier
        dirs.setdefault(os.path.realpath(f.path), model)
        lines.append(f"component {name} {model} {f.md.guid} fmus/{dirs[os.path.realpath(f.path)]} "
                     f"{c.every}")
        for pname, value in c.parameters.items():
            v = f.variables[pname]
            if v.type == "Integer":
                lines.append(f"  integer {v.valueReference} {int(value)}")
            else:
                lines.append(f"  real {v.valueReference} {float(value)!r}")
        sp = system.start_pose
        if sp is not None and split_name(sp.target[0])[0] == name:
            # system.start_values: (x0, y0, phi0) from the first point (x_d, y_d, phi_d);
            # a target parameter set explicitly keeps its value (-1: not set by the pose)
            offset = start_offset(system, files)
            targets = [-1 if split_name(t)[1] in c.parameters
                       else f.variables[split_name(t)[1]].valueReference for t in sp.target]
            lines.append(f"  pose {sp.heading} {sp.point} {offset!r} "
                         + " ".join(str(index[src]) for src in sp.source) + " "
                         + " ".join(map(str, targets)))
        for v in outputs[name]:
            lines.append(f"  output {v.valueReference} {v.name}")
        for conn in system.connections:
            if conn.dst == name:
                lines.append(f"  input {f.variables[conn.dst_var].valueReference} "
                             f"{index[f'{conn.src}.{conn.src_var}']}")
    lines.append("end")
    out_dir.mkdir(parents=True, exist_ok=True)
    for path, model in dirs.items():
        target = out_dir / "fmus" / model
        shutil.rmtree(target, ignore_errors=True)
        with zipfile.ZipFile(path) as z:
            z.extractall(target)
    plan = out_dir / "plan.txt"
    tmp = out_dir / f".plan.txt.{os.getpid()}"
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, plan)
    return plan


def main(argv=None):
    """``python -m orchestrator.plan``: the options of ``run`` (one per run setting, from
    :data:`orchestrator.defaults.OPTIONS`, and ``--set``, ``--replace``, ``--scenario``,
    ``--every``), ``--out``; ``--native`` is kept as an alias of ``--fmus native``."""
    from orchestrator.commands.options import add_system_options, system_options
    from orchestrator.config import make_system
    p = argparse.ArgumentParser(prog="python -m orchestrator.plan",
                                description="Write a system as a plan for "
                                            "sources/c/hosts/agv_system_host.c")
    add_system_options(p)
    p.add_argument("--native", dest="fmus", action="store_const", const="native",
                   help=argparse.SUPPRESS)
    p.add_argument("--out", required=True, help="output folder (plan.txt, fmus/)")
    args = p.parse_args(argv)
    try:
        print(write_plan(make_system(args.trajectory, **system_options(args)), args.out))
    except (AgvCosimError, ConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
