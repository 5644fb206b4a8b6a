"""The archive helpers the exports share: exact XML numbers, the zip path-traversal check, and
validate-then-replace."""
import math
import os
import struct

import pytest

from ckc_fmu.core.errors import RunError
from ckc_fmu.export.archive import member_path, validated_replace, xml_real, xml_value


@pytest.mark.parametrize("x", [0.1, -2.5e-300, 5e-324, 1.7976931348623157e308, -0.0, 1 / 3, 2400.0])
def test_xml_real_reads_back_bit_for_bit(x):
    assert struct.pack("<d", float(xml_real(x))) == struct.pack("<d", x)


def test_xml_real_spells_nan_and_infinities_as_the_schema_does():
    assert [xml_real(v) for v in (math.nan, math.inf, -math.inf)] == ["NaN", "INF", "-INF"]
    assert xml_real(3) == "3.0"


def test_xml_value_by_fmi_type():
    assert xml_value("Real", 0.35) == "0.35"
    assert [xml_value("Boolean", b) for b in (True, False, 1, 0)] == ["true", "false", "true", "false"]
    assert xml_value("Integer", 3) == "3" and xml_value("Enumeration", 2) == "2"
    assert xml_value("String", "line") == "line"


def test_member_path_refuses_members_outside_the_folder(tmp_path):
    assert member_path(tmp_path, "resources/a.fmu") == tmp_path.resolve() / "resources" / "a.fmu"
    assert member_path(tmp_path, "a/../b.ssv") == tmp_path.resolve() / "b.ssv"
    for evil in ("../x", "a/../../x", "/etc/passwd", ".", ""):
        assert member_path(tmp_path, evil) is None, evil
    (tmp_path / "link").symlink_to(tmp_path.parent)  # a link out of the folder is outside too
    assert member_path(tmp_path, "link/x") is None


def test_validated_replace_replaces_only_a_valid_file(tmp_path):
    out = tmp_path / "a.ssp"
    out.write_text("old")
    with validated_replace(out, lambda p: [], "unused") as partial:
        assert partial.parent == tmp_path and str(os.getpid()) in partial.name
        partial.write_text("new")
    assert out.read_text() == "new"
    with pytest.raises(RunError) as err:
        with validated_replace(out, lambda p: ["bad one", ValueError("bad two")], "a.ssp is not valid") as partial:
            partial.write_text("newer")
    assert str(err.value) == "a.ssp is not valid:\n  bad one\n  bad two"
    with pytest.raises(KeyError):
        with validated_replace(out, lambda p: [], "unused") as partial:
            partial.write_text("half")
            raise KeyError("writing failed")
    assert out.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["a.ssp"]
