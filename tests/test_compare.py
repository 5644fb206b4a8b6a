"""``ckc-fmu compare``: the table against each run's metrics.json, the figure, runs of different
paths refused (naming the parameters), bad input. Runs of 1 s, made once with ``ckc-fmu run``."""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from conftest import ROOT
from test_animate import ckc_fmu, recorded


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """Report gains, gravity feed-forward and the diverging 3 samples/s run of the line (1 s each)."""
    tmp = tmp_path_factory.mktemp("compare")
    shutil.copytree(ROOT / "scenarios", tmp / "scenarios")
    runs = {"report": ("scenarios/line.toml",),
            "gff": ("scenarios/line.toml", "--set", "controller.gravity_feedforward=true"),
            "diverged": ("scenarios/line_3sps.toml",)}
    for name, args in runs.items():
        p = ckc_fmu("run", *args, "--stop", 1, "--out", name, "--no-plots", cwd=tmp)
        assert p.returncode == (1 if name == "diverged" else 0), p.stderr
    return tmp


def md_table(path: Path) -> dict[str, list[str]]:
    """The Markdown table of compare.md: row name -> cells."""
    rows = {}
    for line in path.read_text().splitlines():
        if line.startswith("| ") and not line.startswith("| |"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            rows[cells[0]] = cells[1:]
    return rows


def expected(info: dict, key: str) -> str:
    """The value of a table row read straight from a metrics.json, formatted as the table does."""
    where, _, name = key.partition(".")
    v = info.get(key) if where != "metrics" else (info.get("metrics") or {}).get(name)
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return " .. ".join(format(float(x), ".6g") for x in v)
    return format(v, ".6g") if isinstance(v, float) else str(v)


def test_the_table_holds_each_runs_metrics_json(work):
    p = ckc_fmu("compare", "report", "gff", "--labels", "report gains,gravity ff", "-o", "out/cmp.png", cwd=work)
    assert p.returncode == 0, p.stderr
    rows = md_table(work / "out" / "cmp.md")
    infos = [json.loads((work / n / "metrics.json").read_text()) for n in ("report", "gff")]
    keys = ["scenario", "algorithm", "step_s", "completed", "wall_time_s", "real_time_factor"] + \
        [f"metrics.{k}" for k in infos[0]["metrics"] if k not in ("notes", "circle_fit")]
    assert set(keys) <= set(rows)
    for key in keys:
        assert rows[key] == [expected(info, key) for info in infos], key
    # the runs' own numbers: gravity feed-forward removes most of the report gains' sag (1 s: no window yet)
    dev = [float(c) for c in rows["metrics.max_path_deviation_mm"]]
    assert dev[0] > 1.0 and dev[1] < 0.2 * dev[0]
    for key in keys:                                            # the terminal shows the same cells
        line = next(s for s in p.stdout.splitlines() if s.split() and s.split()[0] == key)
        for c in rows[key]:
            assert c in line


def test_the_figure_is_written_and_opens(work):
    from PIL import Image

    p = ckc_fmu("compare", "report", "gff", cwd=work)
    assert p.returncode == 0, p.stderr
    im = Image.open(work / "results" / "compare" / "compare.png")  # the default: under results/
    assert im.format == "PNG" and im.size[0] > 1000
    assert (work / "results" / "compare" / "compare.md").is_file()
    assert not list(work.glob("compare.*"))


def test_a_run_stopped_at_the_guard_compares_with_its_metrics_missing(work):
    p = ckc_fmu("compare", "report", "diverged", "-o", "div.png", cwd=work)
    assert p.returncode == 0, p.stderr
    rows = md_table(work / "div.md")
    assert rows["completed"] == ["true", "false"]
    assert rows["metrics.max_path_deviation_mm"][1] == "—"
    assert rows["error"][1].startswith("diverged at t = 0.103 s")


def test_runs_of_different_paths_are_refused_naming_the_parameters(work):
    recorded(work, "longer", source="report", path_length=0.12, path_speed=0.02)
    p = ckc_fmu("compare", "report", "longer", cwd=work)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert "length: 0.1 (report), 0.12 (longer)" in p.stderr and "speed: 0.017 (report), 0.02 (longer)" in p.stderr
    assert "kind" not in p.stderr
    # the same path recorded the new way compares with an older run of it
    recorded(work, "same", source="report")
    assert ckc_fmu("compare", "report", "same", "-o", "same.png", cwd=work).returncode == 0


@pytest.mark.parametrize("args,words", [
    (("report",), ("at least two",)),
    (("report", "nowhere"), ("nowhere", "not a run folder")),
    (("report", "gff", "--labels", "a"), ("--labels", "2")),
    (("report", "gff", "--labels", "a,a"), ("--labels",)),
    (("report", "gff", "-o", "x.jpg"), ("x.jpg", ".png")),
    (("report", "gff", "-o", "scenarios/line.toml/x.png"), ("x.png",)),
])
def test_bad_input_is_one_line_and_exit_2(work, args, words):
    p = ckc_fmu("compare", *args, cwd=work)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    for w in words:
        assert w in p.stderr


def _load(work, *names):
    from ckc_fmu.analysis import rundir

    return [rundir.load(work / n) for n in names]


def test_the_table_and_the_legend_name_the_parameters_that_differ(work):
    from ckc_fmu.analysis import compare

    # a third run with the report's gains run by the Jacobi master: two settings differ in three runs
    p = ckc_fmu("run", "scenarios/line.toml", "--stop", 1, "--algorithm", "jacobi", "--out", "jacobi", "--no-plots",
                cwd=work)
    assert p.returncode == 0, p.stderr
    names = ("report", "jacobi", "gff")
    runs = _load(work, *names)
    infos = [json.loads((work / n / "metrics.json").read_text()) for n in names]
    ff = [info["components"]["controller"]["parameters"]["gravity_feedforward"] for info in infos]
    assert ff == [False, False, True]                   # what the runs recorded, read independently
    assert compare.differences(runs) == [("algorithm", ["gauss-seidel", "jacobi", "gauss-seidel"]),
                                         ("controller.gravity_feedforward", ["false", "false", "true"])]
    assert compare.legend_labels(runs, names) == [
        "report: algorithm=gauss-seidel, gravity_feedforward=false",
        "jacobi: algorithm=jacobi, gravity_feedforward=false",
        "gff: algorithm=gauss-seidel, gravity_feedforward=true"]
    p = ckc_fmu("compare", *names, "-o", "three.png", cwd=work)
    assert p.returncode == 0, p.stderr
    rows = md_table(work / "three.md")
    assert rows["controller.gravity_feedforward"] == ["false", "false", "true"]
    assert "controller.kp1" not in rows and "plant.m" not in rows   # the same in all three: not listed
    line = next(s for s in p.stdout.splitlines() if "controller.gravity_feedforward" in s)
    assert line.split()[1:] == ["false", "false", "true"]


def test_each_run_has_its_own_style_and_the_desired_path_lies_beneath(work):
    from ckc_fmu.analysis import compare

    runs = _load(work, "report", "gff", "diverged")
    fig = compare.figure(runs, ["a", "b", "c"])
    full, zoom, dev = fig.axes[:3]
    for ax in (full, zoom, dev):
        lines = [ln for ln in ax.get_lines() if ln.get_label().split(":")[0] in ("a", "b", "c")]
        assert len(lines) == 3
        styles = {(ln.get_linestyle(), ln.get_marker(), ln.get_color()) for ln in lines}
        assert len(styles) == 3 and len({s[0] for s in styles}) == 3 and len({s[1] for s in styles}) == 3
        desired = [ln for ln in ax.get_lines() if ln.get_label() == "desired path"]
        if ax is not dev:
            assert len(desired) == 1 and desired[0].get_zorder() < min(ln.get_zorder() for ln in lines)
    legend = fig.legends[0]
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts[0] == "desired path" and texts[-1] == "tracking window" and len(texts) == 5
