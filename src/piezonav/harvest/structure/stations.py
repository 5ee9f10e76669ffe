"""Node stations along one arm: the one rule by which the arm's mesh and each frame arm place their nodes.

A uniform mesh of the span plus a node at each required station (patch edges, strain-footprint ends), so that
each element is wholly bare or wholly covered. A station within :data:`SNAP_RTOL` · L of an existing node moves
that node onto it rather than adding a sliver element (a sliver of 1e-7 m would make K ill-conditioned);
the clamp (x = 0) and the tip (x = L) never move, so the span stays exactly L.
"""

from __future__ import annotations

import numpy as np

#: Snap distance as a fraction of the span: 1e-6·L is 0.25 µm on the paper's arm, far below any patch tolerance.
SNAP_RTOL = 1e-6


def node_stations(length_m: float, n_elements: int, stations_m=()) -> np.ndarray:
    """Increasing node positions [m] from 0 to ``length_m``: ``n_elements`` equal elements, then a node at each
    of ``stations_m`` (in order; a station within :data:`SNAP_RTOL` · L of a node moves it there, except the
    end nodes)."""
    nodes = np.linspace(0.0, length_m, n_elements + 1)
    tol = SNAP_RTOL * length_m
    for x in stations_m:
        i = int(np.argmin(np.abs(nodes - x)))
        if abs(nodes[i] - x) > tol:
            nodes = np.sort(np.append(nodes, x))
        elif 0 < i < len(nodes) - 1:
            nodes[i] = x
    return nodes
