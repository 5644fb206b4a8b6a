"""``ckc-fmu view``: the run page in a real browser (Debian's chromium driven by Playwright).

The page is loaded as a user loads it (the served URL, and the exported file from file://
with the network off); the test reads back what the page draws (Plotly's trace data of the
mechanism) and checks it against results.csv: the links drawn at the cursor have the
recorded lengths l1, l2. The token rule of a non-loopback bind is checked over HTTP.
Skipped, saying why, where chromium or Playwright is missing.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_cli

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed (pip install playwright)")
    if not Path(CHROMIUM).is_file():
        pytest.skip(f"no chromium at {CHROMIUM} (apt-get install chromium)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def line_run(tmp_path_factory):
    """The line study, 8 s, as a user runs it."""
    tmp = tmp_path_factory.mktemp("view")
    p = run_cli("run", str(ROOT / "scenarios" / "line.toml"), "--out", str(tmp / "line"), "--no-plots", "--quiet")
    assert p.returncode == 0, p.stderr
    return tmp / "line"


def open_page(browser, url: str, offline: bool = False):
    ctx = browser.new_context(viewport={"width": 1300, "height": 1500}, offline=offline)
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(url)
    pg.wait_for_function("window.ckcView && window.ckcView.ready", timeout=90_000)
    return pg, errors


def drawn_links(pg) -> tuple[np.ndarray, np.ndarray]:
    """(pivots, gripper ends) of the two links as the mechanism plot draws them [mm]."""
    d = pg.evaluate("(() => { const d = document.getElementById('mech').data;"
                    " const l = d.filter(t => /^link [12]/.test(t.name));"
                    " return l.map(t => [t.x, t.y]); })()")
    assert len(d) == 2
    pivots = np.array([[d[k][0][0], d[k][1][0]] for k in range(2)])
    ends = np.array([[d[k][0][1], d[k][1][1]] for k in range(2)])
    return pivots, ends


def recorded(run: Path) -> tuple[tuple[str, ...], np.ndarray]:
    with open(run / "results.csv") as f:
        head = tuple(f.readline().strip().split(","))
        return head, np.loadtxt(f, delimiter=",")


def check_cursor_moves_the_mechanism(pg, run: Path) -> None:
    head, data = recorded(run)
    l1, l2 = data[:, head.index("plant.l1")], data[:, head.index("plant.l2")]
    t = data[:, 0]
    for when in (0.0, 2.5, 4.0, 7.999):
        pg.evaluate(f"window.ckcView.setTime({when})")
        row = pg.evaluate("window.ckcView.row()")
        assert row == int(np.searchsorted(t, when + 1e-12, side="right") - 1)
        pivots, ends = drawn_links(pg)
        lengths = np.linalg.norm(ends - pivots, axis=1) * 1e-3  # [m]
        assert abs(lengths[0] - l1[row]) < 1e-9 and abs(lengths[1] - l2[row]) < 1e-9, (when, lengths, l1[row], l2[row])
    # the gripper moved along the line between those times (not a static picture)
    pg.evaluate("window.ckcView.setTime(2.5)")
    a = drawn_links(pg)[1][0]
    pg.evaluate("window.ckcView.setTime(6.0)")
    b = drawn_links(pg)[1][0]
    assert np.linalg.norm(b - a) > 20.0  # [mm]


def test_view_served_page_draws_the_plots_and_the_mechanism_at_the_recorded_lengths(browser, line_run, tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "ckc_fmu", "view", str(line_run), "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        m = re.search(r"(http://127\.0\.0\.1:\d+/)", line)
        assert m, (line, proc.stderr.read() if proc.poll() is not None else "")
        pg, errors = open_page(browser, m.group(1))
        for plot in ("mech", "xy", "dev", "vel", "force", "free"):
            n = pg.evaluate(f"document.getElementById('{plot}').data.length")
            assert n >= 1, plot
        names = pg.evaluate("document.getElementById('xy').data.map(t => t.name)")
        assert names[0] == "desired curve" and "gripper path" in names  # the desired path drawn beneath
        check_cursor_moves_the_mechanism(pg, line_run)
        table = pg.evaluate("document.getElementById('metrics').innerText")
        assert "max path deviation" in table and "1.919 mm" in table  # metrics.json of the line
        pg.screenshot(path=str(tmp_path / "view.png"), full_page=True)
        assert errors == []
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_exported_page_opens_from_file_with_the_network_off(browser, line_run, tmp_path):
    out = tmp_path / "line.html"
    p = run_cli("view", str(line_run), "--export", str(out))
    assert p.returncode == 0, p.stderr
    html = out.read_text()
    assert not re.search(r"<script[^>]+src=", html)  # every script inlined
    assert "cdn." not in html.split("<script>", 1)[0]
    pg, errors = open_page(browser, out.as_uri(), offline=True)
    assert pg.evaluate("typeof Plotly") == "object"
    assert pg.evaluate("document.getElementById('dev').data.length") == 2
    check_cursor_moves_the_mechanism(pg, line_run)
    assert errors == []


def test_a_non_loopback_bind_refuses_requests_without_the_token(line_run):
    proc = subprocess.Popen([sys.executable, "-m", "ckc_fmu", "view", str(line_run), "--no-browser",
                             "--host", "0.0.0.0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        m = re.search(r"http://0\.0\.0\.0:(\d+)/\?token=([\w-]+)", line)
        assert m, line
        port, token = m.groups()
        base = f"http://127.0.0.1:{port}/"
        for url in (base, base + "?token=", base + "?token=" + token[:-1] + ("A" if token[-1] != "A" else "B")):
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(url, timeout=30)
            assert e.value.code == 403
        with urllib.request.urlopen(base + "?token=" + token, timeout=60) as r:
            assert r.status == 200 and b"ckc-data" in r.read()
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_view_refuses_what_is_not_a_run_folder(tmp_path):
    p = run_cli("view", str(tmp_path), "--no-browser")
    assert p.returncode == 2 and "not a run folder" in p.stderr and p.stderr.count("\n") == 1, p.stderr


def test_a_sweep_folder_shows_its_runs_and_opens_a_kept_run(browser, tmp_path):
    sweep = tmp_path / "kp.toml"
    sweep.write_text(f'scenario = "{ROOT / "scenarios" / "line.toml"}"\nname = "kp"\n[experiment]\nstop = 0.5\n'
                     '[sweep]\nmode = "grid"\n[sweep.parameters]\n"controller.kp1" = [1200.0, 2400.0]\n'
                     '"controller.kp2" = [2600.0, 5200.0]\n')
    p = run_cli("sweep", str(sweep), "--workers", "1", "--out", str(tmp_path / "out"), "--keep-results",
                "--quiet", "--no-plots", timeout=600)
    assert p.returncode == 0, p.stderr
    proc = subprocess.Popen([sys.executable, "-m", "ckc_fmu", "view", str(tmp_path / "out"), "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        m = re.search(r"(http://127\.0\.0\.1:\d+/)", proc.stdout.readline())
        assert m
        pg, errors = open_page(browser, m.group(1))
        heat = pg.evaluate("document.getElementById('sweepplot').data[0]")
        assert heat["type"] == "heatmap" and heat["x"] == [1200, 2400] and heat["y"] == [2600, 5200]
        rows = pg.evaluate("Array.from(document.querySelectorAll('#runs tr')).map(r => r.innerText)")
        assert len(rows) == 5  # the header and four runs
        with open(tmp_path / "out" / "runs.csv") as f:
            assert {int(r.split(",")[0]) for r in f.readlines()[1:]} == {0, 1, 2, 3}
        pg.click("#runs tr:nth-child(3)")  # the second run
        pg.wait_for_function("window.ckcView && window.ckcView.ready", timeout=90_000)
        assert pg.url.endswith("/runs/1/")
        head, data = recorded(tmp_path / "out" / "runs" / "00001")
        pg.evaluate("window.ckcView.setTime(0.4)")
        row = pg.evaluate("window.ckcView.row()")
        pivots, ends = drawn_links(pg)
        lengths = np.linalg.norm(ends - pivots, axis=1) * 1e-3
        assert abs(lengths[0] - data[row, head.index("plant.l1")]) < 1e-9
        with open(tmp_path / "out" / "runs.csv") as f:
            head_runs = f.readline().strip().split(",")
            run1 = dict(zip(head_runs, f.readlines()[1].strip().split(",")))
        source = pg.evaluate("document.getElementById('source').innerText")
        assert (f"controller.kp1={float(run1['controller.kp1'])!r}, controller.kp2={float(run1['controller.kp2'])!r}"
                in source), source
        assert errors == []
    finally:
        proc.terminate()
        proc.wait(timeout=20)

