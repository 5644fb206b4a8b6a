"""``ckc-fmu view``: the run page in a real browser (Debian's chromium driven by Playwright).

The page is loaded as a user loads it (the served URL, and the exported file from file://
with the network off); the test reads back what the page draws (Plotly's trace data of the
mechanism) and checks it against results.csv: the links drawn at the cursor have the
recorded lengths l1, l2. The token rule of a non-loopback bind is checked over HTTP.
Skipped, saying why, where chromium or Playwright is missing.
"""
from __future__ import annotations

import json
import os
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
        shots = Path(os.environ.get("CKC_FMU_SCREENSHOTS") or tmp_path)  # docs/img/view_line.png: docs/viewer.md
        pg.screenshot(path=str(shots / "view_line.png"), full_page=True)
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



# ------------------------------------------------------------------------------------------
# run --live: the page fed while the run goes on, and its Stop

def _start_live(*args: str) -> tuple[subprocess.Popen, str, list[str]]:
    """A ``ckc-fmu run --live`` in the background; (process, page URL, stderr lines so far and after)."""
    proc = subprocess.Popen([sys.executable, "-m", "ckc_fmu", "run", *args, "--live", "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    url = None
    while url is None:
        line = proc.stderr.readline()
        if not line:
            raise AssertionError(f"no live page announced: {''.join(lines)}")
        lines.append(line)
        m = re.search(r"live page at (http://127\.0\.0\.1:\d+/)", line)
        url = m.group(1) if m else None

    import threading

    def drain(stream, into):
        for line in stream:
            into.append(line)
    out: list[str] = []
    threading.Thread(target=drain, args=(proc.stderr, lines), daemon=True).start()
    threading.Thread(target=drain, args=(proc.stdout, out), daemon=True).start()
    return proc, url, lines


def test_live_page_follows_a_real_time_run_and_its_stop_ends_it_with_zero_forces(browser, tmp_path):
    out = tmp_path / "live"
    proc, url, err = _start_live(str(ROOT / "scenarios" / "line_hardware.toml"), "--with-server", "--realtime",
                                 "--stop", "30", "--out", str(out), "--no-plots")
    try:
        pg, errors = open_page(browser, url)
        pg.wait_for_function("window.ckcView.stats().rows > 0", timeout=30_000)
        pg.wait_for_timeout(3000)
        s = pg.evaluate("window.ckcView.stats()")
        rate = (s["updates"] - 1) / ((s["last"] - s["first"]) / 1000.0)
        assert rate >= 20.0, s
        if os.environ.get("CKC_FMU_SCREENSHOTS"):  # the README's picture of the live page (docs/viewer.md)
            pg.set_viewport_size({"width": 1300, "height": 1100})
            pg.wait_for_timeout(500)
            pg.screenshot(path=str(Path(os.environ["CKC_FMU_SCREENSHOTS"]) / "view_live.png"))
        pg.click("#stop")
        assert proc.wait(timeout=60) == 1
        pg.wait_for_function("document.getElementById('status').innerText.includes('stopped from the live view')",
                             timeout=30_000)
        page_rows = pg.evaluate("window.ckcView.stats().rows")
        last = pg.evaluate("(() => { const d = document.getElementById('free').data[0]; "
                           "return [d.x[d.x.length - 1], d.y[d.y.length - 1]]; })()")
        assert errors == []
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    said = "".join(err)
    assert "stopped from the live view at t = " in said, said
    head, data = recorded(out)
    t_stop = float(re.search(r"stopped from the live view at t = ([\d.]+) s", said).group(1))
    assert 3.0 < t_stop < 29.9  # (the page opens when the browser has read plotly.js: on a busy machine late)
    assert data[-1, 0] == pytest.approx(t_stop, abs=1e-9)          # every row up to the stop
    assert np.allclose(np.diff(data[:, 0]), 1e-3, atol=1e-9) and data[0, 0] == 0.0
    # the page had rows all along, thinned (at most 20 a batch, 25 batches a second), never more than recorded
    assert 150 * t_stop < page_rows <= data.shape[0], (page_rows, t_stop)
    # the page's last sample is the last recorded row (the free plot shows plant.y)
    assert last[0] == pytest.approx(data[-1, 0], abs=1e-12)
    assert last[1] == pytest.approx(data[-1, head.index("plant.y")], abs=1e-12)
    info = json.loads((out / "metrics.json").read_text())
    assert info["completed"] is False and "stopped from the live view" in info["error"]
    assert info["robot_server"]["forces"] == [0.0, 0.0]             # the server's last force write


def test_closing_live_pages_never_affects_the_run(browser, tmp_path):
    out = tmp_path / "closed"
    # 10 s in real time: both pages open while it runs, even where loading a page takes seconds
    proc, url, err = _start_live("line", "--realtime", "--stop", "10", "--out", str(out), "--no-plots")
    try:
        for _ in range(2):
            pg, _errors = open_page(browser, url)
            pg.wait_for_function("window.ckcView.stats().rows > 0", timeout=30_000)
            pg.context.close()
        assert proc.wait(timeout=60) == 0, "".join(err)
    finally:
        if proc.poll() is None:
            proc.kill()
    head, data = recorded(out)
    assert data.shape[0] == 10001
