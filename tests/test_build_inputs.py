"""The inputs of an FMU build: a change of any of them rebuilds exactly the FMUs made from it,
whatever source tree the build folder was last checked from.

The expected FMUs come from the built archives themselves (which FMU carries the file, or, for
the builders' own code, which version's build runs it: ``source_trees.BUILDERS``), never from
the list of inputs under test. The sources edited are copies (``source_trees.copy_tree``).
"""
import dataclasses
import shutil
import sys
from pathlib import Path

import pytest

from ckc_fmu.core import interfaces
from ckc_fmu.export import nativehost
from ckc_fmu.export.build import inputs, stamp, staging, v2, v3, versions
from source_trees import archives, copy_tree, made_from, stale_while_edited

pytest.importorskip("pythonfmu3")


@pytest.fixture(scope="module")
def fmu_copies(built_fmus, built_fmus3):
    """The session's FMI 2 and FMI 3 builds, and their archives' members (label -> {member: bytes})."""
    return built_fmus, built_fmus3, archives(built_fmus, built_fmus3)


def _build_folder(dest: Path, fmus2: dict, fmus3: dict | None = None) -> Path:
    """A build folder holding copies of the given builds (and no stamps)."""
    dest.mkdir(parents=True)
    for path in fmus2.values():
        shutil.copy(path, dest)
    if fmus3:
        (dest / v3.SUBDIR).mkdir()
        for path in fmus3.values():
            shutil.copy(path, dest / v3.SUBDIR)
    return dest


def _check_edits(tree: Path, build: Path, files: list[Path], contents: dict) -> None:
    result = stale_while_edited(tree, build, files)
    assert result["before"] == [], "the copied tree's FMUs must start up to date"
    wrong = {f.relative_to(tree).as_posix(): {"rebuilt": result[str(f)], "made from it": made_from(tree, f, contents)}
             for f in files if result[str(f)] != made_from(tree, f, contents)}
    assert not wrong, wrong


def test_the_glue_the_shim_loader_and_a_core_module_rebuild_the_fmus_made_from_them(fmu_copies, tmp_path):
    """The inputs the stamp once missed (the shared glue, the shims' loader) and a few more:
    each rebuilds the FMUs that carry it or whose build runs it, and no other."""
    fmus2, fmus3, contents = fmu_copies
    tree = copy_tree(tmp_path / "tree", libraries=True)
    files = [tree / p for p in ("fmus/fmu_table.py", "src/ckc_fmu/export/native/python_shim_loader.h",
                                "src/ckc_fmu/core/paths/trajectory.py", "fmus/fmu_glue3.py", "fmus/ckc_plant.py",
                                "src/ckc_fmu/export/ssp/write.py", "lib/pythonfmu/_version.py")]
    expected = {f: made_from(tree, f, contents) for f in files}
    # the independent reading agrees with what the archives plainly show
    assert expected[files[0]] == sorted(contents) and expected[files[1]] == sorted(contents)
    assert "2/PathGenerator" in expected[files[2]] and "2/CartesianPD" not in expected[files[2]]
    assert expected[files[3]] == sorted(k for k in contents if k.startswith("3/"))
    assert expected[files[5]] == []
    _check_edits(tree, _build_folder(tmp_path / "build", fmus2, fmus3), files, contents)


@pytest.mark.slow
def test_every_input_rebuilds_exactly_the_fmus_made_from_it(fmu_copies, tmp_path):
    """Every file of the package, the adapters and the two FMU libraries in turn."""
    fmus2, fmus3, contents = fmu_copies
    tree = copy_tree(tmp_path / "tree", libraries=True)
    files = sorted(f for top in ("src", "fmus", "lib/pythonfmu", "lib/pythonfmu3") for f in (tree / top).rglob("*")
                   if f.is_file())
    assert len(files) > 100
    _check_edits(tree, _build_folder(tmp_path / "build", fmus2, fmus3), files, contents)


@pytest.mark.slow
def test_two_source_trees_sharing_a_build_folder(fmu_copies, tmp_path):
    """A clone and a worktree with one CKC_FMU_BUILD_DIR: a stamp of one tree never answers for
    the other, so an edit in either is seen; and each tree's check is exact afterwards."""
    fmus2, _fmus3, contents = fmu_copies
    a, b = copy_tree(tmp_path / "a"), copy_tree(tmp_path / "b")
    build = _build_folder(tmp_path / "build", fmus2)
    edited = b / "src" / "ckc_fmu" / "core" / "paths" / "trajectory.py"
    users = [label for label in made_from(b, edited, contents) if label.startswith("2/")]
    assert "2/PathGenerator" in users and len(users) < len(fmus2)
    assert stale_while_edited(a, build)["before"] == []  # stamped from tree a
    edited.write_text(edited.read_text() + "\n# an edit in tree b\n")
    assert stale_while_edited(b, build)["before"] == users  # a's stamps do not answer for b
    assert stale_while_edited(a, build)["before"] == []  # a's sources are still those built
    # b rebuilds what its edit touched; then a's check sees FMUs that are not its build
    assert stale_while_edited(b, build, build_first=[u.split("/")[1] for u in users])["before"] == []
    assert stale_while_edited(a, build)["before"] == users


def test_values_that_are_not_files_rebuild_every_fmu_of_their_version(built_fmus, built_fmus3, tmp_path,
                                                                       monkeypatch):
    """The table, the ckc-fmu version, the compiler and the interpreter the shim loads."""
    build = _build_folder(tmp_path / "build", built_fmus, built_fmus3)

    def stale() -> set[str]:
        return {f"{b.fmi}/{n}" for b in (v2.BUILDER, v3.BUILDER) for n, t in b.tables().items()
                if not b.is_up_to_date(t, b.folder(build) / f"{n}.fmu")}

    if nativehost.find_compiler() is None:
        pytest.skip("no C compiler: the FMUs carry no shim")
    every = {f"2/{n}" for n in interfaces.REGISTRY} | {f"3/{n}" for n in v3.interfaces()}
    assert stale() == set()
    with monkeypatch.context() as m:
        m.setattr(inputs, "__version__", "9.9.9")
        assert stale() == every
    with monkeypatch.context() as m:  # another table
        changed = dataclasses.replace(interfaces.PATH_GENERATOR, version="9.9.9")
        m.setitem(interfaces.REGISTRY, "PathGenerator", changed)
        assert stale() == {"2/PathGenerator", "3/PathGenerator"}
    with monkeypatch.context() as m:
        m.setenv("CC", f"{nativehost.find_compiler()} -O3")  # another compiler command
        assert stale() == every
    with monkeypatch.context() as m:  # the same interpreter under another name is another executable
        before = nativehost.shim_inputs()[1]["interpreter"]
        other = tmp_path / "bin" / "python3.11"
        other.parent.mkdir()
        other.symlink_to(sys.executable)
        m.setattr(sys, "executable", str(other))
        assert nativehost.shim_inputs()[1]["interpreter"] != before
        assert stale() == every
    assert stale() == set()


@pytest.mark.parametrize("fmi, model", [(2, "CkcPlant"), (3, "CkcPlant"), (3, "CkcPlantME")])
def test_every_version_is_stamped_and_checked_by_stats(fmi, model, built_fmus, built_fmus3, tmp_path, monkeypatch):
    """Each builder of the table checks its builds the same way: by the hash once, then from its
    stamp (no hashing) until an input (here its own glue) changes."""
    b = versions.BUILDERS[fmi]
    tree = copy_tree(tmp_path / "tree")
    monkeypatch.setattr(staging, "PACKAGE_DIR", tree / "src" / "ckc_fmu")
    monkeypatch.setattr(staging, "FMU_SOURCES", tree / "fmus")
    monkeypatch.setattr(stamp, "RACY_NS", 0)
    folder = b.folder(tmp_path / "build")
    folder.mkdir(parents=True)
    shutil.copy({2: built_fmus, 3: built_fmus3}[fmi][model], folder)
    table = b.tables()[model]
    target = folder / f"{model}.fmu"
    hashed = []
    real = stamp.digest
    monkeypatch.setattr(stamp, "digest", lambda inputs: hashed.append(1) or real(inputs))
    assert b.build_one(table, tmp_path / "build") == (target, False) and len(hashed) == 1
    assert (folder / f".{model}.fmu.stamp.json").is_file()
    assert b.build_one(table, tmp_path / "build") == (target, False) and len(hashed) == 1  # stats only
    glue = tree / "fmus" / b.glue
    glue.write_text(glue.read_text() + "\n")
    assert not b.is_up_to_date(table, target) and len(hashed) == 2


def test_a_build_folder_that_takes_no_stamp_still_answers_exactly(built_fmus, tmp_path, monkeypatch):
    """The stamp only saves time: when it cannot be written the check still answers (by the hash)."""
    shutil.copy(built_fmus["PathGenerator"], tmp_path)
    target = tmp_path / "PathGenerator.fmu"

    def read_only(*args, **kwargs):
        raise PermissionError("read-only file system")

    monkeypatch.setattr(stamp.os, "replace", read_only)
    assert v2.BUILDER.is_up_to_date(interfaces.PATH_GENERATOR, target)
    assert v2.BUILDER.build_one(interfaces.PATH_GENERATOR, tmp_path) == (target, False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["PathGenerator.fmu"]  # no stamp, no leftovers
