"""A new user's first hour (issue 23): the frictions met running the verbs as a newcomer
does, each removed; ``ckc-fmu`` as a user runs it (``python -m ckc_fmu``, piped)."""
from __future__ import annotations

import io
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SC = ROOT / "scenarios"
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
PROGRESS = re.compile(r"t = +([0-9.]+) / ([0-9.]+) s")


def cli(*args, cwd: Path, timeout: float = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ckc_fmu", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=env or ENV)


# ---------------------------------------------------------------------------------------------
# 1. progress off a terminal, --quiet

def test_a_piped_run_has_no_carriage_returns_and_at_most_ten_progress_lines(tmp_path):
    """Paced to the wall clock for 3 s (longer than the 2 s before progress shows): stderr is a
    pipe, so no bar redrawn with \\r, but plain lines, one per tenth of the stop time passed."""
    r = cli("run", "line", "--out", tmp_path / "X", "--no-plots", "--realtime", "--stop", 3, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr and "\r" not in r.stdout, repr(r.stderr[-500:])
    lines = [ln for ln in r.stderr.splitlines() if PROGRESS.search(ln)]
    assert 1 <= len(lines) <= 10, r.stderr
    times = [float(PROGRESS.search(ln).group(1)) for ln in lines]
    assert times == sorted(times) and all(0 < t <= 3.0 for t in times), lines
    tenths = [int(re.search(r"\( *(\d+) %", ln).group(1)) for ln in lines]
    assert len(set(tenths)) == len(tenths) and all(t % 10 == 0 for t in tenths), lines
    for t, pct in zip(times, tenths):  # each line comes once the run has passed its tenth
        assert t >= pct / 100 * 3.0 - 1e-9, (t, pct)


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("stream, tty", [(io.StringIO(), False), (_Terminal(), True)])
def test_progress_redraws_in_place_only_on_a_terminal(stream, tty):
    from ckc_fmu.commands.run import _Progress

    clock = iter(range(10_000))  # one "second" per call: past the 2 s at once
    p = _Progress(True, stream=stream, clock=lambda: float(next(clock)))
    for k in range(801):  # t = 0 .. 8 s in 10 ms
        p(k * 0.01, 8.0)
    p.done()
    text = stream.getvalue()
    if tty:
        assert text.count("\r") > 100 and text.endswith("\n") and text.count("\n") == 1
    else:
        assert "\r" not in text
        got = [float(m.group(1)) for m in PROGRESS.finditer(text)]
        # the first call past 2 "s" is at t = 0.03; then one line per 0.8 s of simulated time
        assert got == pytest.approx([0.8 * k for k in range(1, 11)]), text


class _Table:
    """What the sweep's progress reads of its run table: the rows so far and their counts."""

    def __init__(self) -> None:
        self.rows = []

    def counts(self) -> dict:
        return {"ok": len(self.rows), "failed": 0, "diverged": 0}


@pytest.mark.parametrize("tty", [False, True])
def test_sweep_progress_redraws_in_place_only_on_a_terminal(tty):
    from ckc_fmu.sweep.execute import Progress

    stream = _Terminal() if tty else io.StringIO()
    p, table = Progress(False, 0, stream=stream), _Table()
    for k in range(39):  # the 39 runs of rate_vs_gain, one finished at a time
        table.rows.append(k)
        p(table, 39)
    text = stream.getvalue()
    if tty:
        assert text.startswith("\r") and text.endswith("\n") and text.count("\n") == 1
    else:
        assert "\r" not in text
        done = [int(m.group(1)) for m in re.finditer(r"\] (\d+)/39 runs", text)]
        assert done == [1, 4, 8, 12, 16, 20, 24, 28, 32, 36, 39], text  # the first run, then the first past each tenth


def test_quiet_prints_only_the_files_written(tmp_path):
    r = cli("run", "line", "--out", tmp_path / "X", "--no-plots", "--stop", 0.5, "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stderr == "", r.stderr
    assert r.stdout.splitlines() == [f"  wrote {tmp_path / 'X' / 'results.csv'}, "
                                             f"{tmp_path / 'X' / 'metrics.json'}"], r.stdout


# ---------------------------------------------------------------------------------------------
# 2. did you mean; --set blamed as --set; the parameters offered

def _one_line_2(r: subprocess.CompletedProcess) -> str:
    assert r.returncode == 2, (r.returncode, r.stdout[-1000:], r.stderr[-1000:])
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]


def test_a_mistyped_verb_is_offered_the_close_one(tmp_path):
    line = _one_line_2(cli("rn", "line", cwd=tmp_path))
    assert "invalid choice: 'rn' (did you mean 'run'?)" in line, line
    assert "'export-crosscheck'" in line  # the whole list still follows
    line = _one_line_2(cli("run", "line", "--algorithm", "jacobii", cwd=tmp_path))
    assert "(did you mean 'jacobi'?)" in line, line


def test_a_mistyped_option_scenario_or_sweep_name_is_offered_the_close_one(tmp_path):
    line = _one_line_2(cli("run", "line", "--stpo", 3, cwd=tmp_path))
    assert line.startswith("ckc-fmu run: error: unrecognized arguments: --stpo 3 (did you mean '--stop'"), line
    line = _one_line_2(cli("compare", "a", "b", "--lables", "x,y", cwd=tmp_path))
    assert line.startswith("ckc-fmu compare: error: unrecognized arguments:") and "'--labels'" in line, line
    line = _one_line_2(cli("run", "lin", cwd=tmp_path))
    assert "lin: no such scenario file" in line and "(did you mean 'line'?)" in line, line
    assert "line, line_3sps" in line                                      # the whole list still follows
    line = _one_line_2(cli("sweep", "rate_vs_gian", cwd=tmp_path))
    assert "(did you mean 'rate_vs_gain'?)" in line, line


def test_an_unknown_set_parameter_is_offered_the_close_one_and_only_parameters_are_listed(tmp_path):
    from fmpy import read_model_description

    from ckc_fmu.export.build.versions import resolve_model

    md = read_model_description(str(resolve_model("CartesianPD", "test")))
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    params = {v.name for v in md.modelVariables if v.causality == "parameter" and v.variability != "constant"}
    assert {"x_d", "l1"} <= inputs and "kp1" in params
    line = _one_line_2(cli("run", "line", "--out", tmp_path / "X", "--set", "controller.kpp1=2000", cwd=tmp_path))
    assert line.startswith("ckc-fmu run: error: --set controller.kpp1: ") and "(did you mean 'kp1'?)" in line, line
    listed = set(line.split("expected one of its parameters ", 1)[1].split(" (or", 1)[0].split(", "))
    assert listed == params, (listed ^ params)
    assert not listed & inputs


def test_a_set_without_its_instance_is_offered_the_instance_that_has_the_parameter(tmp_path):
    """--set kp1=3 (issue 23): the instance that has kp1 is named; a name no component has gets
    the close ones; nothing runs (no output folder)."""
    line = _one_line_2(cli("run", "line", "--out", tmp_path / "X", "--set", "kp1=3000", cwd=tmp_path))
    assert line == "ckc-fmu run: error: --set kp1=3000: no instance named; did you mean --set controller.kp1=3000?"
    line = _one_line_2(cli("run", "line", "--out", tmp_path / "X", "--set", "m1=0.5", cwd=tmp_path))
    # m1 is a robot constant of the plant, the controller and the path: each is offered
    assert line.startswith("ckc-fmu run: error: --set m1=0.5: no instance named; did you mean ") and all(
        f"--set {inst}.m1=0.5" in line for inst in ("path", "controller", "plant")), line
    line = _one_line_2(cli("run", "line", "--out", tmp_path / "X", "--set", "kq1=1", cwd=tmp_path))
    assert "no component has a parameter 'kq1'" in line and "'kp1'" in line, line
    assert not (tmp_path / "X").exists()


def test_a_value_the_fmu_refuses_is_blamed_where_it_was_given(tmp_path):
    r = cli("run", "line", "--out", tmp_path / "X", "--no-plots", "--set", "plant.m1=-1", cwd=tmp_path, timeout=120)
    line = _one_line_2(r)
    assert line.startswith("ckc-fmu run: error: --set plant.m1: invalid parameter: ") and "m1" in line, line
    assert "line.toml" not in line and "components.plant" not in line, line
    text = (SC / "line.toml").read_text()
    assert text.count("parameters = { max_step = 1e-3 }") == 1
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("parameters = { max_step = 1e-3 }", "parameters = { max_step = 1e-3, m1 = -1.0 }"))
    r = cli("run", bad, "--out", tmp_path / "Y", "--no-plots", "--set", "plant.max_step=1e-3", cwd=tmp_path,
            timeout=120)
    line = _one_line_2(r)
    assert f"{bad}: components.plant.parameters: invalid parameter: " in line and "--set" not in line, line


def test_setting_a_connected_input_is_blamed_on_set_not_on_the_file(tmp_path):
    line = _one_line_2(cli("run", "line", "--out", tmp_path / "X", "--set", "controller.x_d=0.3", cwd=tmp_path))
    assert line.startswith("ckc-fmu run: error: --set controller.x_d: controller.x_d is an input fed by the "
                           "connection from path.x_d"), line
    assert "expected a parameter of CartesianPD" in line and "components.controller.parameters" not in line, line
    assert not (tmp_path / "X").exists()


def test_a_folder_named_like_a_bundled_scenario_does_not_hide_it(tmp_path):
    """'run line --out line' leaves a folder ./line; 'run line' then still means the bundled
    scenario (it said 'line: scenario file not found'); likewise for a bundled sweep."""
    r = cli("run", "line", "--out", "line", "--no-plots", "--stop", 0.05, "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "line").is_dir()
    r = cli("run", "line", "--out", "again", "--no-plots", "--stop", 0.05, "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "line.toml" in (tmp_path / "again" / "metrics.json").read_text()
    from ckc_fmu.commands.sweep import find_sweep

    (tmp_path / "rate_vs_gain").mkdir()
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert find_sweep("rate_vs_gain").name == "rate_vs_gain.toml"
    finally:
        os.chdir(cwd)


# ---------------------------------------------------------------------------------------------
# 3. run --fmus DIR; sweeps by name

@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """``ckc-fmu build --out DIR --only`` the line study's three FMUs."""
    folder = tmp_path_factory.mktemp("fmus")
    r = cli("build", "--out", folder, "--only", "CkcPlant", "CartesianPD", "PathGenerator", cwd=folder)
    assert r.returncode == 0, r.stderr
    return folder


def test_run_takes_the_fmus_of_the_folder_given_and_says_so(built, tmp_path):
    import hashlib
    import json

    r = cli("run", "line", "--fmus", built, "--out", tmp_path / "A", "--no-plots", "--stop", 0.5, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for inst, model in (("plant", "CkcPlant"), ("controller", "CartesianPD"), ("path", "PathGenerator")):
        assert f"ckc-fmu run: {inst} = {model} from {built / (model + '.fmu')}" in r.stderr, r.stderr
    ran = json.loads((tmp_path / "A" / "metrics.json").read_text())["components"]
    assert {c: ran[c]["fmu"] for c in ran} == {"path": str(built / "PathGenerator.fmu"),
                                              "controller": str(built / "CartesianPD.fmu"),
                                              "plant": str(built / "CkcPlant.fmu")}
    r = cli("run", "line", "--out", tmp_path / "B", "--no-plots", "--stop", 0.5, cwd=tmp_path)  # built on demand
    assert r.returncode == 0, r.stderr
    a, b = (hashlib.sha256((tmp_path / x / "results.csv").read_bytes()).hexdigest() for x in "AB")
    assert a == b


def test_run_fmus_refuses_a_folder_without_the_fmu_or_with_a_stale_one(built, tmp_path):
    import shutil

    empty = tmp_path / "empty"
    empty.mkdir()
    line = _one_line_2(cli("run", "line", "--fmus", empty, "--out", tmp_path / "X", cwd=tmp_path))
    assert f"--fmus {empty}: no " in line and f"build it with 'ckc-fmu build --out {empty}'" in line, line
    line = _one_line_2(cli("run", "line", "--fmus", empty, "--fmi", "3", "--out", tmp_path / "X", cwd=tmp_path))
    assert "no fmi3/" in line and f"'ckc-fmu build --fmi 3 --out {empty}'" in line, line
    stale = tmp_path / "stale"
    shutil.copytree(built, stale)
    shutil.copyfile(built / "PathGenerator.fmu", stale / "CartesianPD.fmu")  # not the build of CartesianPD
    for p in stale.glob("CartesianPD*"):  # (and no stamp that vouches for it)
        if p.name != "CartesianPD.fmu":
            p.unlink()
    line = _one_line_2(cli("run", "line", "--fmus", stale, "--out", tmp_path / "X", cwd=tmp_path))
    assert f"{stale / 'CartesianPD.fmu'} is not the build of this ckc-fmu's sources" in line, line
    assert not (tmp_path / "X").exists()


def test_a_bundled_sweep_is_found_by_name(tmp_path):
    from ckc_fmu.commands.sweep import find_sweep

    assert find_sweep("rate_vs_gain") == ROOT / "sweeps" / "rate_vs_gain.toml"
    assert find_sweep(str(ROOT / "sweeps" / "payload_noise.toml")) == ROOT / "sweeps" / "payload_noise.toml"
    line = _one_line_2(cli("sweep", "rate_vs_gan", cwd=tmp_path))
    assert "one of the bundled sweeps: payload_noise, rate_vs_gain" in line, line


# ---------------------------------------------------------------------------------------------
# 4. validate finds the FMI 3 builds of a build folder

def test_validate_finds_the_fmi3_builds_that_build_wrote(tmp_path):
    pytest.importorskip("pythonfmu3")
    x = tmp_path / "X"
    r = cli("build", "--fmi", "3", "--out", x, "--only", "PathGenerator", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-1] == f"1 FMU(s) in {(x / 'fmi3').resolve()}", r.stdout  # where they are
    assert [p.name for p in x.rglob("*.fmu")] == ["PathGenerator.fmu"]
    r = cli("validate", x, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines() == ["fmi3/PathGenerator.fmu: ok", "1 FMU(s) valid"], r.stdout


def test_validate_of_an_empty_or_missing_folder_names_the_builds(tmp_path):
    for folder in (tmp_path, tmp_path / "missing"):
        line = _one_line_2(cli("validate", folder, cwd=tmp_path))
        assert f"'ckc-fmu build --out {folder}' (FMI 2.0)" in line, line
        assert f"'ckc-fmu build --fmi 3 --out {folder}' (FMI 3.0, into fmi3/)" in line, line


# ---------------------------------------------------------------------------------------------
# 5. export-crosscheck without pythonfmu3

#: a sitecustomize that makes ``import pythonfmu3`` fail, as when the fmi3 extra is not installed
_NO_PYTHONFMU3 = '''import sys

class _Hide:
    def find_spec(self, name, path=None, target=None):
        if name == "pythonfmu3" or name.startswith("pythonfmu3."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, _Hide())
'''


def test_export_crosscheck_without_pythonfmu3_exports_the_fmi2_builds_with_a_note(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(_NO_PYTHONFMU3)
    env = {**ENV, "PYTHONPATH": os.pathsep.join([str(site), *filter(None, [os.environ.get("PYTHONPATH")])])}
    probe = subprocess.run([sys.executable, "-c", "import pythonfmu3"], capture_output=True, text=True, env=env)
    assert probe.returncode == 1 and "No module named 'pythonfmu3'" in probe.stderr, probe.stderr  # hidden
    out = tmp_path / "vendor"
    r = cli("export-crosscheck", out, "--stop", 0.5, cwd=tmp_path, env=env, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "note: FMI 3.0 left out (FMI 3.0 needs pythonfmu3" in r.stderr, r.stderr
    assert (out / "fmus" / "2.0").is_dir() and not (out / "fmus" / "3.0").exists()
    assert list((out / "fmus" / "2.0").rglob("*.fmu"))
    r = cli("export-crosscheck", tmp_path / "v3", "--fmi", "3", cwd=tmp_path, env=env)  # asked for: refused
    assert r.returncode == 2 and "needs pythonfmu3" in r.stderr and "Traceback" not in r.stderr, r.stderr


# ---------------------------------------------------------------------------------------------
# 7. design --poles -a+bj,... as its help shows it

POLES = "-16.95+61.83j,-16.95-61.83j,-16.95+64.58j,-16.95-64.58j"


def test_design_takes_poles_with_a_leading_minus_as_a_separate_argument(tmp_path):
    import json

    r = cli("design", "--poles", POLES, "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)["design"]
    def order(zs):
        return sorted(zs, key=lambda z: (round(z.real, 6), round(z.imag, 6)))

    want = order(complex(p) for p in POLES.split(","))
    assert order(complex(*p) for p in got["requested"]) == want
    for a, w in zip(order(complex(*p) for p in got["achieved"]), want):  # the placement achieved them
        assert abs(a - w) <= 1e-9 * abs(w), (a, w)
    same = cli("design", f"--poles={POLES}", "--json", cwd=tmp_path)
    assert same.returncode == 0 and json.loads(same.stdout) == json.loads(r.stdout)


def test_negative_values_are_joined_only_to_options_that_take_one():
    from ckc_fmu.cli import build_parser, join_negative_values

    ap = build_parser()
    assert join_negative_values(ap, ["design", "--poles", POLES, "--json"]) == ["design", f"--poles={POLES}", "--json"]
    assert join_negative_values(ap, ["design", "--at", "-.5,0.8"]) == ["design", "--at=-.5,0.8"]
    assert join_negative_values(ap, ["run", "line", "--stop", "-1"]) == ["run", "line", "--stop=-1"]
    # a flag takes no value; after -- nothing is an option; an option's own value is left alone
    for argv in (["design", "--json", "-1"], ["run", "--", "--stop", "-1"], ["run", "--set", "a.b=-1"],
                 ["design", "--poles", "--json"], ["nosuchverb", "--x", "-1"]):
        assert join_negative_values(ap, argv) == argv
    args = ap.parse_args(join_negative_values(ap, ["design", "--poles", POLES]))
    assert args.poles == POLES


def test_a_verbs_own_parser_is_the_whole_parsers_and_imports_no_other_verb():
    import argparse
    import subprocess
    import sys

    from ckc_fmu.cli import build_parser

    def verbs(ap):
        return next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction)).choices

    whole = verbs(build_parser())
    for verb, parser in whole.items():
        own = verbs(build_parser(verb))
        assert list(own) == [verb]  # the module of verb "a-b" is commands/a_b.py and registers "a-b"
        assert own[verb].format_help() == parser.format_help()
    for other in (None, "--help", "rn", "export_ssp"):  # not a verb's exact name: every verb, for the messages
        assert list(verbs(build_parser(other))) == list(whole)
    code = ("import sys; from ckc_fmu.cli import build_parser; build_parser('run'); "
            "print(sorted(m for m in sys.modules if m.startswith('ckc_fmu.commands.')))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert eval(loaded) == ["ckc_fmu.commands.common", "ckc_fmu.commands.run"]


# ---------------------------------------------------------------------------------------------
# --help in plain text

def test_no_verb_help_shows_restructuredtext_markup():
    import argparse

    from ckc_fmu.cli import build_parser

    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    assert "sweep" in sub.choices and len(sub.choices) >= 14
    for verb, parser in sub.choices.items():
        text = parser.format_help()
        for markup in ("``", ":func:", ":class:", ":mod:"):
            assert markup not in text, (verb, markup)


# ---------------------------------------------------------------------------------------------
# design --rates: no figure in the current folder itself, none with --json unless asked

def test_design_rates_draws_under_results_and_not_with_json_unless_asked(tmp_path):
    import json

    r = cli("design", "--rates", "30,100", "--json", cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["sampled"]["plot"] is None
    assert list(tmp_path.rglob("*.png")) == []
    r = cli("design", "--rates", "30,100", cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    png = tmp_path / "results" / "design" / "spectral_radius.png"
    assert list(tmp_path.rglob("*.png")) == [png] and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "  plot: results/design/spectral_radius.png" in r.stdout.splitlines()
    asked = tmp_path / "mine" / "rho.png"
    r = cli("design", "--rates", "30,100", "--json", "--plot", asked, cwd=tmp_path, timeout=300)
    assert r.returncode == 0 and json.loads(r.stdout)["sampled"]["plot"] == str(asked) and asked.is_file(), r.stderr


# ---------------------------------------------------------------------------------------------
# the first run says what it builds (on a terminal)

def _on_a_terminal(args, cwd: Path, env: dict) -> tuple[int, str, str]:
    """Run ``ckc-fmu ARGS`` with stderr on a pseudo-terminal: (status, stdout, what the terminal got)."""
    import pty

    master, slave = pty.openpty()
    try:
        proc = subprocess.Popen([sys.executable, "-m", "ckc_fmu", *map(str, args)], cwd=cwd, env=env,
                                stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL)
        os.close(slave)
        seen = b""
        while True:  # read as it comes (a full terminal buffer would stall the run)
            try:
                chunk = os.read(master, 4096)
            except OSError:  # EIO: every writer closed the terminal
                break
            if not chunk:
                break
            seen += chunk
        out = proc.stdout.read()
        proc.wait(timeout=300)
    finally:
        os.close(master)
    return proc.returncode, out.decode(), seen.decode(errors="replace")


def test_the_first_run_says_which_fmus_it_builds_on_a_terminal_and_later_runs_do_not(tmp_path):
    from ckc_fmu.export.build.folder import BUILD_DIR_VARIABLE

    env = {**ENV, BUILD_DIR_VARIABLE: str(tmp_path / "build")}
    args = ("run", "line", "--out", tmp_path / "X", "--no-plots", "--stop", 0.2)
    status, _out, tty = _on_a_terminal(args, tmp_path, env)
    assert status == 0, tty
    for model in ("CkcPlant", "CartesianPD", "PathGenerator"):
        assert f"ckc-fmu: building {model}.fmu into {tmp_path / 'build'} (once:" in tty, tty
        assert (tmp_path / "build" / f"{model}.fmu").is_file()
    status, _out, tty = _on_a_terminal(args, tmp_path, env)
    assert status == 0 and "building" not in tty, tty
    r = cli(*args[:-1], 0.3, cwd=tmp_path, env={**env, BUILD_DIR_VARIABLE: str(tmp_path / "other")})
    assert r.returncode == 0 and "building" not in r.stderr, r.stderr  # (a pipe: not said, built all the same)
    assert (tmp_path / "other" / "CkcPlant.fmu").is_file()


def test_a_reader_that_leaves_early_gets_no_traceback(tmp_path):
    """``ckc-fmu design | head -1``: the pipe closes while the verb still prints."""
    proc = subprocess.Popen([sys.executable, "-m", "ckc_fmu", "design"], cwd=tmp_path, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = proc.stdout.readline()
    proc.stdout.close()  # as head does after its line
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert first.startswith(b"Configuration l1 = ")
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    assert proc.returncode in (0, 141), (proc.returncode, err)  # 0: it had written everything already


def test_the_help_never_splits_an_example_at_a_minus_sign(tmp_path):
    """design --help shows the --poles example as one word, as it must be typed."""
    r = cli("design", "--help", cwd=tmp_path, env={**ENV, "COLUMNS": "80"})
    assert r.returncode == 0, r.stderr
    example = "-16.95+61.83j,-16.95-61.83j,-16.95+64.58j,-16.95-64.58j"
    assert example in r.stdout.split(), r.stdout
