"""Named layouts of packed float64/int64 vectors read by compiled kernels.

A layout is a module-level namedtuple of integer offsets plus ``size``; numba treats it as a
compile-time constant tuple, so ``fp[PidFp.kp]`` compiles to the same machine code as
``fp[0]`` and the on-disk cache keeps working (measured with numba 0.68).  Packing, reading
and the consistency tests all follow from the one definition, so no kernel hand-counts
offsets::

    PidFp = layout("PidFp", kp=1, ki=1, kd=1, tf=1)          # offsets 0..3, size 4
    fp = pack(PidFp, kp=1.0, ki=2.0, kd=3.0, tf=0.01)        # missing/unknown names raise
    fp[PidFp.kd]                                              # inside a kernel
    unpack(PidFp, fp)                                         # {"kp": 1.0, ...}

A field of width > 1 is a block: its offset is the first element, ``widths(L)[name]`` its
width, and ``block(L, arr, name)`` the slice.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any

import numpy as np

_WIDTHS: dict[str, dict[str, int]] = {}


def layout(name: str, **fields: int) -> Any:
    """Build a layout: a namedtuple of cumulative offsets with a trailing ``size`` field.

    Parameters
    ----------
    name : str
        Type name (used in error messages).
    **fields : int
        Field names and widths [elements], in packing order; each width >= 1.

    Returns
    -------
    namedtuple instance
        ``L.<field>`` is the offset of that field, ``L.size`` the total length.
    """
    if "size" in fields:
        raise ValueError(f"layout {name}: 'size' is reserved")
    offsets = {}
    pos = 0
    for f, w in fields.items():
        if int(w) != w or w < 1:
            raise ValueError(f"layout {name}: field {f!r} width must be an integer >= 1, got {w!r}")
        offsets[f] = pos
        pos += int(w)
    cls = namedtuple(name, [*offsets, "size"])  # noqa: PYI024 (a namedtuple numba can read)
    inst = cls(*offsets.values(), pos)
    _WIDTHS[_key(inst)] = {f: int(w) for f, w in fields.items()}
    return inst


def _key(lay: Any) -> str:
    return f"{type(lay).__name__}:{tuple(lay)}"


def widths(lay: Any) -> dict[str, int]:
    """Field widths of a layout, in packing order."""
    return dict(_WIDTHS[_key(lay)])


def names(lay: Any) -> tuple[str, ...]:
    """Field names of a layout, in packing order (``size`` excluded)."""
    return tuple(widths(lay))


def pack(lay: Any, dtype: Any = np.float64, **values: Any) -> np.ndarray:
    """Pack named values into a new vector of ``lay.size`` elements.

    Raises
    ------
    KeyError
        A field of the layout is missing, or a name is not a field of the layout.
    ValueError
        A block value has the wrong length.
    """
    w = _WIDTHS[_key(lay)]
    if values.keys() != w.keys():
        unknown = set(values) - set(w)
        missing = set(w) - set(values)
        raise KeyError(
            f"layout {type(lay).__name__}: unknown {sorted(unknown)}, missing {sorted(missing)}"
        )
    out = np.zeros(lay.size, dtype=dtype)
    for f, width in w.items():
        off = getattr(lay, f)
        v = values[f]
        if width == 1 and isinstance(v, int | float):  # the common scalar field: no array
            out[off] = v
            continue
        val = np.asarray(v, dtype=dtype).reshape(-1)
        if val.size != width:
            raise ValueError(
                f"layout {type(lay).__name__}: field {f!r} needs {width} values, got {val.size}"
            )
        out[off : off + width] = val
    return out


def block(lay: Any, arr: np.ndarray, name: str) -> np.ndarray:
    """View of field ``name`` of ``arr`` (length = its width)."""
    off = getattr(lay, name)
    return arr[off : off + widths(lay)[name]]


def unpack(lay: Any, arr: np.ndarray) -> dict[str, Any]:
    """Named values of a packed vector: scalars for width-1 fields, arrays for blocks."""
    if len(arr) < lay.size:
        raise ValueError(f"layout {type(lay).__name__}: vector of {len(arr)} < size {lay.size}")
    out: dict[str, Any] = {}
    for f, width in widths(lay).items():
        v = block(lay, arr, f)
        out[f] = v[0].item() if width == 1 else v.copy()
    return out
