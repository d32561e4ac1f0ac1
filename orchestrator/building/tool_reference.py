"""The project's own run of an FMU, which ``fmi-check`` (:mod:`.fmi_tools`) compares each
tool's CSV with: this project's FMI 2.0 / 3.0 master (orchestrator.cosim.fmi) stepping the FMU
alone at H from 0, inputs at their start values or held at given values, and the comparison
of a tool's rows with it."""

H = 0.001  # [s] the communication step of the tools' runs and of the project's run
REL_TOL, ABS_TOL = 1e-6, 1e-9  # a tool's value against the project's run (printed digits)


def project_reference(fmu, times, inputs=None):
    """The project's own run of ``fmu`` as the tools run it (inputs at their start values,
    or held at ``inputs``, ``{name: value}``, set before initialisation as fmusim's
    ``--start-value`` sets them; from 0 at the H step, this project's FMI 2.0 or 3.0 master,
    orchestrator.cosim.fmi, co-simulation): ``{output: value}`` at each of ``times`` (each
    on the H grid), in order."""
    from orchestrator.cosim.fmi import FmuFile, Slave, extraction_for
    f = FmuFile(str(fmu))
    outputs = [v for v in f.md.modelVariables if v.causality == "output"]
    names, vr = [v.name for v in outputs], [v.valueReference for v in outputs]
    refs = {v.name: v.valueReference for v in f.md.modelVariables}
    steps = [round(t / H) for t in times]
    s = Slave("reference", f, extraction_for(f), logging_on=False)
    out = []
    try:
        if inputs:
            s.call("setReal", [refs[n] for n in inputs], [float(x) for x in inputs.values()])
        s.call("setupExperiment", None, 0.0, None)
        s.call("enterInitializationMode")
        s.call("exitInitializationMode")
        s.initialized = True
        n = 0
        for k in steps:
            while n < k:
                s.call("doStep", n * H, H)
                n += 1
            out.append(dict(zip(names, s.call("getReal", vr))))
    finally:
        s.free()
    return out


def compare(fmu, times, rows, reference, tolerance=(ABS_TOL, REL_TOL)):
    """(problem, deviation): problem "" if the tool's rows are the project's run of ``fmu``
    (``reference``) within ``tolerance`` (absolute, relative) at every row, else where they
    first differ; deviation the largest absolute difference of any value (None: not
    compared)."""
    if reference is None or not rows:
        return "", None
    off = next((t for t in times if abs(t - round(t / H) * H) > 1e-9 * max(1.0, t)), None)
    if off is not None:
        return f"time {off!r} is not on the {H:g} s grid of the project's run", None
    try:
        ref = reference(fmu, times)
    except Exception as exc:  # an FMU the project cannot run is not passed
        return f"the project's own run of it failed: {' '.join(str(exc).split())}"[:300], None
    abs_tol, rel_tol = tolerance
    problem, deviation = "", 0.0
    for t, row, want in zip(times, rows, ref):
        for name, value in row.items():
            w = want.get(name)
            if w is not None:
                deviation = max(deviation, abs(value - w))
            if not problem and (w is None or not abs(value - w) <= abs_tol + rel_tol * abs(w)):
                problem = f"at t = {t:g} s {name} is {value!r}, the project's run gives {w!r}"
    return problem, deviation
