"""`ckc-fmu scenarios`: the bundled scenarios listed (name, description) and copied to edit."""
import tomllib

from conftest import ROOT

SCENARIOS = ROOT / "scenarios"


def test_lists_every_bundled_scenario_with_its_description(cli):
    r = cli("scenarios")
    assert r.returncode == 0, r.stderr
    rows = {line.split()[0]: line.split(None, 1)[1] for line in r.stdout.splitlines()[:-1]}
    want = {p.stem: tomllib.loads(p.read_text())["description"] for p in SCENARIOS.glob("*.toml")}
    assert rows == want and "line" in rows


def test_copy_refuses_to_overwrite_unless_forced(cli, tmp_path):
    dest = tmp_path / "new" / "folder"
    r = cli("scenarios", "--copy", str(dest))
    assert r.returncode == 0, r.stderr
    want = [*SCENARIOS.glob("*.toml"), SCENARIOS / "README.md"]  # the format beside the files
    assert {p.name: p.read_bytes() for p in dest.iterdir()} == {p.name: p.read_bytes() for p in want}
    assert "and their format, README.md," in r.stdout
    (dest / "line.toml").write_text("# my edit\n")
    r = cli("scenarios", "--copy", str(dest))
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "line.toml" in r.stderr and "--force" in r.stderr
    assert (dest / "line.toml").read_text() == "# my edit\n"
    r = cli("scenarios", "--copy", str(dest), "--force")
    assert r.returncode == 0, r.stderr
    assert (dest / "line.toml").read_bytes() == (SCENARIOS / "line.toml").read_bytes()


def test_copy_into_a_bad_folder_is_bad_input(cli, tmp_path):
    (tmp_path / "file").write_text("x")
    (tmp_path / "d" / "line.toml").mkdir(parents=True)
    for dest, says in ((tmp_path / "file", "cannot create the output folder"),
                       (tmp_path / "file" / "sub", "cannot create the output folder"),
                       (tmp_path / "d", "line.toml there are folders")):
        r = cli("scenarios", "--copy", str(dest), "--force")
        assert r.returncode == 2, (dest, r.stderr)
        assert r.stderr.startswith(f"ckc-fmu scenarios: error: --copy {dest}") and says in r.stderr
        assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert [p.name for p in (tmp_path / "d").iterdir()] == ["line.toml"]  # nothing copied
