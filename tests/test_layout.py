"""Named fields of flat vectors (auvdepth.layout): read by name, packed by name, offsets declared once."""

import casadi as ca
import numpy as np
import pytest
from auvdepth.codegen.env_library import SENV, SENV_FIELDS
from auvdepth.control.environment_loop import EOPT_NAMES, EOPTS
from auvdepth.errors import InputError
from auvdepth.layout import Layout


def test_view_reads_entries_and_slices_by_name():
    lay = Layout("demo", ("a", ("b", 3), "c"))
    vec = np.arange(5.0)
    v = lay.view(vec)
    assert lay.size == 5 and lay.offset == {"a": 0, "b": 1, "c": 4}
    assert v.a == 0.0 and v["c"] == 4.0 and v.b.tolist() == [1.0, 2.0, 3.0]
    sym = ca.SX.sym("s", 5)
    assert ca.is_equal(lay.view(sym).c, sym[4])              # the same symbol as indexing by hand


def test_pack_is_the_inverse_of_view_and_refuses_what_does_not_fit():
    lay = Layout("demo", ("a", ("b", 3), "c"))
    vec = lay.pack({"a": 1, "b": [2, 3, 4], "c": 5})
    assert vec.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]
    with pytest.raises(InputError, match="no value for c"):
        lay.pack({"a": 1, "b": [2, 3, 4]})
    with pytest.raises(InputError, match=r"demo.b needs 3 value\(s\), got 2"):
        lay.pack({"a": 1, "b": [2, 3], "c": 5})
    with pytest.raises(AttributeError, match="demo has no field 'd'"):
        _ = lay.view(vec).d


def test_the_environment_vectors_are_declared_once():
    assert EOPTS.names == EOPT_NAMES and EOPTS.size == len(EOPT_NAMES)
    assert SENV.fields == SENV_FIELDS and SENV.size == sum(n for _, n in SENV_FIELDS)
    offsets = [SENV.offset[f] for f, _ in SENV_FIELDS]
    assert offsets == sorted(offsets) and offsets[0] == 0
