"""``ckc-fmu linearize`` through a subprocess, as a user runs it."""
import json

import pytest


def test_linearize_json_at_home(cli):
    r = cli("linearize", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["at"] == [0.838, 0.859]
    assert out["A"][2][0] == pytest.approx(-45.66, rel=5e-3)
    assert out["B"][3][1] == pytest.approx(1 / 0.59, rel=1e-12)
    assert out["C"] == [[1, 0, 0, 0], [0, 1, 0, 0]]


def test_linearize_table_at_a_given_configuration(cli):
    r = cli("linearize", "--at", "0.9,0.88")
    assert r.returncode == 0, r.stderr
    assert "l1 = 0.9000 m" in r.stdout and "A = [" in r.stdout and "B = [" in r.stdout


@pytest.mark.parametrize("at, message", [
    ("0.2,0.3", "unreachable"),
    ("0.30017,0.43711", "near-singular"),       # gripper 1 cm below the platform line: q -> 0
    ("abc,0.8", "expected L1,L2"),
    ("0.8", "expected 2 numbers"),
    ("0.5,1.2", "outside the actuator stroke"),
    ("nan,0.8", "finite"),
])
def test_linearize_bad_input_exits_2_without_traceback(cli, at, message):
    r = cli("linearize", "--at", at)
    assert r.returncode == 2
    assert message in r.stderr
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_python_m_and_help(cli):
    r = cli("--help")
    assert r.returncode == 0 and "linearize" in r.stdout
