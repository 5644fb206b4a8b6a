"""``ckc-fmu animate``: the drawn mechanism against the core kinematics, the GIF's frames and
delays against --fps/--speed, a diverged run, the run folder's sources of constants, bad input.

Runs are short (1 s simulated) and made once per module with ``ckc-fmu run`` as a user runs it.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ckc_fmu.export.build.versions import resolve_model

from conftest import ROOT, run_cli

SCENARIOS = ROOT / "scenarios"


def ckc_fmu(*args, cwd: Path) -> subprocess.CompletedProcess:
    return run_cli(*map(str, args), cwd=cwd)


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """A folder with a copy of scenarios/ and two runs: the line (1 s) and the diverging 3 samples/s line."""
    tmp = tmp_path_factory.mktemp("animate")
    shutil.copytree(SCENARIOS, tmp / "scenarios")
    p = ckc_fmu("run", "scenarios/line.toml", "--stop", 1, "--out", "line", "--no-plots", cwd=tmp)
    assert p.returncode == 0, p.stderr
    p = ckc_fmu("run", "scenarios/line_3sps.toml", "--stop", 1, "--out", "diverged", "--no-plots", cwd=tmp)
    assert p.returncode == 1 and "diverged" in p.stderr, p.stderr
    return tmp


def recorded(tmp: Path, name: str, source: str = "line", file: str = "no/such/scenario.toml", **changes) -> Path:
    """A copy of run ``source`` whose metrics.json records components and roles (the primary
    source of constants), parameters from line.toml's model descriptions; ``changes``
    ``plant_d=0.75``, ``path_length=0.12`` ... change some of them."""
    from ckc_fmu.cosim import scenario

    out = tmp / name
    shutil.copytree(tmp / source, out, dirs_exist_ok=True)
    s = scenario.load(tmp / "scenarios" / "line.toml", resolve_model=resolve_model)
    comps = {c.name: {"model": c.model, "fmu": str(c.fmu),
                      "parameters": {n: c.parameter(n) for n, v in c.variables.items() if v.causality == "parameter"}}
             for c in s.components}
    for key, value in changes.items():
        inst, _, param = key.partition("_")
        comps[inst]["parameters"][param] = value
    info = json.loads((out / "metrics.json").read_text())
    info.update(components=comps, roles={"path": "path", "controller": "controller", "plant": "plant"}, file=file)
    (out / "metrics.json").write_text(json.dumps(info))
    return out


def scene_of(folder: Path, fps=25.0, speed=1.0):
    from ckc_fmu.analysis import animate, rundir

    run = rundir.load(folder, resolve_model)
    return run, animate.Scene(run, animate.frame_rows(run.time, fps, speed), None, speed)


def check_drawn_geometry(run, scene, robot) -> None:
    """At every frame: pivots, actuator bodies, rods and gripper against forward kinematics of the row's l1, l2."""
    from ckc_fmu.core.kinematics import forward

    l1, l2 = run.column("plant", "l1"), run.column("plant", "l2")
    pivots = np.array([[0.0, 0.0], [robot.d, 0.0]])
    assert scene.count > 1
    for k, row in enumerate(scene.rows):
        scene.update(k)
        g = np.array(forward(l1[row], l2[row], robot, stroke=False))
        assert np.abs(np.ravel(scene.grip.get_data()) - g).max() < 1e-12
        for i, li in enumerate((l1[row], l2[row])):
            (bx0, bx1), (by0, by1) = scene.bodies[i].get_data()
            (rx0, rx1), (ry0, ry1) = scene.rods[i].get_data()
            assert np.abs(np.array([bx0, by0]) - pivots[i]).max() < 1e-12
            end = pivots[i] + robot.lm * (g - pivots[i]) / li          # lm along the link of length li
            assert np.abs(np.array([bx1, by1]) - end).max() < 1e-12
            assert np.abs(np.array([rx0, ry0]) - end).max() < 1e-12
            assert np.abs(np.array([rx1, ry1]) - g).max() < 1e-12
            assert math.hypot(*(np.array([rx1, ry1]) - pivots[i])) == pytest.approx(li, abs=1e-12)


def test_drawn_frames_agree_with_forward_kinematics_of_the_recorded_lengths(work):
    from ckc_fmu.core.params import REPORT

    run, scene = scene_of(work / "line")
    assert scene.count == 26                                   # 1 s at 25 frames/s, both ends
    assert run.time[scene.rows] == pytest.approx(np.arange(26) * 0.04, abs=1e-9)
    check_drawn_geometry(run, scene, REPORT)                   # line.toml: the report's robot
    assert scene.kinematics_gap < 1e-9                         # the plant's own x, y (CSV: 12 digits)


def test_the_mechanism_is_drawn_with_the_constants_recorded_with_the_run(work):
    from ckc_fmu.core.params import REPORT

    folder = recorded(work, "recorded_d", plant_d=0.75, plant_lm=0.3)
    run, scene = scene_of(folder)
    assert "metrics.json" in run.source and run.robot.d == 0.75 and run.robot.lm == 0.3
    check_drawn_geometry(run, scene, REPORT.with_(d=0.75, lm=0.3))
    assert scene.kinematics_gap > 1e-3                         # ... which the recorded x, y contradict
    p = ckc_fmu("animate", folder, "-o", work / "recorded_d.gif", cwd=work)
    assert p.returncode == 0 and "note: the drawn gripper" in p.stdout, p.stderr


def test_frames_are_the_latest_recorded_rows_at_or_before_the_frame_times():
    from ckc_fmu.analysis.animate import frame_rows

    t = np.round(np.arange(0, 101) * 0.03, 12)                 # recorded every 30 ms, 0 .. 3 s
    rows = frame_rows(t, fps=10, speed=0.5)                    # a frame every 50 ms of simulated time
    assert rows.size == 61
    want = np.floor(np.arange(61) * 0.05 / 0.03 + 1e-9).astype(int)
    assert rows.tolist() == want.tolist()


@pytest.mark.parametrize("fps,speed,frames,delay", [(20, 0.5, 41, 50), (10, 2.0, 6, 100), (25, 1.0, 26, 40)])
def test_gif_has_the_frames_and_delays_asked_for(work, fps, speed, frames, delay):
    from PIL import Image

    out = work / f"anim_{fps}_{speed}.gif"
    p = ckc_fmu("animate", "line", "-o", out, "--fps", fps, "--speed", speed, cwd=work)
    assert p.returncode == 0, p.stderr
    im = Image.open(out)
    assert im.format == "GIF" and im.n_frames == frames == math.floor(1.0 * fps / speed + 1e-9) + 1
    for k in range(im.n_frames):
        im.seek(k)
        assert im.info["duration"] == delay
    assert im.size == (720, 360)


def test_default_output_is_animation_gif_in_the_run_folder(work):
    from PIL import Image

    p = ckc_fmu("animate", "line", "--trail", 0.5, cwd=work)
    assert p.returncode == 0, p.stderr
    assert Image.open(work / "line" / "animation.gif").n_frames == 26


def test_a_run_stopped_at_the_divergence_guard_animates(work):
    from PIL import Image

    info = json.loads((work / "diverged" / "metrics.json").read_text())
    t_end = info["steps"] * info["step_s"]                     # 0.103 s: the guard stopped it
    p = ckc_fmu("animate", "diverged", "--speed", 0.1, "-o", "diverged.gif", cwd=work)
    assert p.returncode == 0, p.stderr
    n = math.floor(t_end / (0.1 / 25) + 1e-9) + 1
    assert Image.open(work / "diverged.gif").n_frames == n
    run, scene = scene_of(work / "diverged", speed=0.1)
    assert scene.err[0] < 1e-6 and scene.err[-1] > 0.045      # the last frames: the arm falling off the path
    from ckc_fmu.core.params import REPORT

    check_drawn_geometry(run, scene, REPORT)


def test_mp4_frames_are_piped_raw_to_ffmpeg(work, tmp_path):
    """A stand-in ffmpeg on the PATH records its arguments and the bytes it was sent."""
    fake = tmp_path / "bin" / "ffmpeg"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\nout=\"\"\nfor a; do out=\"$a\"; done\necho \"$@\" > \"$out.args\"\n"
                    "wc -c > \"$out\"\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    env_path = f"{fake.parent}{os.pathsep}{os.environ['PATH']}"
    out = tmp_path / "line.mp4"
    p = subprocess.run([sys.executable, "-m", "ckc_fmu", "animate", "line", "-o", str(out), "--fps", "20"],
                       cwd=work, capture_output=True, text=True, timeout=300, env={**os.environ, "PATH": env_path})
    assert p.returncode == 0, p.stderr
    assert int(out.read_text().split()[0]) == 21 * 720 * 360 * 4   # 21 RGBA frames of 720 x 360
    args = Path(f"{out}.args").read_text()
    assert "-s 720x360" in args and "-r 20" in args and "-pix_fmt rgba" in args


def _one_line_error(p: subprocess.CompletedProcess, *words: str) -> None:
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    for w in words:
        assert w in p.stderr, p.stderr


def test_a_folder_that_is_not_a_run_is_refused(work, tmp_path):
    (tmp_path / "empty").mkdir()
    _one_line_error(ckc_fmu("animate", tmp_path / "empty", cwd=work), "empty", "results.csv", "metrics.json")
    _one_line_error(ckc_fmu("animate", tmp_path / "nowhere", cwd=work), "nowhere", "not a run folder")


def test_a_csv_without_the_plant_columns_is_refused(work, tmp_path):
    folder = tmp_path / "noplant"
    shutil.copytree(work / "line", folder)
    lines = (folder / "results.csv").read_text().splitlines()
    head = lines[0].split(",")
    keep = [i for i, c in enumerate(head) if c not in ("plant.l1", "plant.l2")]
    (folder / "results.csv").write_text("\n".join(",".join(r.split(",")[i] for i in keep) for r in lines) + "\n")
    info = json.loads((folder / "metrics.json").read_text())
    info.pop("results_sha256")   # as written before runs recorded the digest of their results
    (folder / "metrics.json").write_text(json.dumps(info))
    _one_line_error(ckc_fmu("animate", folder, cwd=work), "results.csv", "plant.l1", "plant.l2")


def test_a_results_csv_changed_after_its_run_is_refused(work, tmp_path):
    """metrics.json records the SHA-256 of its results.csv; a same-shape edit of one value
    (which would otherwise be animated as if the run had recorded it) is refused."""
    folder = tmp_path / "edited"
    shutil.copytree(work / "line", folder)
    text = (folder / "results.csv").read_text()
    head, first, rest = text.split("\n", 2)
    cells = first.split(",")
    cells[1] = repr(float(cells[1]) + 1e-3)
    (folder / "results.csv").write_text("\n".join([head, ",".join(cells), rest]))
    _one_line_error(ckc_fmu("animate", folder, cwd=work), "results.csv", "results_sha256")
    _one_line_error(ckc_fmu("compare", work / "line", folder, "-o", tmp_path / "c.png", cwd=work),
                    "edited", "results_sha256")


def test_unwritable_output_and_unknown_suffix_are_refused(work, tmp_path):
    (tmp_path / "file").write_text("not a folder")
    _one_line_error(ckc_fmu("animate", "line", "-o", tmp_path / "file" / "a.gif", cwd=work), "a.gif")
    _one_line_error(ckc_fmu("animate", "line", "-o", tmp_path / "a.avi", cwd=work), "a.avi", ".avi")
    _one_line_error(ckc_fmu("animate", "line", "-o", tmp_path, cwd=work), str(tmp_path))
    _one_line_error(ckc_fmu("animate", "line", "-o", tmp_path / "a.gif", "--fps", 60, cwd=work), "--fps")
    if shutil.which("ffmpeg") is None:
        _one_line_error(ckc_fmu("animate", "line", "-o", tmp_path / "a.mp4", cwd=work), "a.mp4", "ffmpeg")


def test_an_older_run_whose_scenario_file_is_gone_is_refused(work, tmp_path):
    folder = tmp_path / "orphan"
    shutil.copytree(work / "line", folder)
    info = json.loads((folder / "metrics.json").read_text())
    info["file"] = "gone/elsewhere.toml"
    info.pop("components", None)   # as written before runs recorded their components
    info.pop("roles", None)
    (folder / "metrics.json").write_text(json.dumps(info))
    _one_line_error(ckc_fmu("animate", folder, cwd=work), "metrics.json", "components", "gone/elsewhere.toml")


def test_a_hardware_backed_run_animates_with_the_controllers_robot_constants(work):
    """HardwarePlant has no robot parameters: the mechanism is the controller's model of it."""
    p = ckc_fmu("run", "scenarios/line_hardware.toml", "--with-server", "--stop", 0.5, "--out", "hw", "--no-plots",
                cwd=work)
    assert p.returncode == 0, p.stderr
    from ckc_fmu.core.params import REPORT

    run, scene = scene_of(work / "hw")
    assert run.components["plant"]["model"] == "HardwarePlant" and scene.count == 13
    check_drawn_geometry(run, scene, REPORT)
    p = ckc_fmu("animate", "hw", cwd=work)
    assert p.returncode == 0, p.stderr


def test_run_animate_writes_the_gif_beside_the_results_even_when_the_guard_stops_the_run(work):
    from PIL import Image

    from ckc_fmu.analysis import animate

    for scenario, status, out in (("scenarios/line.toml", 0, "ran"), ("scenarios/line_3sps.toml", 1, "fell")):
        p = ckc_fmu("run", scenario, "--stop", 0.6, "--out", out, "--no-plots", "--animate", cwd=work)
        assert p.returncode == status, p.stderr
        t = np.loadtxt(work / out / "results.csv", delimiter=",", skiprows=1)[:, 0]
        with Image.open(work / out / "animation.gif") as im:   # ckc-fmu animate's defaults: 25 fps, x1
            assert im.n_frames == len(animate.frame_rows(t, 25.0, 1.0)) > 1


def test_the_colour_bar_and_the_readout_cover_no_link_and_every_text_is_readable(work):
    """At 720x360 px: no text under 9 pt (11 px at 90 dpi), and in no frame does a link, a
    rod or a force arrow pass under the stroke colour bar (with its labels) or the corner
    readout (issue 23: the bar sat between the actuators, over the links)."""
    from matplotlib.text import Text

    run, scene = scene_of(work / "line", fps=5.0)
    fig = scene.fig
    assert scene.size == (720, 360)
    renderer = scene.canvas.get_renderer()
    texts = [t for t in fig.findobj(Text) if t.get_text().strip()]
    assert texts and min(t.get_fontsize() for t in texts) >= 9.0, sorted({t.get_fontsize() for t in texts})
    (bar,) = scene.ax.child_axes                                 # the colour bar, an inset of the panel
    boxes = [bar.get_tightbbox(renderer)] + [t.get_window_extent(renderer) for t in scene.ax.texts]
    scene.render(0)
    to_px = scene.ax.transData.transform
    s = np.linspace(0.0, 1.0, 200)[:, None]
    for k in range(scene.count):
        scene.update(k)
        segments = [np.array(a.get_data()).T for a in (*scene.bodies, *scene.rods)]
        offsets, uv = scene.arrows.get_offsets(), np.column_stack([scene.arrows.U, scene.arrows.V])
        segments += [np.array([o, o + d]) for o, d in zip(offsets, uv)]
        for seg in segments:
            pts = to_px(seg[0] + s * (seg[1] - seg[0]))
            for box in boxes:
                inside = ((pts[:, 0] >= box.x0) & (pts[:, 0] <= box.x1) & (pts[:, 1] >= box.y0) & (pts[:, 1] <= box.y1))
                assert not inside.any(), (k, box)
