"""What ``ckc-fmu view`` and ``run --live`` refuse, and what they must not print: an export
that cannot be written, a file given for a folder, a --live port or --live-host refused
before an output folder is made, a kept sweep run whose scenario changed since the sweep
(drawn with the wrong path otherwise), a page closed while it was being sent (no traceback).
"""
from __future__ import annotations

import socket
import struct
import threading
import time
from pathlib import Path

import pytest

from conftest import ROOT, run_cli
from ckc_fmu.core.errors import InputError


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("refusals") / "line"
    p = run_cli("run", "line", "--stop", "0.3", "--out", str(out), "--no-plots", "--quiet")
    assert p.returncode == 0, p.stderr
    return out


def one_error_line(p, needle: str) -> None:
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr and p.stderr.count("\n") == 1, p.stderr
    assert needle in p.stderr, p.stderr


def test_export_to_a_path_that_cannot_be_written_is_one_line_and_exit_2(short_run, tmp_path):
    p = run_cli("view", str(short_run), "--export", "/proc/ckc-fmu-view.html")
    one_error_line(p, "ckc-fmu view: error: --export /proc/ckc-fmu-view.html: cannot be written (")
    # a writable one: the whole page, and no temporary file left beside it
    out = tmp_path / "page.html"
    p = run_cli("view", str(short_run), "--export", str(out))
    assert p.returncode == 0, p.stderr
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert sorted(f.name for f in tmp_path.iterdir()) == ["page.html"]


def test_a_file_given_for_the_run_folder_is_named_as_a_file(short_run):
    p = run_cli("view", str(short_run / "results.csv"), "--no-browser")
    one_error_line(p, f"{short_run / 'results.csv'}: not a run folder (a file; give the folder holding")


def test_live_port_out_of_range_is_refused_before_the_output_folder_is_made(tmp_path):
    out = tmp_path / "never"
    p = run_cli("run", "line", "--out", str(out), "--live", "99999", "--no-browser")
    one_error_line(p, "ckc-fmu run: error: --live 99999: expected a port 0..65535")
    assert not out.exists()
    assert p.stdout == ""  # not even the run's header: nothing started


def test_live_host_without_live_is_refused(tmp_path):
    out = tmp_path / "never"
    p = run_cli("run", "line", "--out", str(out), "--live-host", "0.0.0.0")
    one_error_line(p, "ckc-fmu run: error: --live-host 0.0.0.0: only with --live")
    assert not out.exists()


def test_a_page_closed_while_it_is_sent_prints_no_traceback(capfd):
    from ckc_fmu.analysis.view.server import PageServer

    sent = threading.Event()
    big = "x" * 20_000_000  # far more than the socket buffers: the server is still writing when reset

    def page() -> str:
        sent.set()
        return big

    server = PageServer({"/": page}).start()
    try:
        before = threading.active_count()
        host, port = server.httpd.server_address[:2]
        s = socket.create_connection((host, port))
        s.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")
        assert sent.wait(30)
        assert s.recv(1000).startswith(b"HTTP/1.1 200")
        s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))  # close = reset
        s.close()
        for _ in range(300):  # the handler thread ends once its write failed
            if threading.active_count() < before + 1:
                break
            time.sleep(0.05)
        assert threading.active_count() < before + 1
    finally:
        server.close()
    err = capfd.readouterr().err
    assert "Traceback" not in err and "ConnectionResetError" not in err and "BrokenPipeError" not in err, err


# ------------------------------------------------------------------------------------------
# a sweep's kept run: drawn with the sweep's own definition, or refused

def test_a_kept_run_of_an_fmi3_sweep_opens_and_is_refused_once_its_scenario_changed(tmp_path):
    from ckc_fmu.commands.view import pages_for
    from ckc_fmu.export.build.versions import resolve_model

    work = tmp_path / "work"
    work.mkdir()
    scenario = work / "line.toml"
    scenario.write_text((ROOT / "scenarios" / "line.toml").read_text(encoding="utf-8"), encoding="utf-8")
    (work / "s.toml").write_text('scenario = "line.toml"\nname = "s"\n[experiment]\nstop = 0.2\n[sweep]\n'
                                 'mode = "grid"\n[sweep.parameters]\n"controller.kp1" = [1200.0, 2400.0]\n')
    # started from work/ with a relative sweep file, as a user does; viewed from another folder
    p = run_cli("sweep", "s.toml", "--fmi", "3", "--workers", "1", "--keep-results", "--quiet", "--no-plots",
                cwd=work)
    assert p.returncode == 0, p.stderr
    folder = work / "results" / "s"
    pages, kind = pages_for(folder, resolve_model)
    assert kind == "sweep" and "/runs/1/" in pages
    page = pages["/runs/1/"]()  # the FMI 3.0 builds it ran, found again: same base digest
    assert "controller.kp1=2400.0" in page and "s.toml run 1" in page
    # the path edited after the sweep: the kept run would be drawn along another curve
    text = scenario.read_text(encoding="utf-8")
    assert "length = 0.10, approach_time = 2.0" in text
    scenario.write_text(text.replace("length = 0.10, approach_time = 2.0", "length = 0.20, approach_time = 0.5"),
                        encoding="utf-8")
    pages, _ = pages_for(folder, resolve_model)
    with pytest.raises(InputError, match=r"its scenario .*line\.toml or experiment changed since the sweep ran: "
                                         r"the base digest differs"):
        pages["/runs/1/"]()
