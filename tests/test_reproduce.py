"""``ckc-fmu reproduce --quick`` through a subprocess, its rows checked against independent
computations: the report's printed values with stated tolerances, closed forms, direct core
calls, and metrics recomputed here from the recorded runs (never the command's earlier output).
The README's comparison tables must equal what the command prints."""
import csv
import json
import math
import re
import tomllib

import numpy as np
import pytest

from conftest import ROOT, run_cli

from ckc_fmu.analysis import metrics
from ckc_fmu.analysis.report import PUBLISHED, markdown
from ckc_fmu.analysis.report.table import GROUPS, slug
from ckc_fmu.core.dynamics import gravity
from ckc_fmu.core.params import REPORT

M1, D = 0.59, 0.737


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    r = run_cli("reproduce", "--quick", "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    data = json.loads((out / "report_table.json").read_text())
    rows = {row["key"]: row for row in data["rows"]}
    return {"out": out, "rows": rows, "stdout": r.stdout, "md": (out / "report_table.md").read_text(),
            "quick": data["quick"]}


def recorded(table, run):
    """results.csv of a run the command made: column -> ndarray (the raw recording)."""
    with open(table["out"] / "runs" / run / "results.csv", newline="") as f:
        rd = list(csv.reader(f))
    return {h: np.array([float(r[i]) for r in rd[1:]]) for i, h in enumerate(rd[0])}


def window(table, run):
    info = json.loads((table["out"] / "runs" / run / "metrics.json").read_text())
    return info["metrics"]["window"]


# ------------------------------------------------------------------ the command as a user runs it

def test_bad_out_exits_2_with_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = run_cli("reproduce", "--quick", "--out", str(blocker / "sub"))
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "--out" in r.stderr and "Traceback" not in r.stderr


def test_every_published_number_has_a_row_with_value_and_reason(table):
    assert table["quick"] is True
    assert [k for k in table["rows"]] == [p.key for p in PUBLISHED]
    for row in table["rows"].values():
        assert row["ours_text"] and row["ours_text"] != "n/a", row["key"]
        assert row["reason"] and row["link"], row["key"]
        if row["ours"] is not None and row["report_value"] is not None and row["comparable"]:
            assert row["difference"] == pytest.approx(row["ours"] - row["report_value"])
    assert table["stdout"].startswith(table["md"])


def scenario_stop(file) -> float:
    """[experiment] stop [s] of a scenario file, read with tomllib: the full length of its runs."""
    with open(file, "rb") as f:
        return float(tomllib.load(f)["experiment"]["stop"])


def md_cells(table, p):
    """The cells of report_table.md's line of a published number."""
    lines = [ln for ln in table["md"].splitlines() if ln.startswith(f"| {p.quantity} | {p.report} |")]
    assert len(lines) == 1, p.key
    return cells(lines[0])


def test_rows_of_shortened_runs_show_their_value_and_are_not_compared(table):
    by_key = {p.key: p for p in PUBLISHED}
    shortened = set()
    for key, row in table["rows"].items():
        p, md = by_key[key], md_cells(table, by_key[key])
        run = row["run"]
        if run is not None:   # the run's own record: its stop and the recording against the file's stop
            info = json.loads((table["out"] / "runs" / run / "metrics.json").read_text())
            stop, full = info["stop_s"], scenario_stop(info["file"])
            assert recorded(table, run)["time"][-1] == pytest.approx(stop, abs=1e-9)
        if run is not None and stop < full:
            shortened.add(run)
            why = f"shortened to {stop:g} s of {full:g} s"
            assert row["difference"] is None, key                           # no difference ...
            assert why in row["reason"] and p.reason not in row["reason"], key   # ... no verdict, says why
            assert row["comparable"] is False and row["ours"] is not None
            assert md[2] == f"{row['ours_text']} (shortened by --quick)"   # the value, marked
            assert md[3] == "—" and why in md[4] and p.reason not in md[4] and "[why]" not in md[4], key
        else:                 # a full-length run: the row as in the full table
            assert row["reason"] == p.reason and row["comparable"] is True, key
            assert md[2] == row["ours_text"] and md[4] == f"{p.reason} ([why]({p.link}))", key
            if row["ours"] is not None and p.report_value is not None:
                assert row["difference"] == pytest.approx(row["ours"] - p.report_value), key
                assert md[3] != "—"
    assert shortened == {"lab_circle", "lab_circle_l1", "lab_circle_both"}


def test_every_link_names_an_existing_section():
    for p in PUBLISHED:
        file, anchor = p.link.split("#")
        heads = [slug(m) for m in re.findall(r"^#+ (.+)$", (ROOT / file).read_text(), flags=re.M)]
        assert anchor in heads, p.link


# ------------------------------------------------------------------ design rows

def test_linearization_against_the_printed_matrix(table):
    rows = table["rows"]
    for key in ("A31", "A41", "A42"):   # the three consistent entries, 0.5 % (MODEL.md)
        assert rows[key]["ours"] == pytest.approx(rows[key]["report_value"], rel=5e-3)
    assert rows["A32"]["ours"] == pytest.approx(rows["A41"]["ours"], rel=1e-12)   # symmetric, not 17.97
    assert abs(rows["A32"]["ours"] - 17.97) > 10
    # an independent finite difference of the core's G: A(3,1) = -(1/m1) dG1/dl1
    h, (l1, l2) = 1e-6, REPORT.home
    dg = (gravity(l1 + h, l2, REPORT)[0] - gravity(l1 - h, l2, REPORT)[0]) / (2 * h)
    assert rows["A31"]["ours"] == pytest.approx(-dg / M1, rel=1e-6)
    assert rows["B31"]["ours"] == pytest.approx(1 / M1) and rows["B42"]["ours"] == pytest.approx(1 / M1)


def test_gains_and_eigenvalues(table):
    rows = table["rows"]
    for n, v in (("kp1", 2400), ("kp2", 2600), ("kd1", 20), ("kd2", 20)):
        assert rows[f"gain_{n}"]["ours"] == pytest.approx(v, rel=2e-4)
    h, (l1, l2) = 1e-6, REPORT.home   # an independent closed loop from finite differences of G
    k = np.array([[(gravity(l1 + h, l2, REPORT)[i] - gravity(l1 - h, l2, REPORT)[i]) / (2 * h),
                   (gravity(l1, l2 + h, REPORT)[i] - gravity(l1, l2 - h, REPORT)[i]) / (2 * h)] for i in (0, 1)])
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-(k + np.diag([2400, 2600])) / M1, -np.diag([20, 20]) / M1]])
    ev = sorted((v for v in np.linalg.eigvals(a) if v.imag > 0), key=abs)
    for key, v in zip(("eig_1", "eig_2"), ev):
        re_, im = map(float, re.findall(r"-?\d+\.\d+", rows[key]["ours_text"]))
        assert (re_, im) == (pytest.approx(v.real, abs=0.006), pytest.approx(v.imag, abs=0.006))
    assert rows["rho_3sps"]["ours"] == pytest.approx(211, rel=0.01)   # MODEL.md's printed value


# ------------------------------------------------------------------ simulation rows, recomputed from the runs

def speeds(col):
    """The actual speed from the recorded lengths and rates with the Jacobian in closed form."""
    l1, l2, r1, r2 = (col[f"plant.{n}"] for n in ("l1", "l2", "l1_dot", "l2_dot"))
    b1, b2 = l2 ** 2 - l1 ** 2 + D ** 2, l1 ** 2 - l2 ** 2 + D ** 2
    q = np.sqrt(4 * D ** 2 * l1 ** 2 - b2 ** 2)
    vx = (l1 * r1 - l2 * r2) / D
    vy = -(l1 * b1 * r1 + l2 * b2 * r2) / (q * D)
    return vx, vy


def test_line_rows_from_the_recording(table):
    rows, col = table["rows"], recorded(table, "sim_line")
    t0, t1 = window(table, "sim_line")
    sel = (col["time"] >= t0 - 1e-12) & (col["time"] <= t1 + 1e-12)
    x, y = col["plant.x"][sel], col["plant.y"][sel]
    dev = np.abs(x + y + 0.42) / math.sqrt(2)   # distance to y = -x - 42 cm, closed form
    assert rows["sim_line_dev"]["ours"] == pytest.approx(1e3 * dev.max(), abs=1e-3)
    assert 1.5 < rows["sim_line_dev"]["ours"] < 4.0   # the size of the report's 4 mm (sag)
    vx, vy = (v[sel] for v in speeds(col))
    sd = np.hypot(col["path.vx_d"], col["path.vy_d"])[sel].mean()
    assert rows["sim_line_v_speed"]["ours"] == pytest.approx(100 * np.hypot(vx, vy).mean() / sd, rel=1e-9)
    assert rows["sim_line_v_x"]["ours"] == pytest.approx(100 * np.abs(vx).mean() / sd, rel=1e-9)
    assert rows["sim_line_v_y"]["ours"] == pytest.approx(100 * np.abs(vy).mean() / sd, rel=1e-9)
    # 45 degrees: each component of the speed is 1/sqrt(2) of it, to the lag's small wobble
    assert rows["sim_line_v_x"]["ours"] == pytest.approx(100 / math.sqrt(2), abs=2.5)
    assert rows["sim_line_v_l1"]["ours"] == pytest.approx(100 * np.abs(col["plant.l1_dot"][sel]).mean() / sd, rel=1e-9)
    # eq. (8) as printed (no square on B2), SI: vy scaled by q_true / q_printed
    l1, l2 = col["plant.l1"][sel], col["plant.l2"][sel]
    b2 = l1 ** 2 - l2 ** 2 + D ** 2
    scale = np.sqrt(4 * D ** 2 * l1 ** 2 - b2 ** 2) / np.sqrt(4 * D ** 2 * l1 ** 2 - b2)
    assert rows["sim_line_v_eq8"]["ours"] == pytest.approx(100 * np.abs(vy * scale).mean() / sd, rel=1e-9)
    assert rows["sim_line_v_eq8"]["ours"] == pytest.approx(76, abs=3)


def test_circle_and_sinusoid_rows(table):
    rows = table["rows"]
    for key, run in (("sim_circle_shift_x", "sim_circle"), ("sim_circle_shift_y", "sim_circle")):
        col = recorded(table, run)
        t0, t1 = window(table, run)
        sel = (col["time"] >= t0 - 1e-12) & (col["time"] <= t1 + 1e-12)
        cx, cy, _, _ = metrics.fit_ellipse(col["plant.x"][sel], col["plant.y"][sel])
        # against the printed circle's centre in inches, directly
        want = (cx - 13.5 * 0.0254) if key.endswith("x") else (cy + 33 * 0.0254)
        assert rows[key]["ours"] == pytest.approx(1e3 * want, abs=0.02)
    assert rows["sim_sin_dev_rms"]["ours"] < rows["sim_sin_dev_max"]["ours"] < 3.0


# ------------------------------------------------------------------ experiment rows

def per_sample(table, run, rate):
    """Mean distance per sample at ``rate`` [Hz] over the mean desired speed, from the recording [1]."""
    col = recorded(table, run)
    t0, t1 = window(table, run)
    t = col["time"]
    idx = np.searchsorted(t, t0 + np.arange(int((t1 - t0) * rate + 1e-9) + 1) / rate - 1e-9)
    step = np.hypot(np.diff(col["plant.x"][idx]), np.diff(col["plant.y"][idx])).mean()
    return step / np.hypot(col["path.vx_d"], col["path.vy_d"])[(t >= t0 - 1e-12) & (t <= t1 + 1e-12)].mean()


def test_sample_and_hold_at_100_hz_reads_the_full_speed(table):
    v = table["rows"]["sim_line_v_100hz"]["ours"]
    assert v == pytest.approx(100 * 100 * per_sample(table, "sim_line_100hz", 100), rel=1e-9)
    assert v > 95


def test_velocity_readings_of_the_experiment(table):
    rows = table["rows"]
    assert rows["exp_line_v_per_sample"]["ours"] == pytest.approx(100 * per_sample(table, "lab_line", 3), rel=1e-9)
    # not divided by T = 1/3 s: a third of the divided reading, exactly
    assert rows["exp_line_v_per_sample"]["ours"] == pytest.approx(rows["exp_line_v_sampled"]["ours"] / 3, rel=1e-9)
    assert rows["exp_line_v_per_sample"]["ours"] == pytest.approx(31, abs=3)   # the report's 31 %
    assert rows["exp_line_v_limit"]["ours"] == pytest.approx(31, abs=2)
    assert rows["exp_line_v_speed"]["ours"] > 95
    assert "completes" in rows["exp_stable"]["ours_text"] and "diverges" in rows["exp_stable"]["ours_text"]


def test_lvdt_offsets_shift_the_real_gripper_not_the_record(table):
    rows = table["rows"]
    # first order: real = measured - J o with J o = (5 mm, 0); the record stays where the loop puts it
    rec = rows["exp_circle_shift_rec_both"]["ours"]
    assert rows["exp_circle_shift_x_both"]["ours"] == pytest.approx(rec - 5.0, abs=0.3)
    assert abs(rec - rows["exp_circle_shift_x"]["ours"]) < 0.5
    assert rows["exp_circle_shift_x_l1"]["ours"] == pytest.approx(rows["exp_circle_shift_x"]["ours"] - 5.0, abs=0.6)


def jac(l1, l2):
    """The Jacobian of MODEL.md in closed form."""
    b1, b2 = l2 ** 2 - l1 ** 2 + D ** 2, l1 ** 2 - l2 ** 2 + D ** 2
    q = math.sqrt(4 * D ** 2 * l1 ** 2 - b2 ** 2)
    return np.array([[l1 / D, -l2 / D], [-l1 * b1 / (q * D), -l2 * b2 / (q * D)]])


def stiffness(l1, l2, h=1e-6):
    """P + K at (l1, l2): the report's kp plus finite differences of the core's G."""
    k = [[(gravity(l1 + h, l2, REPORT)[i] - gravity(l1 - h, l2, REPORT)[i]) / (2 * h),
          (gravity(l1, l2 + h, REPORT)[i] - gravity(l1, l2 - h, REPORT)[i]) / (2 * h)] for i in (0, 1)]
    return np.diag([2400.0, 2600.0]) + np.array(k)


def test_force_offset_row_in_closed_form(table):
    cx, cy = 13.5 * 0.0254, -33 * 0.0254   # the printed circle's centre, inches
    lc = (math.hypot(cx, cy), math.hypot(cx - D, cy))
    df = stiffness(*lc) @ np.linalg.solve(jac(*lc), [-0.005, 0.0])
    dp = jac(*REPORT.home) @ np.linalg.solve(stiffness(*REPORT.home), df)
    assert table["rows"]["exp_line_dev_force_offset"]["ours"] == pytest.approx(
        1e3 * abs(dp[0] + dp[1]) / math.sqrt(2), rel=0.01)


def test_metrics_readings_on_closed_forms():
    t = np.arange(0, 10.0 + 1e-9, 1e-3)
    v = 0.017 / math.sqrt(2)
    x, y = 0.3 + 0.8 * v * t, -0.7 - 0.8 * v * t        # an arm at 80 % of the speed along 45 degrees
    vx_d, vy_d = np.full_like(t, v), np.full_like(t, -v)
    r = metrics.velocity_ratio_per_sample(t, x, y, vx_d, vy_d, (3.0, 9.0), 1 / 3)
    assert r == pytest.approx(0.8 / 3, rel=1e-9)
    assert metrics.velocity_ratio_per_sample(t, x, y, vx_d, vy_d, (3.0, 9.0), 1 / 3, divide=True) == pytest.approx(0.8)
    rx, ry = metrics.velocity_ratio_components(0.8 * vx_d, 0.8 * vy_d, vx_d, vy_d)
    assert (rx, ry) == (pytest.approx(0.8 / math.sqrt(2)), pytest.approx(0.8 / math.sqrt(2)))


# ------------------------------------------------------------------ the README is this command's output

def readme_block(group):
    text = (ROOT / "README.md").read_text()
    m = re.search(rf"<!-- reproduce:{group} -->\n(.*?)<!-- /reproduce -->", text, flags=re.S)
    assert m, f"README.md has no <!-- reproduce:{group} --> block"
    return m.group(1).strip().splitlines()


def cells(line):
    return [c.strip() for c in line.strip().strip("|").split(" | ")]


def test_readme_tables_equal_the_command_output(table):
    from ckc_fmu.analysis.report import Row
    from ckc_fmu.analysis.report.published import PUBLISHED as P

    by_key = {p.key: p for p in P}
    # the README holds the full run's table: rows as without --quick (a shortened run's value
    # and difference differ, the rest must not)
    rows = [Row(by_key[k], r["ours"], r["ours_text"], r["source"], None, r["run"]) for k, r in table["rows"].items()]
    quick = {by_key[k].quantity for k, r in table["rows"].items() if r["shortened"]}
    assert len(quick) == 7
    for group, _ in GROUPS:
        want = markdown(rows, group).strip().splitlines()
        got = readme_block(group)
        assert len(got) == len(want), group
        for g, w, in zip(got, want):
            if cells(w)[0] in quick:   # a shortened run: all but its value and difference
                g, w = cells(g), cells(w)
                assert (g[0], g[1], g[4]) == (w[0], w[1], w[4])
            else:
                assert g == w
