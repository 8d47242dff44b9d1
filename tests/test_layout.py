import numba
import numpy as np
import pytest

from semiactive.base.layout import block, layout, names, pack, unpack, widths

Demo = layout("Demo", a=1, b=3, c=1)


def test_offsets_and_size():
    assert (Demo.a, Demo.b, Demo.c, Demo.size) == (0, 1, 4, 5)
    assert names(Demo) == ("a", "b", "c")
    assert widths(Demo) == {"a": 1, "b": 3, "c": 1}


def test_pack_unpack_roundtrip():
    arr = pack(Demo, a=1.5, b=[1, 2, 3], c=-2)
    np.testing.assert_array_equal(arr, [1.5, 1, 2, 3, -2])
    d = unpack(Demo, arr)
    assert d["a"] == 1.5 and d["c"] == -2
    np.testing.assert_array_equal(d["b"], [1, 2, 3])
    np.testing.assert_array_equal(block(Demo, arr, "b"), [1, 2, 3])


def test_pack_errors():
    with pytest.raises(KeyError, match="missing"):
        pack(Demo, a=1, b=[1, 2, 3])
    with pytest.raises(KeyError, match="unknown"):
        pack(Demo, a=1, b=[1, 2, 3], c=1, d=2)
    with pytest.raises(ValueError, match="needs 3"):
        pack(Demo, a=1, b=[1, 2], c=1)
    with pytest.raises(ValueError):
        layout("Bad", x=0)
    with pytest.raises(ValueError):
        layout("Bad", size=1)


@numba.njit
def _read(arr):
    return arr[Demo.c] + arr[Demo.b + 2]


def test_layout_is_a_compile_time_constant_in_numba():
    arr = pack(Demo, a=0, b=[0, 0, 10], c=1)
    assert _read(arr) == 11.0
