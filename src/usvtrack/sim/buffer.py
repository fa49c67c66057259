"""Many arrays in one buffer: the argument of the generated one-call wrappers.

A compiled function called from Python unboxes every array argument (about 0.3 µs each; the
batch stepper takes some 55). The real-time controller and the vector environment therefore keep
all their arrays as views of one buffer per dtype, and call a small generated wrapper
(:func:`view_sources` writes its first lines) that rebuilds the views inside compiled code, where
a view costs nothing.

The layout ``lay`` holds, for each array in order, its start in the buffer and then its shape.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np


def pack(arrays: Sequence[np.ndarray], dtype=np.float64) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """One buffer holding copies of ``arrays`` (any shapes), its layout ``lay`` and the views of
    the buffer that replace the arrays, in the same order (C-contiguous, writable)."""
    sizes = [int(np.prod(a.shape)) for a in arrays]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    buf = np.zeros(int(starts[-1]), dtype=dtype)
    lay: list[int] = []
    views = []
    for a, start, size in zip(arrays, starts, sizes):
        lay += [int(start), *a.shape]
        v = buf[start:start + size].reshape(a.shape)
        v[...] = a
        views.append(v)
    return buf, np.array(lay, dtype=np.int64), views


def view_sources(buf: str, lay: str, ndims: Sequence[int]) -> list[str]:
    """The expressions (source text for the compiled wrapper) of the views of arrays with
    dimensions ``ndims``, packed in that order into ``buf`` with layout ``lay``."""
    out = []
    o = 0
    for ndim in ndims:
        start = f"{lay}[{o}]"
        dims = [f"{lay}[{o + 1 + d}]" for d in range(ndim)]
        flat = f"{buf}[{start}:{start} + {' * '.join(dims)}]"
        out.append(flat if ndim == 1 else f"{flat}.reshape(({', '.join(dims)}))")
        o += 1 + ndim
    return out
