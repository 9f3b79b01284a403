"""Numba kernel of the schemes' load maps: the distinct nodes a load map and the hammers
reach, into a preallocated buffer (a load map set inside ``process()`` allocates nothing)."""
from __future__ import annotations

from .._numba import helper, kernel


@kernel
def distinct_nodes(load_node, ham_node, mark, out):
    """The distinct entries of ``load_node`` (m,) and ``ham_node`` (h, 2), ascending, into
    ``out`` (≥ nodes, int64); returns their count. ``mark`` (nodes,) bool scratch."""
    mark[:] = False
    _mark(load_node, ham_node, mark)
    n = 0
    for j in range(mark.shape[0]):
        if mark[j]:
            out[n] = j
            n += 1
    return n


@helper
def _mark(load_node, ham_node, mark):
    """``mark[j] = True`` for every node of ``load_node`` (m,) and ``ham_node`` (h, 2)."""
    for i in range(load_node.shape[0]):
        mark[load_node[i]] = True
    for i in range(ham_node.shape[0]):
        for k in range(ham_node.shape[1]):
            mark[ham_node[i, k]] = True


@kernel
def nodes_in_range(load_node, n_nodes):
    """Every entry of ``load_node`` in ``[0, n_nodes)``."""
    for i in range(load_node.shape[0]):
        if load_node[i] < 0 or load_node[i] >= n_nodes:
            return False
    return True


@kernel
def out_of_plane_share(vec, weights, out_cols):
    """``max |w·v| over the columns out_cols / max |w·v|`` over the rows of ``vec``
    (m, 6), ``weights`` (6,); 0 for ``vec = 0`` (the planar scheme's test of a load map, a
    velocity and a state)."""
    top = 0.0
    out = 0.0
    for i in range(vec.shape[0]):
        for k in range(6):
            a = abs(vec[i, k] * weights[k])
            top = max(top, a)
        for k in out_cols:
            out = max(out, abs(vec[i, k] * weights[k]))
    return out / top if top > 0 else 0.0


@kernel
def tracked_union(record_nodes, load_node, ham_node, old, mark, was, out, added):
    """Node 0, ``record_nodes``, ``load_node`` and ``ham_node`` (h, 2), distinct and
    ascending, into ``out`` (≥ nodes, int64); those not in ``old`` into ``added``;
    returns ``(count, added count)`` (``np.unique`` and ``np.setdiff1d`` into buffers:
    the intrinsic scheme's tracked nodes, set inside ``process()``). ``mark``, ``was``
    (nodes,) bool scratch; ``old`` may be a view of ``out`` (read first)."""
    was[:] = False
    for i in range(old.shape[0]):
        was[old[i]] = True
    mark[:] = False
    mark[0] = True
    for i in range(record_nodes.shape[0]):
        mark[record_nodes[i]] = True
    _mark(load_node, ham_node, mark)
    n = 0
    na = 0
    for j in range(mark.shape[0]):
        if mark[j]:
            out[n] = j
            n += 1
            if not was[j]:
                added[na] = j
                na += 1
    return n, na
