"""``animate``: frames from the options, poses from the rows, geometry
from the run's recorded parameters, bad input refused with nothing written.

The runs are short (1-2 s) on the native FMUs (bitwise the pythonfmu runs, 30 x faster).
What a frame draws is read from the artists' data (:class:`orchestrator.outputs.scene.Scene`),
not from pixels.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from orchestrator.api import simulate
from orchestrator.outputs.animate import frame_plan, load_track, track_from_columns
from orchestrator.outputs.scene import Scene

ROOT = Path(__file__).resolve().parents[2]
H = 0.001  # [s] the communication step: one row per step


def cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "orchestrator", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, env=env)


@pytest.fixture(scope="module")
def runs(fmu_dir, tmp_path_factory):
    """Result directories: the LPC (2 s), the PID (2 s), the LPC with L_b = 1.5 and
    L_h = 0.25 (1 s; a wider track would destabilise the PI yaw loop)."""
    base = tmp_path_factory.mktemp("anim")
    out = {}
    for name, opts in (("lpc", {"stop": 2.0}), ("pid", {"stop": 2.0, "controller": "pid"}),
                       ("long", {"stop": 1.0, "parameters": {"plant.L_b": 1.5,
                                                             "plant.L_h": 0.25, "ik.L_h": 0.25}})):
        run = simulate("lemniscate", fmus="native", build=False, **opts)
        assert run.completed
        out[name] = run.save(base / name, plot=False)
    return out


def gif_frames(path):
    """(frame count, total duration [ms]) of a GIF as Pillow reads it."""
    with Image.open(path) as im:
        durations = []
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
    return len(durations), sum(durations)


@pytest.mark.subprocess
@pytest.mark.parametrize("options, frames, duration_ms", [
    # 2 s run, rows at 0.001 ... 2.000 s: n = floor((2.000 - 0.001) * fps / speed) + 1
    ((), 50, 2000),                                    # 25 fps, real time: 0.04 s apart
    (("--fps", "10", "--speed", "2"), 10, 1000),      # 0.2 s apart: 10 frames of 100 ms
    (("--start", "0.5", "--stop", "1.5"), 26, 1040),  # 1.0 s / 0.04 + 1 frames
    (("--fps", "30"), 60, 2000),                      # 1.999 * 30 -> 60 frames, 2 s in cs
])
def test_frame_count_and_duration_follow_from_the_options(runs, tmp_path, options, frames,
                                                          duration_ms):
    out = tmp_path / "a.gif"
    proc = cli("animate", str(runs["lpc"]), "--out", str(out), *options)
    assert proc.returncode == 0, proc.stderr
    # GIF delays are centiseconds: the sum is kept to the nearest 10 ms of frames / fps
    assert gif_frames(out) == (frames, duration_ms)
    assert f"{frames} frames" in proc.stdout


@pytest.mark.subprocess
def test_html_is_one_file_with_every_frame_and_the_same_bytes_twice(runs, tmp_path):
    a, b = tmp_path / "a.html", tmp_path / "b.html"
    for out in (a, b):
        proc = cli("animate", str(runs["lpc"]), str(runs["pid"]), "--out", str(out),
                   "--fps", "10", "--speed", "2", "--layout", "side")
        assert proc.returncode == 0, proc.stderr
    text = a.read_text()
    assert text.count('frames[') - text.count("frames[i]") >= 10  # 10 embedded frames ...
    assert "new Array(10)" in text and "data:image/png;base64," in text  # ... in the player
    assert "src=" not in text.replace("img.src", "")  # nothing loaded from elsewhere:
    assert "http" not in text and 'class="fa' not in text  # no CDN stylesheet, no icon font
    assert "&#9654;" in text  # the play button is a character (offline it showed blank)
    assert a.read_bytes() == b.read_bytes()


def test_frame_k_draws_the_row_of_its_time(runs):
    lpc, pid = load_track(runs["lpc"]), load_track(runs["pid"])
    plan = frame_plan([lpc, pid], fps=25, speed=1)
    scene = Scene([lpc, pid], plan, follow=0.02)
    t = lpc["time"]
    for k in (0, 1, 7, 25, plan.count - 1):
        scene.update(k)
        tk = 0.001 + 0.04 * k  # hand-derived frame time
        assert plan.times[k] == pytest.approx(tk, abs=1e-12)
        i = int(np.argmin(np.abs(t - tk)))  # the nearest row, found independently
        assert abs(t[i] - tk) < H / 2  # a recorded row, no interpolation
        for j, tr in enumerate((lpc, pid)):
            c, g = tr.columns, tr.geometry
            v = scene.vehicles[j]
            ax, ay = v["axles"].get_data()
            # drive-unit axle (first segment): centred on (x_h, y_h), across phi_h, L_h long
            mid = ((ax[0] + ax[1]) / 2, (ay[0] + ay[1]) / 2)
            assert mid == pytest.approx((c["plant.x_h"][i], c["plant.y_h"][i]), abs=1e-12)
            assert math.hypot(ax[1] - ax[0], ay[1] - ay[0]) == pytest.approx(g.L_h, abs=1e-12)
            across = math.atan2(ay[0] - ay[1], ax[0] - ax[1]) - math.pi / 2  # left minus right
            assert math.remainder(across - c["plant.phi_h"][i], 2 * math.pi) == pytest.approx(
                0, abs=1e-9)
            # rear axle (after the NaN): centred on the body's rear axle (x_b, y_b)
            assert math.isnan(ax[2])
            assert ((ax[3] + ax[4]) / 2, (ay[3] + ay[4]) / 2) == pytest.approx(
                (c["plant.x_b"][i], c["plant.y_b"][i]), abs=1e-12)
            # body: from the rear axle along phi_b to the hitch, the drive unit's axle centre
            # (the plant keeps that constraint: its hitch output is below 1e-9 m)
            bx, by = v["body"].get_data()
            assert (bx[0], by[0]) == pytest.approx((c["plant.x_b"][i], c["plant.y_b"][i]),
                                                   abs=1e-12)
            assert (bx[1], by[1]) == pytest.approx((c["plant.x_h"][i], c["plant.y_h"][i]),
                                                   abs=1e-6)
            p = scene.points[j]
            assert p["hd"].get_data()[0][0] == c["planner.x_d"][i]
            assert p["hd"].get_data()[1][0] == c["planner.y_d"][i]
            px = c["plant.x_h"][i] + g.a * math.cos(c["plant.phi_h"][i])  # (22), a = 0.08 m
            assert p["point"].get_data()[0][0] == pytest.approx(px, abs=1e-12)
            assert p["cursor"].get_data()[1][0] == pytest.approx(1000 * c["planner.e_gui"][i])
            assert f"{c['plant.V_h'][i]:4.2f} m/s" in scene.texts[1 + j].text
        assert list(scene.cursor.get_xdata()) == [plan.times[k]] * 2
        assert f"{plan.times[k]:6.2f} s" in scene.texts[0].text
        # the camera is centred on the first run's controlled point; hd(t) sits at its
        # offset from it, in millimetres
        c = lpc.columns
        px, py = lpc.controlled_point(i)
        cam = scene.cam[0]
        assert (cam["point"].get_data()[0][0], cam["point"].get_data()[1][0]) == (0.0, 0.0)
        assert cam["hd"].get_data()[0][0] == pytest.approx(1000 * (c["planner.x_d"][i] - px))
        assert cam["hd"].get_data()[1][0] == pytest.approx(1000 * (c["planner.y_d"][i] - py))


def test_a_shorter_run_stays_at_its_last_row_and_a_look_ahead_point_is_drawn(runs):
    """Two runs on one clock: the 1 s run holds its last row while the 2 s run goes on;
    a tracker's x_la, y_la outputs are drawn as they are recorded."""
    lpc, short = load_track(runs["lpc"]), load_track(runs["long"])
    cols = dict(lpc.columns)
    cols["tracker.x_la"] = cols["planner.x_d"] + 0.1  # a stand-in look-ahead output
    cols["tracker.y_la"] = cols["planner.y_d"] - 0.2
    la = track_from_columns("la", cols, json.loads(
        (runs["lpc"] / "metrics.json").read_text())["parameters"])
    plan = frame_plan([la, short])
    assert plan.count == 50  # the clock of the longer run: floor(1.999 / 0.04) + 1
    scene = Scene([la, short], plan)
    last = len(short["time"]) - 1
    for k in (30, 49):  # t = 1.201 s and 1.961 s: after the 1 s run ended
        scene.update(k)
        bx, by = scene.vehicles[1]["body"].get_data()
        assert (bx[0], by[0]) == (short["plant.x_b"][last], short["plant.y_b"][last])
        i = int(np.argmin(np.abs(la["time"] - plan.times[k])))
        assert scene.points[0]["look_ahead"].get_data() == ([cols["tracker.x_la"][i]],
                                                            [cols["tracker.y_la"][i]])
    assert "look_ahead" not in scene.points[1]


def test_pure_pursuit_s_look_ahead_point_is_the_planner_s_it_is_fed(fmu_dir, runs, tmp_path):
    """Pure pursuit reads the planner's look-ahead point (wired by name, in metrics.json's
    wiring): the drawing shows that point, row for row; an LPC run, whose planner records a
    look-ahead point too but whose tracker does not read it, draws none."""
    run = simulate("circle", controller="pure-pursuit", fmus="native", build=False, stop=1.0)
    assert run.completed
    out = run.save(tmp_path / "pp", plot=False)
    pp = load_track(out)
    assert pp.look_ahead
    # the CSV holds 10 significant digits ('%.10g'): relative 5e-10 from the run's doubles
    assert np.allclose(pp["tracker.x_la"], run["planner.x_la"], rtol=1e-9, atol=1e-12)
    assert np.allclose(pp["tracker.y_la"], run["planner.y_la"], rtol=1e-9, atol=1e-12)
    plan = frame_plan([pp])
    scene = Scene([pp], plan)
    scene.update(10)
    i = int(np.argmin(np.abs(pp["time"] - plan.times[10])))
    assert scene.points[0]["look_ahead"].get_data() == ([pp["tracker.x_la"][i]],
                                                        [pp["tracker.y_la"][i]])
    assert not load_track(runs["lpc"]).look_ahead


def test_geometry_follows_the_run_s_parameters(runs):
    for name, L_b, L_h in (("lpc", 1.0, 0.3), ("long", 1.5, 0.25)):
        tr = load_track(runs[name])
        recorded = json.loads((runs[name] / "metrics.json").read_text())["parameters"]["plant"]
        assert (recorded["L_b"], recorded["L_h"]) == (L_b, L_h)
        scene = Scene([tr], frame_plan([tr]))
        scene.update(10)
        bx, by = scene.vehicles[0]["body"].get_data()
        assert math.hypot(bx[1] - bx[0], by[1] - by[0]) == pytest.approx(L_b, abs=1e-12)
        ax, ay = scene.vehicles[0]["axles"].get_data()
        assert math.hypot(ax[1] - ax[0], ay[1] - ay[0]) == pytest.approx(L_h, abs=1e-12)
        wx, wy = scene.vehicles[0]["wheels"].get_data()  # a drive wheel is 2 R_h long
        assert math.hypot(wx[1] - wx[0], wy[1] - wy[0]) == pytest.approx(2 * 0.06, abs=1e-12)


@pytest.mark.subprocess
def test_animate_renders_the_run_it_reads(fmu_dir, tmp_path):
    out, gif = tmp_path / "run", tmp_path / "run.gif"
    proc = cli("run", "lemniscate", "--fmus", "native", "--stop", "1", "--out", str(out),
               "--no-plot")
    assert proc.returncode == 0, proc.stderr
    assert cli("animate", str(out), "--out", str(gif), "--fps", "10").returncode == 0
    assert gif_frames(gif) == (10, 1000)  # floor(0.999 * 10) + 1 frames of 100 ms
    again = tmp_path / "again.gif"  # the same command, the same bytes
    assert cli("animate", str(out), "--out", str(again), "--fps", "10").returncode == 0
    assert again.read_bytes() == gif.read_bytes()
    # a second render replaces the file it wrote (it carries the project's marker)
    assert cli("animate", str(out), "--out", str(gif), "--fps", "5").returncode == 0
    assert gif_frames(gif)[0] == 5


@pytest.mark.subprocess
def test_rendering_selects_no_backend_and_imports_no_pyplot(runs, tmp_path):
    """The figure lives on its own Agg canvas (object API): after a render in a fresh
    process, pyplot was never imported and no backend was chosen."""
    code = ("import sys; from orchestrator.outputs.animate import animate; "
            f"animate({str(runs['lpc'])!r}, {str(tmp_path / 'a.gif')!r}, fps=5); "
            "import matplotlib; "
            "print('matplotlib.pyplot' in sys.modules, matplotlib.rcParams._get_backend_or_none())")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env=dict(os.environ, MPLBACKEND=""))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["False", "None"]


@pytest.mark.subprocess
def test_mp4_streams_raw_frames_to_ffmpeg(runs, tmp_path):
    """With a stand-in ffmpeg that stores its stdin: every frame is sent, whole."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "ffmpeg"
    fake.write_text('#!/bin/sh\nfor last; do :; done\ncat > "$last"\n')
    fake.chmod(0o755)
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    out = tmp_path / "a.mp4"
    proc = cli("animate", str(runs["lpc"]), "--out", str(out), "--fps", "10", env=env)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size == 20 * 640 * 480 * 4  # 20 RGBA frames of 640 x 480


def _drop_column(src, dst, column):
    dst.mkdir()
    lines = (src / "timeseries.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [n for n, name in enumerate(header) if name != column]
    (dst / "timeseries.csv").write_text("\n".join(",".join(row.split(",")[n] for n in keep)
                                                  for row in lines[:50]) + "\n")
    (dst / "metrics.json").write_text((src / "metrics.json").read_text())


def _drop_parameter(src, dst, comp, name):
    dst.mkdir()
    (dst / "timeseries.csv").write_text((src / "timeseries.csv").read_text())
    record = json.loads((src / "metrics.json").read_text())
    del record["parameters"][comp][name]
    (dst / "metrics.json").write_text(json.dumps(record))


@pytest.mark.subprocess
@pytest.mark.parametrize("case, message", [
    ("no-column", "lacks plant.phi_b"),
    ("no-geometry", "records no number for plant.L_b"),
    ("empty", "not a result directory of this project (no timeseries.csv and no metrics.json"),
    ("foreign", "not a result directory of this project"),
    ("suffix", "unknown suffix '.avi'"),
    ("mp4", ".mp4 needs ffmpeg, which is not on PATH: install ffmpeg"),
    ("user-file", "the file exists and was not written by this project"),
    ("fps", "--fps must be a finite number > 0"),
    ("start", "--start 99 is outside the recorded time"),
    ("run-animate", "unrecognized arguments: --animate"),  # removed in 0.2.0: `animate`
])
def test_bad_input_is_one_line_exit_2_and_nothing_written(runs, tmp_path, case, message):
    src, bad = runs["lpc"], tmp_path / "bad"
    out = tmp_path / "out.gif"
    env = None
    args = [str(src)]
    if case == "no-column":
        _drop_column(src, bad, "plant.phi_b")
        args = [str(bad)]
    elif case == "no-geometry":
        _drop_parameter(src, bad, "plant", "L_b")
        args = [str(bad)]
    elif case == "empty":
        bad.mkdir()
        args = [str(bad)]
    elif case == "foreign":
        bad.mkdir()
        (bad / "notes.txt").write_text("mine\n")
        args = [str(bad)]
    elif case == "suffix":
        out = tmp_path / "out.avi"
    elif case == "mp4":
        out = tmp_path / "out.mp4"
        env = dict(os.environ, PATH=str(tmp_path))  # no ffmpeg there (python is called by path)
    elif case == "user-file":
        out.write_bytes(b"GIF89a my own picture")
    elif case == "fps":
        args += ["--fps", "0"]
    elif case == "start":
        args += ["--start", "99"]
    before = sorted(p.name for p in tmp_path.iterdir())
    if case == "run-animate":
        proc = cli("run", "lemniscate", "--fmus", "native", "--stop", "1", "--out",
                   str(tmp_path / "never"), "--animate", str(out))
    else:
        proc = cli("animate", *args, "--out", str(out), env=env)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written, no temp
    if case == "user-file":
        assert out.read_bytes() == b"GIF89a my own picture"
