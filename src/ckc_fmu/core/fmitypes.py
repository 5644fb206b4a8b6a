"""The FMI type vocabulary: the interface tables' four types and each FMI version's names for them.

The tables (:mod:`.interfaces`) speak FMI 2.0's type names (Real, Integer, Boolean, String);
an FMI 3.0 build writes each as one FMI 3.0 element, and an FMI 3.0 model description read
by the master is described back in the tables' terms. Standard library only and vendored into
every FMU (the glues import it), so the build, the scenario checks, the container export, the
slaves and the glues share this one table.
"""
from __future__ import annotations

#: the types of the interface tables (FMI 2.0's names)
TABLE_TYPES = ("Real", "Integer", "Boolean", "String")

#: the FMI 3.0 element an FMI 3.0 build writes for each table type
FMI3_ELEMENT = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}

#: the table type of every FMI 3.0 variable type a co-simulation FMU may declare (the float
#: types as Real, every integer type as Integer; Enumeration kept as such)
TABLE_TYPE_OF_FMI3 = {
    "Float64": "Real", "Float32": "Real",
    "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer", "UInt16": "Integer",
    "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer",
    "Boolean": "Boolean", "String": "String", "Enumeration": "Enumeration",
}


def table_type(fmi_type: str) -> str:
    """The table's name of a model description's variable type of either FMI version (FMI 2.0
    types are the table's own; an unknown name is returned unchanged for the caller to refuse)."""
    return TABLE_TYPE_OF_FMI3.get(fmi_type, fmi_type)


def fmi3_element(table: str) -> str:
    """The FMI 3.0 element written for a table type (KeyError for a type the tables do not have)."""
    return FMI3_ELEMENT[table]


def major(fmi_version: str) -> int:
    """The FMI major version of a model description's ``fmiVersion`` ("2.0" -> 2, "3.0" -> 3);
    ValueError for a text that does not start with a version number."""
    head = str(fmi_version).split(".", 1)[0].strip()
    if not head.isdigit():
        raise ValueError(f"fmiVersion {fmi_version!r} is not an FMI version")
    return int(head)


#: the names of the status values, in their order (fmi2Status and fmi3Status share 0..4:
#: OK, Warning, Discard, Error, Fatal; Pending is FMI 2.0's only)
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")

#: the log levels a scenario (``experiment.log_level``) or ``ckc-fmu run --log-level`` names, in
#: status order: messages whose status is at or above the level are shown
LOG_LEVELS = ("ok", "warning", "discard", "error", "fatal")
#: log level name -> the lowest status shown
LEVELS = {name: status for status, name in enumerate(LOG_LEVELS)}

#: the setter and C element type (a :mod:`ctypes` name) of the start value of each type the
#: master sets, per FMI version: FMI 2.0 by the tables' type names (Enumeration values are
#: fmi2Integer), FMI 3.0 by its own variable types (Enumeration values are fmi3Int64)
SETTERS = {
    "2": {"Real": ("fmi2SetReal", "c_double"), "Integer": ("fmi2SetInteger", "c_int"),
          "Enumeration": ("fmi2SetInteger", "c_int"), "Boolean": ("fmi2SetBoolean", "c_int"),
          "String": ("fmi2SetString", "c_char_p")},
    "3": {"Float64": ("fmi3SetFloat64", "c_double"), "Float32": ("fmi3SetFloat32", "c_float"),
          "Int8": ("fmi3SetInt8", "c_int8"), "UInt8": ("fmi3SetUInt8", "c_uint8"),
          "Int16": ("fmi3SetInt16", "c_int16"), "UInt16": ("fmi3SetUInt16", "c_uint16"),
          "Int32": ("fmi3SetInt32", "c_int32"), "UInt32": ("fmi3SetUInt32", "c_uint32"),
          "Int64": ("fmi3SetInt64", "c_int64"), "UInt64": ("fmi3SetUInt64", "c_uint64"),
          "Enumeration": ("fmi3SetInt64", "c_int64"), "Boolean": ("fmi3SetBoolean", "c_bool"),
          "String": ("fmi3SetString", "c_char_p")},
}
