"""Model descriptions validated beyond the XSD (issue 20, findings 3, 12 and the size part of
14): each hostile model description is the native PI controller's with one edit; the FMU is
refused when it is read, in one line naming the FMU and the variable, before anything runs."""

import os
import subprocess
import sys
import zipfile

import pytest
from conftest import error_line

from orchestrator.cosim.fmi import FmuFile
from orchestrator.errors import FmuFileError
from orchestrator.paths import ROOT

PI = "PiSpeedControllerC.fmu"
QUICK = ["--stop", "0.2", "--no-plot", "--fmus", "native"]


def rewrite(src, dst, edit):
    """Copy FMU ``src`` to ``dst`` with its modelDescription.xml passed through ``edit``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return dst


def append(xml):
    return lambda md: md.replace("\t</ModelVariables>", xml + "\n\t</ModelVariables>")


def attr(old, new):
    return lambda md: md.replace(old, new, 1)


def sv(name, vr, causality, variability, initial=None, start="0"):
    init = f' initial="{initial}"' if initial else ""
    st = f' start="{start}"' if start is not None else ""
    return (f'<ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
            f'variability="{variability}"{init}><Real{st}/></ScalarVariable>')


CASES = {  # name: (edit, words of the one-line error)
    # finding 3: a second "M" (the measured wheel speed's value reference) would be wired as
    # the torque by a connection by name
    "duplicate name": (append(sv("M", 4, "output", "continuous", "exact")),
                       "two variables are named 'M'"),
    "parameter alias": (append(sv("Kp_alias", 0, "output", "continuous", "exact")),
                        "share value reference 0"),
    "fixed input": (attr('name="v" valueReference="4" description="measured wheel speed '
                         '(previous plant step, (15)) [m/s]" causality="input" '
                         'variability="continuous"',
                         'name="v" valueReference="4" causality="input" variability="fixed" '
                         'initial="exact"'),  # with initial given, fmpy does not check
                    "'v' has causality 'input' with variability 'fixed'"),
    "calculated parameter": (append(sv("P", 9, "parameter", "fixed", "calculated", None)),
                             "'P' (parameter, fixed) has initial 'calculated'"),
    "calculated with start": (append(sv("y", 9, "output", "continuous", "calculated")),
                              "'y' (output, initial calculated) must not have a start"),
    "parameter without start": (append(sv("P", 9, "parameter", "fixed", None, None)),
                                "'P' (parameter, initial exact) needs a start"),
    "newline in name": (append(sv("a&#10;b", 9, "output", "continuous", "exact")),
                        "holds a control character"),
    "too many": (append("".join(sv(f"y{i}", 100 + i, "output", "continuous", "exact")
                                for i in range(10_001))), "at most 10000 are accepted"),
}


@pytest.fixture(scope="module")
def bad_fmus(fmu_dir, tmp_path_factory):
    d = tmp_path_factory.mktemp("md")
    return {name: rewrite(fmu_dir / PI, d / f"{i}.fmu", edit)
            for i, (name, (edit, _)) in enumerate(CASES.items())}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_model_description_that_breaks_fmi_rules_is_refused(bad_fmus, case):
    """The class: every rule of orchestrator.cosim.model_checks, one violation each."""
    with pytest.raises(FmuFileError) as exc:
        FmuFile(bad_fmus[case])
    text = str(exc.value)
    assert CASES[case][1] in text and os.path.basename(bad_fmus[case]) in text, text
    assert "\n" not in text and len(text) < 400


def test_the_projects_fmus_pass_the_checks(fmu_dir):
    """No false alarm: every FMU the project builds follows the rules."""
    for f in sorted(fmu_dir.glob("*.fmu")):
        FmuFile(f)


@pytest.mark.subprocess
def test_a_replacement_repeating_a_variable_name_is_refused_before_the_run(bad_fmus, tmp_path):
    """Finding 3 from the command line: exit 2, one line, nothing written."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "run", "circle", *QUICK,
                           "--replace", f"pi_left={bad_fmus['duplicate name']}", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "two variables are named 'M'" in error_line(proc.stderr)
    assert not out.exists()


@pytest.mark.subprocess
def test_an_fmu_with_100000_outputs_is_refused_not_allocated(fmu_dir, tmp_path):
    """Finding 14 (size): 100 000 outputs would make the recorder allocate 65536 rows x
    100 000 columns x 8 B = 48.8 GiB; the model description is refused when it is read."""
    big = rewrite(fmu_dir / PI, tmp_path / "big.fmu",
                  append("".join(sv(f"y{i}", 100 + i, "output", "continuous", "exact")
                                 for i in range(100_000))))
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "run", "circle", *QUICK,
                           "--replace", f"pi_left={big}", "--out", str(tmp_path / "o")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert "declares 100006 variables; at most 10000" in error_line(proc.stderr)


def test_the_recorder_chunk_is_bounded_in_bytes():
    """The recorder's memory stays bounded whatever the column count (64 MiB a chunk)."""
    from orchestrator.cosim.recording import CHUNK_BYTES, Recording
    r = Recording(60_000, 1e-3)
    assert r.buf.nbytes <= CHUNK_BYTES and len(r.buf) >= 1
    assert len(Recording(38, 1e-3).buf) == 1 << 16  # the usual run keeps its chunk size


# ------------------------------------------------------------------ the project's own FMUs

def _references(path):
    """[(type, value reference, name, causality)] of every variable of FMU ``path``, from
    its modelDescription.xml read directly (not through the checks under test)."""
    import xml.etree.ElementTree as ET
    root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    return [(next(c.tag for c in v), int(v.get("valueReference")), v.get("name"),
             v.get("causality", "local")) for v in root.iter("ScalarVariable")]


def test_every_fmu_of_both_sets_has_value_references_unique_per_type(fmu_dir):
    """Issue 20: in each of the 20 FMUs (10 pythonfmu, 10 native twins) no two variables of
    one type share a value reference, read-only ones (outputs, calculated parameters)
    included, and each twin has exactly its Python FMU's references."""
    from orchestrator.cosim.system import NATIVE_TWINS
    assert len(NATIVE_TWINS) == 10
    for python, native in NATIVE_TWINS.items():
        refs = {}
        for name in (python, native):
            rows = _references(fmu_dir / name)
            keys = [(t, vr) for t, vr, _, _ in rows]
            dupes = sorted({k for k in keys if keys.count(k) > 1})
            assert not dupes, f"{name}: value references shared: {dupes}"
            assert {c for *_, c in rows} & {"output", "calculatedParameter"}, name  # read-only
            refs[name] = sorted((t, vr, n) for t, vr, n, _ in rows)
        assert refs[python] == refs[native], native


def test_the_build_refuses_a_description_with_an_alias(fmu_dir):
    """The build's guard (both twins take the pythonfmu description's references): an output
    that aliases another output's Real reference is a BuildError naming both; the same
    reference in another type is no alias."""
    import xml.etree.ElementTree as ET

    from orchestrator.building.model_description import check_unique_references
    from orchestrator.errors import BuildError
    md = zipfile.ZipFile(fmu_dir / "PiSpeedController.fmu").read("modelDescription.xml").decode()
    check_unique_references(ET.fromstring(md))  # the real one passes
    out_vr = next(vr for t, vr, n, c in _references(fmu_dir / "PiSpeedController.fmu")
                  if c == "output")
    other_type = md.replace("\t</ModelVariables>", f'<ScalarVariable name="n" valueReference='
                            f'"{out_vr}" causality="output" variability="discrete" '
                            'initial="exact"><Integer start="0"/></ScalarVariable>\n'
                            "\t</ModelVariables>")
    check_unique_references(ET.fromstring(other_type))
    alias = append(sv("M_copy", out_vr, "output", "continuous", "exact"))(md)
    with pytest.raises(BuildError, match=rf"'M_copy' share the Real value reference {out_vr}"):
        check_unique_references(ET.fromstring(alias))
