"""SSP 1.0 export (``export-ssp``) and import (``run --system``)."""

import math
import re
import shutil
import zipfile

import numpy as np
import pytest
from conftest import error_line
from fmpy.ssp.ssd import validate_tree
from lxml import etree

from orchestrator.cli import main
from orchestrator.cosim.master import simulate
from orchestrator.cosim.figure2 import figure2_system
from orchestrator.errors import ConfigError
from orchestrator.ssp.export import export_ssp
from orchestrator.ssp.read import read_system
from orchestrator.ssp.vocabulary import IDENT, NS, identifier

FMUS = {"TrajectoryPlanner.fmu", "LpcTracker.fmu", "InverseKinematics.fmu",
        "PiSpeedController.fmu", "AgvPlant.fmu"}
LEMNISCATE_X0 = math.sqrt(2) * 1.6  # start of (41)-(42), docs/model.md


@pytest.fixture(scope="module")
def exported(fmu_dir, tmp_path_factory):
    """The lemniscate system exported with the API, with a non-default parameter."""
    system = figure2_system("lemniscate", fmu_dir=fmu_dir)
    system.components["tracker"].parameters["K"] = 1.0
    out = tmp_path_factory.mktemp("ssp") / "lem"
    paths = export_ssp(system, out)
    return system, paths


def _ssd(paths):
    return etree.parse(str(paths["ssd"])).getroot()


def test_export_writes_ssd_fmus_parameter_sets_and_archive(exported):
    _, paths = exported
    d = paths["dir"]
    assert {p.name for p in (d / "resources").glob("*.fmu")} == FMUS
    assert {p.name for p in (d / "resources").glob("*.ssv")} == {"planner.ssv", "tracker.ssv",
                                                                "plant.ssv"}
    with zipfile.ZipFile(paths["ssp"]) as z:
        names = set(z.namelist())
        assert z.read("SystemStructure.ssd") == paths["ssd"].read_bytes()
    assert names == {"SystemStructure.ssd"} | {f"resources/{p.name}" for p in (d / "resources").iterdir()}


def test_ssd_and_ssv_follow_the_ssp_schema_with_literal_prefixes(exported):
    _, paths = exported
    validate_tree(_ssd(paths), "SystemStructureDescription.xsd")  # raises on any schema error
    for ssv in (paths["dir"] / "resources").glob("*.ssv"):
        validate_tree(etree.parse(str(ssv)).getroot(), "SystemStructureParameterValues.xsd")
        assert "<ssv:ParameterSet" in ssv.read_text()
    text = paths["ssd"].read_text()
    # libcosim and ecos look elements up by these literal qualified names
    for tag in ("<ssd:SystemStructureDescription", "<ssd:Component", "<ssd:Connector ", "<ssc:Real/>",
                "<ssc:Integer/>", "<ssd:Connection ", "<ssd:ParameterBinding "):
        assert tag in text
    assert re.search(r'<ssd:SystemStructureDescription [^>]*version="1.0"', text)
    assert re.search(r'<osp:FixedStepAlgorithm baseStepSize="0.001" numWorkerThreads="0"/>', text)


def test_names_are_identifiers_and_the_label_is_kept(exported):
    """OMSimulator refuses an SSD, system or component name that is not an identifier
    ([A-Za-z][A-Za-z0-9_]*): the label's '-' becomes '_' in both names, the label itself is
    in the org.agv-cosim annotation, and every component name is an identifier."""
    _, paths = exported
    root = _ssd(paths)
    assert root.get("name") == root.find("ssd:System", NS).get("name") == "lemniscate_lpc"
    names = [c.get("name") for c in root.iterfind(".//ssd:Component", NS)]
    assert len(names) == 6 and all(IDENT.match(n) for n in names)
    assert root.find(".//agv:Master", NS).get("label") == "lemniscate-lpc"


@pytest.mark.parametrize("label, name", [
    ("lemniscate-lpc-native", "lemniscate_lpc_native"),
    ("circle-pid+pi_left=PiSpeedControllerC", "circle_pid_pi_left_PiSpeedControllerC"),
    ("3-curves", "agv_3_curves"),  # an identifier starts with a letter
    ("_x", "agv__x"),
    ("plain_Name9", "plain_Name9"),
])
def test_identifier_maps_every_other_character(label, name):
    assert identifier(label) == name and IDENT.match(name)


def test_a_label_that_is_no_identifier_survives_the_round_trip(fmu_dir, tmp_path):
    system = figure2_system("circle", fmu_dir=fmu_dir)
    system.label = "circle-lpc+pi_left=PiSpeedControllerC"
    paths = export_ssp(system, tmp_path / "c")
    assert _ssd(paths).get("name") == "circle_lpc_pi_left_PiSpeedControllerC"
    assert paths["ssp"].name == "circle-lpc+pi_left=PiSpeedControllerC.ssp"
    assert read_system(paths["ssp"]).label == system.label


def test_a_component_name_that_is_no_identifier_is_refused(fmu_dir, tmp_path, capsys):
    system = figure2_system("circle", fmu_dir=fmu_dir)
    system.components = {("pi-left" if n == "pi_left" else n): c
                         for n, c in system.components.items()}
    with pytest.raises(ConfigError, match=r"component name 'pi-left' cannot be exported"):
        export_ssp(system, tmp_path / "bad")
    assert not (tmp_path / "bad").exists()  # refused before anything is written


def test_omsimulator_reads_a_fixed_step_system_at_the_runs_step(fmu_dir, tmp_path):
    """OMSimulator takes the system type from the first ssc:Annotation of the system, of
    type org.openmodelica: <oms:Annotations><oms:SimulationInformation><oms:FixedStepMaster
    description="oms-ma" stepSize=...> (literal prefixes, as its importer looks them up);
    libcosim's FixedStepAlgorithm and the DefaultExperiment carry the same step and stop."""
    system = figure2_system("lemniscate", fmu_dir=fmu_dir)
    system.step, system.stop = 0.002, 12.5
    paths = export_ssp(system, tmp_path / "s")
    root = _ssd(paths)
    validate_tree(root, "SystemStructureDescription.xsd")
    first = root.find("ssd:System/ssd:Annotations", NS)[0]
    assert first.tag == "{%s}Annotation" % NS["ssc"] and first.get("type") == "org.openmodelica"
    master = first.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", NS)
    assert master.get("description") == "oms-ma" and float(master.get("stepSize")) == 0.002
    assert float(master.get("relativeTolerance")) == 1e-4  # OMSimulator's default, not 0
    text = paths["ssd"].read_text()
    assert "<oms:SimulationInformation>" in text and "<oms:FixedStepMaster " in text
    exp = root.find("ssd:DefaultExperiment", NS)
    assert float(exp.get("stopTime")) == 12.5
    osp = exp.find(".//osp:FixedStepAlgorithm", NS)
    assert float(osp.get("baseStepSize")) == 0.002
    back = read_system(paths["dir"])
    assert (back.step, back.stop) == (0.002, 12.5)


def test_every_connector_is_declared_with_its_type_and_every_connection_uses_declared_ones(exported):
    system, paths = exported
    root = _ssd(paths)
    declared = {}
    for comp in root.iterfind(".//ssd:Component", NS):
        for c in comp.iterfind("ssd:Connectors/ssd:Connector", NS):
            types = [e for e in c if e.tag.startswith("{%s}" % NS["ssc"])]
            assert len(types) == 1, f"{comp.get('name')}.{c.get('name')} has no single type"
            declared[(comp.get("name"), c.get("name"))] = (c.get("kind"), etree.QName(types[0]).localname)
    conns = root.findall(".//ssd:Connection", NS)
    assert len(conns) == len(system.connections) == 20  # 17 of Figure 2, 3 to the planner's sensor
    for c in conns:
        s = declared[(c.get("startElement"), c.get("startConnector"))]
        e = declared[(c.get("endElement"), c.get("endConnector"))]
        assert s == ("output", "Real") and e == ("input", "Real")
    # all parameters, inputs and outputs of the five FMUs: e.g. the plant's parameters
    assert declared[("plant", "x0")] == ("parameter", "Real")
    assert declared[("planner", "curve")] == ("parameter", "Integer")


def _ssv(path):
    root = etree.parse(str(path)).getroot()
    out = {}
    for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        (v,) = list(p)
        out[p.get("name")] = float(v.get("value"))
    return out


def test_start_binding_is_resolved_to_the_planners_start_point(exported):
    """x0/y0 are concrete numbers in plant.ssv, read from the planner FMU through FMI:
    the lemniscate starts at (sqrt(2)*a_lem, 0). 1e-12 m: the FMU computes it in floating
    point from its own curve code."""
    _, paths = exported
    plant = _ssv(paths["dir"] / "resources" / "plant.ssv")
    assert set(plant) == {"x0", "y0", "phi0"}  # the start pose, resolved at export
    # the default reading: heading along the tangent, which points up at the lemniscate's start
    assert plant["phi0"] == pytest.approx(math.pi / 2, abs=1e-12)
    assert plant["x0"] == pytest.approx(LEMNISCATE_X0, abs=1e-12)
    assert plant["y0"] == pytest.approx(0.0, abs=1e-12)
    # the sensor offset a is linked to the tracker's a, resolved at export
    assert _ssv(paths["dir"] / "resources" / "planner.ssv") == {"curve": 3.0, "a": 0.08}
    assert _ssv(paths["dir"] / "resources" / "tracker.ssv") == {"K": 1.0}


def test_a_start_point_set_by_the_user_is_kept(fmu_dir, tmp_path):
    system = figure2_system("circle", fmu_dir=fmu_dir)
    system.components["plant"].parameters["x0"] = 0.3
    paths = export_ssp(system, tmp_path / "c")
    plant = _ssv(paths["dir"] / "resources" / "plant.ssv")
    assert plant["x0"] == 0.3
    assert plant["y0"] == pytest.approx(0.0, abs=1e-12)  # circle (37)-(38) starts at (a_cir, 0)


def test_reading_the_export_gives_back_the_system(exported):
    system, paths = exported
    for path in (paths["dir"], paths["ssd"], paths["ssp"]):
        back = read_system(path)
        assert list(back.components) == list(system.components)
        for name, comp in system.components.items():
            b = back.components[name]
            assert b.fmu.endswith("resources/" + comp.fmu.rsplit("/", 1)[-1])
            assert b.every == comp.every
            expected = dict(comp.parameters)
            if name == "plant":
                expected.update(x0=b.parameters["x0"], y0=b.parameters["y0"],
                                phi0=b.parameters["phi0"])
            assert b.parameters == expected
        assert back.connections == system.connections
        assert back.start_pose is None  # resolved into the plant's parameter set instead
        assert (back.step, back.stop, back.coupling) == (system.step, system.stop, system.coupling)
        assert back.loop_breakers == system.loop_breakers and back.monitor == system.monitor
        assert back.label == "lemniscate-lpc"


def test_run_system_gives_the_same_trajectory_as_the_system_it_came_from(exported, fmu_dir):
    """Same FMUs, same parameters, start point resolved to the value the master would
    compute: the runs are bit-identical (tolerance 0), for the folder and the .ssp."""
    system, paths = exported
    direct = system.copy()
    direct.stop = 3.0
    a = simulate(direct)
    for path in (paths["dir"], paths["ssp"]):
        s = read_system(path)
        s.stop = 3.0
        b = simulate(s)
        assert b.completed and len(b.data) == 3000
        for col in ("plant.x_h", "plant.y_h", "tracker.e"):
            assert np.array_equal(a.column(col), b.column(col)), col


def test_multi_rate_every_is_carried_as_a_step_size_hint(fmu_dir, tmp_path):
    system = figure2_system("lemniscate", fmu_dir=fmu_dir)
    system.components["planner"].every = 10
    system.stop = 1.0
    paths = export_ssp(system, tmp_path / "mr")
    hint = _ssd(paths).find(".//ssd:Component[@name='planner']/ssd:Annotations/ssc:Annotation"
                            "[@type='com.opensimulationplatform']/osp:StepSizeHint", NS)
    assert float(hint.get("value")) == pytest.approx(0.01, rel=1e-12)
    back = read_system(paths["dir"])
    assert {n: c.every for n, c in back.components.items()} == {
        "planner": 10, "tracker": 1, "ik": 1, "pi_left": 1, "pi_right": 1, "plant": 1}
    a, b = simulate(system), simulate(back)
    assert np.array_equal(a.column("plant.x_h"), b.column("plant.x_h"))
    # and the planner really ran at 10 ms: its output changes only every 10th step
    x_d = b.column("planner.x_d")
    assert np.all(x_d[1:10] == x_d[0]) and x_d[10] != x_d[9]


def test_cli_export_then_run_system(fmu_dir, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["export-ssp", "lemniscate", "--set", "tracker.K=1.5", "--out", str(out)]) == 0
    assert (out / "SystemStructure.ssd").is_file() and (out / "lemniscate-lpc.ssp").is_file()
    # exporting again into the same folder replaces the previous export
    assert main(["export-ssp", "lemniscate", "--out", str(out)]) == 0
    code = main(["run", "--system", str(out / "lemniscate-lpc.ssp"), "--stop", "0.5", "--no-plot",
                 "--out", str(tmp_path / "r")])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "finished at t = 0.5 s" in captured.out
    assert (tmp_path / "r" / "timeseries.csv").is_file()


@pytest.mark.parametrize("argv, message", [
    (["export-ssp", "spiral"], "unknown trajectory 'spiral'"),
    (["run", "lemniscate", "--system", "x.ssd"], "give either a system (--system) or a trajectory, not both"),
    (["run", "--system", "/nonexistent/x.ssp"], "system file not found"),
    # an SSD fixes its components' parameters: a gains file would be silently ignored
    (["run", "--system", "x.ssd", "--gains", "paper"],
     "give either a system (--system) or a gains file, not both"),
])
def test_export_and_system_usage_errors(fmu_dir, tmp_path, capsys, argv, message):
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    err = error_line(capsys.readouterr().err)
    assert message in err, err
    assert not (tmp_path / "o").exists()


def test_export_refuses_to_overwrite_a_folder_that_is_not_an_export(fmu_dir, tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("mine")
    assert main(["export-ssp", "lemniscate", "--out", str(tmp_path)]) == 2
    assert "the directory holds files this project did not write (e.g. 'keep.txt'" in \
        capsys.readouterr().err
    assert (tmp_path / "keep.txt").read_text() == "mine"


# --- bad input: one-line error naming component and variable, exit 2, before any step

def _edit(text, old, new, count=1):
    assert text.count(old) >= count, old
    return text.replace(old, new, count)


BAD_SSDS = {
    "missing FMU": (
        [('source="resources/PiSpeedController.fmu"', 'source="resources/NoSuch.fmu"')],
        ["component pi_left", "NoSuch.fmu", "not found"]),
    "connection to a variable that does not exist": (
        [('endElement="pi_left" endConnector="v_ref"', 'endElement="pi_left" endConnector="v_reff"')],
        ["pi_left", "'v_reff'", "declares no connector"]),
    "output to output": (
        [('startElement="pi_left" startConnector="M" endElement="plant" endConnector="M_L"',
          'startElement="pi_left" startConnector="M" endElement="plant" endConnector="v_L"')],
        ["plant.v_L is an output connector", "must be an input"]),
    "mismatched connector types": (
        [('<ssd:Connector name="M_L" kind="input">\n            <ssc:Real/>',
          '<ssd:Connector name="M_L" kind="input">\n            <ssc:Integer/>')],
        ["pi_left.M is Real", "plant.M_L is Integer"]),
    "declared type differs from the FMU": (
        [('<ssd:Connector name="x_h" kind="output">\n            <ssc:Real/>',
          '<ssd:Connector name="x_h" kind="output">\n            <ssc:Integer/>'),
         # the tracker's x_h (after its v_refd; the planner has an x_h input too)
         ('<ssd:Connector name="v_refd" kind="input">\n            <ssc:Real/>\n          </ssd:Connector>\n'
          '          <ssd:Connector name="x_h" kind="input">\n            <ssc:Real/>',
          '<ssd:Connector name="v_refd" kind="input">\n            <ssc:Real/>\n          </ssd:Connector>\n'
          '          <ssd:Connector name="x_h" kind="input">\n            <ssc:Integer/>'),
         # and the planner's x_h (its sensor input, after its parameter a)
         ('<ssd:Connector name="a" kind="parameter">\n            <ssc:Real/>\n          </ssd:Connector>\n'
          '          <ssd:Connector name="x_h" kind="input">\n            <ssc:Real/>',
          '<ssd:Connector name="a" kind="parameter">\n            <ssc:Real/>\n          </ssd:Connector>\n'
          '          <ssd:Connector name="x_h" kind="input">\n            <ssc:Integer/>')],
        ["component planner", "'x_h'", "declared Integer but is Real in TrajectoryPlanner.fmu"]),
    "FMU lacking a connected variable": (
        [('name="pi_right" type="application/x-fmu-sharedlibrary" source="resources/PiSpeedController.fmu"',
          'name="pi_right" type="application/x-fmu-sharedlibrary" source="resources/InverseKinematics.fmu"')],
        ["component pi_right", "InverseKinematics.fmu", "no variable 'v_ref'"]),
    # issue #30, item 18: agv:Master's step was ignored when invalid; a self-loop accepted
    "agv:Master step not a number": (
        [('step="0.001" coupling="gs"', 'step="fast" coupling="gs"')],
        ["agv:Master: step='fast' is not a number"]),
    "agv:Master step not positive": (
        [('step="0.001" coupling="gs"', 'step="-0.001" coupling="gs"')],
        ["agv:Master: step='-0.001' must be a finite number > 0"]),
    "agv:Master step unlike the base step": (
        [('step="0.001" coupling="gs"', 'step="0.002" coupling="gs"')],
        ["agv:Master: step='0.002' differs from the FixedStepAlgorithm's baseStepSize 0.001"]),
    "a component's output fed to its own input": (
        [('startElement="planner" startConnector="x_d" endElement="tracker" endConnector="x_d"',
          'startElement="tracker" startConnector="u" endElement="tracker" endConnector="x_d"')],
        ["algebraic loop: tracker feeds its own input; declare tracker a loop breaker"]),
    "not SSP 1.0": (
        [('version="1.0" name="lemniscate_lpc"', 'name="lemniscate_lpc"')],
        ["does not follow the SSP 1.0 schema", "version"]),
}


@pytest.mark.parametrize("case", list(BAD_SSDS))
def test_bad_ssd_is_a_one_line_error_before_any_step(exported, tmp_path, capsys, case):
    _, paths = exported
    edits, words = BAD_SSDS[case]
    text = paths["ssd"].read_text()
    for old, new in edits:
        text = _edit(text, old, new)
    bad = paths["dir"] / f"bad-{case.replace(' ', '_')}.ssd"  # next to resources/
    bad.write_text(text)
    out = tmp_path / "r"
    assert main(["run", "--system", str(bad), "--no-plot", "--out", str(out)]) == 2
    err = error_line(capsys.readouterr().err)
    for w in words:
        assert w in err, err
    assert not out.exists()


def test_parameter_set_naming_an_unknown_parameter(exported, tmp_path, capsys):
    _, paths = exported
    d = tmp_path / "copy"
    shutil.copytree(paths["dir"], d)
    ssv = d / "resources" / "plant.ssv"
    ssv.write_text(_edit(ssv.read_text(), 'name="x0"', 'name="x00"'))
    assert main(["run", "--system", str(d), "--no-plot", "--out", str(tmp_path / "r")]) == 2
    err = error_line(capsys.readouterr().err)
    assert "component plant" in err and "'x00'" in err, err


def test_replace_with_an_fmu_lacking_a_needed_input(exported, fmu_dir, tmp_path, capsys):
    """--replace on top of --system is checked like any system, before any instance exists."""
    _, paths = exported
    code = main(["run", "--system", str(paths["dir"]), "--replace",
                 f"pi_left={fmu_dir / 'InverseKinematics.fmu'}", "--no-plot", "--out", str(tmp_path / "r")])
    err = error_line(capsys.readouterr().err)
    assert code == 2, err
    assert "pi_left" in err and "'v_ref'" in err


def test_an_ssd_run_records_only_the_settings_it_takes(exported):
    """The settings of an SSD run are the SSD's stop, step, coupling, e_max (and the
    keyword step_timeout), not the built-in system's defaults of controller, start, error or
    gains, which do not apply to it; the SSD is named relative to the project root."""
    from orchestrator.config import make_system
    from orchestrator.paths import relative
    _, paths = exported
    sysm = make_system(system=str(paths["ssd"]), stop=0.5)
    assert set(sysm.settings) == {"stop", "step", "coupling", "e_max", "step_timeout",
                                  "trajectory", "scenario", "system"}
    assert sysm.settings["stop"] == 0.5 and sysm.settings["system"] == relative(paths["ssd"])


def _export_and_run(tmp_path, name, options, stop):
    """``export-ssp`` then ``run --system`` on its .ssp (CLI); the export's folder and the
    run's timeseries.csv bytes."""
    out = tmp_path / f"ssp-{name}"
    assert main(["export-ssp", "lemniscate", "--stop", str(stop), *options, "--out", str(out)]) == 0
    archive = next(out.glob("*.ssp"))
    assert main(["run", "--system", str(archive), "--no-plot", "--out", str(tmp_path / f"run-{name}")]) == 0
    return out, (tmp_path / f"run-{name}" / "timeseries.csv").read_bytes()


@pytest.mark.slow  # 2 s runs through the CLI: 2-6 s
@pytest.mark.parametrize("fmus", ["python", "native"])
def test_fmi3_export_references_the_fmi3_fmus_and_runs_to_the_fmi2_bytes(fmu_dir, tmp_path, capsys, fmus):
    """``export-ssp --fmi 3`` (issue #32 point 5): the archive holds the FMI 3.0 FMUs of
    fmus/fmi3/ as they are, their Float64 connectors as ssc:Real, and the SSP reader runs it
    to the FMI 2.0 export's timeseries.csv, byte for byte (the two sets compute the same
    doubles, docs/fmi3.md). 2 s: 2000 steps through every block."""
    two, csv2 = _export_and_run(tmp_path, "2", ["--fmus", fmus], 2.0)
    three, csv3 = _export_and_run(tmp_path, "3", ["--fmus", fmus, "--fmi", "3"], 2.0)
    capsys.readouterr()
    resources = sorted((three / "resources").glob("*.fmu"))
    assert [p.name for p in resources] == sorted(p.name for p in (two / "resources").glob("*.fmu"))
    for p in resources:
        assert p.read_bytes() == (fmu_dir / "fmi3" / p.name).read_bytes(), p.name
        with zipfile.ZipFile(p) as z:
            assert 'fmiVersion="3.0"' in z.read("modelDescription.xml").decode(), p.name
    ssd = _ssd({"ssd": three / "SystemStructure.ssd"})
    kinds = {c.find("ssc:*", NS).tag.rpartition("}")[2] for c in ssd.iterfind(".//ssd:Connector", NS)}
    assert kinds <= {"Real", "Integer"}  # SSP 1.0's types: no ssc:Float64
    assert read_system(three).label == "lemniscate-lpc" + ("-native" if fmus == "native" else "") + "-fmi3"
    assert csv3 == csv2


@pytest.mark.slow  # the Model Exchange plant's runs: 4 s
def test_a_model_exchange_plant_is_exported_as_one(fmu_dir, tmp_path, capsys):
    """``export-ssp --fmi 3 --plant me``: the plant is ``implementation="ModelExchange"``, and
    the SSP run integrates it as the direct run does (the same bytes), not as co-simulation.
    0.2 s: the Model Exchange run steps in the Python loop."""
    out, csv = _export_and_run(tmp_path, "me", ["--fmi", "3", "--plant", "me"], 0.2)
    ssd = _ssd({"ssd": out / "SystemStructure.ssd"})
    assert {c.get("name"): c.get("implementation") for c in ssd.iterfind(".//ssd:Component", NS)
            if c.get("implementation")} == {"plant": "ModelExchange"}
    assert {n: c.interface for n, c in read_system(out).components.items()} == {
        "planner": "cs", "tracker": "cs", "ik": "cs", "pi_left": "cs", "pi_right": "cs", "plant": "me"}
    assert main(["run", "lemniscate", "--fmi", "3", "--plant", "me", "--stop", "0.2", "--no-plot",
                 "--out", str(tmp_path / "direct")]) == 0
    assert csv == (tmp_path / "direct" / "timeseries.csv").read_bytes()
    _, cs = _export_and_run(tmp_path, "cs", ["--fmi", "3"], 0.2)
    capsys.readouterr()
    assert csv != cs  # the integration differs from the plant's RK4: the comparison can fail
