"""The ctypes mirrors (codegen/run_structs.py) against the one declaration of the structs (codegen/auv_run.h)."""

import ctypes
import re

import numpy as np
import pytest
from auvdepth.codegen import library, run_structs
from auvdepth.codegen.sources import RUN_HEADER, package_source

#: C scalar types and the ctypes type each must be mirrored by.
_SCALARS = {"double": ctypes.c_double, "int64_t": ctypes.c_int64, "int32_t": ctypes.c_int32}


def header_structs(text: str) -> dict:
    """``{struct name: [(field, kind)]}`` of every ``typedef struct {...} name;`` in ``text``.

    ``kind`` is ``"pointer"`` for any pointer declarator, else the C type's name (a scalar or a struct).
    """
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    out = {}
    for body, name in re.findall(r"typedef struct \{(.*?)\}\s*(\w+);", text, flags=re.S):
        fields = []
        for decl in filter(None, (d.strip() for d in body.split(";"))):
            m = re.fullmatch(r"(?:const\s+)?(\w+)\s+(.*)", decl, flags=re.S)
            ctype, rest = m.groups()
            for item in rest.split(","):
                item = item.strip()
                name_ = re.sub(r"[*\s]|const", "", item)
                fields.append((name_, "pointer" if "*" in item else ctype))
        out[name] = fields
    return out


def _kind(ctype) -> str:
    if ctype is ctypes.c_void_p or issubclass(ctype, ctypes._Pointer):
        return "pointer"
    for name, scalar in _SCALARS.items():
        if ctype is scalar:
            return name
    return next(n for n, cls in run_structs.STRUCTS.items() if cls is ctype)


def test_the_parser_reads_declarators_as_written():
    """The parser itself, on a declaration with every form the header uses."""
    got = header_structs("typedef struct {\n const double *const *in; /* a, b */ double t0;\n"
                         " double *a, *b; int64_t n; some_struct s; } demo;")
    assert got == {"demo": [("in", "pointer"), ("t0", "double"), ("a", "pointer"), ("b", "pointer"),
                            ("n", "int64_t"), ("s", "some_struct")]}


def test_every_header_struct_has_its_mirror_field_by_field():
    declared = header_structs(package_source(RUN_HEADER))
    assert set(declared) == set(run_structs.STRUCTS)
    for name, cls in run_structs.STRUCTS.items():
        mirrored = [(f, _kind(t)) for f, t in cls._fields_]
        assert mirrored == declared[name], name


def test_a_changed_mirror_is_caught():
    """A field renamed or retyped in the mirror no longer equals the declaration."""
    declared = header_structs(package_source(RUN_HEADER))["auv_outcome"]
    swapped = [(f, _kind(t)) for f, t in [("n_done", ctypes.c_int64), ("n_written", ctypes.c_int64),
                                           ("fail_code", ctypes.c_int32), ("fail_time", ctypes.c_double)]]
    retyped = [(f, _kind(t)) for f, t in [("n_written", ctypes.c_int64), ("n_done", ctypes.c_int64),
                                           ("fail_code", ctypes.c_int64), ("fail_time", ctypes.c_double)]]
    assert swapped != declared and retyped != declared


@pytest.mark.compiles
def test_sizes_agree_with_the_compiler(vehicle):
    """sizeof of each struct in the compiled driver equals ctypes.sizeof of its mirror (padding included)."""
    step = library.compiled_step(vehicle, "backstepping-ndo")
    out = np.zeros(len(run_structs.STRUCTS), dtype=np.int64)
    assert step._lib.struct_sizes(out.ctypes.data) == len(run_structs.STRUCTS)
    order = ("auv_grid", "auv_run_out", "auv_outcome", "auv_job", "auv_batch_out", "auv_batch_args")
    assert out.tolist() == [ctypes.sizeof(run_structs.STRUCTS[n]) for n in order]
