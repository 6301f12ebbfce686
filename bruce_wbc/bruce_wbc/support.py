"""The support polygon of the contact points, in the ground plane (no rclpy, numpy in and out).

Used by the stopping logic: a robot that stops walking can stand only if its DCM lies inside the support
polygon (the CoP cannot leave it, and the LIPM's DCM diverges from the CoP); the further inside, the more
CoP is left to stop the CoM.
"""

from __future__ import annotations

import numpy as np


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull of 2-D points (monotone chain), collinear points dropped."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=float)[:, :2]})
    if len(pts) < 3:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _closest_on_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    den = float(ab @ ab)
    s = 0.0 if den == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / den))
    return a + s * ab


def signed_distance(point, hull: np.ndarray) -> float:
    """Distance from ``point`` (x, y) to the hull's boundary: positive inside, negative outside. A hull of
    fewer than 3 points (one foot's line, a point) has no inside: the distance is negative (or 0 on it)."""
    p = np.asarray(point, dtype=float)[:2]
    h = np.asarray(hull, dtype=float)
    if len(h) == 0:
        return -np.inf
    if len(h) == 1:
        return -float(np.linalg.norm(p - h[0]))
    edges = [(h[i], h[(i + 1) % len(h)]) for i in range(len(h) if len(h) > 2 else 1)]
    d = min(float(np.linalg.norm(p - _closest_on_segment(p, a, b))) for a, b in edges)
    if len(h) < 3:
        return -d
    inside = all((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0 for a, b in edges)
    return d if inside else -d


def inset_point(point, hull: np.ndarray, margin: float) -> np.ndarray:
    """``point`` if it lies at least ``margin`` inside the hull; else the point of the hull shrunk by ``margin``
    nearest to it (the hull's centroid if the hull is too small for the margin)."""
    p = np.asarray(point, dtype=float)[:2]
    h = np.asarray(hull, dtype=float)
    if len(h) < 3 or signed_distance(p, h) >= margin:
        return p.copy() if len(h) >= 3 else (h.mean(axis=0) if len(h) else p.copy())
    # the shrunk hull: every edge moved inwards by margin, the vertices where neighbouring moved edges meet
    n = len(h)
    normals = []
    for i in range(n):
        e = h[(i + 1) % n] - h[i]
        normals.append(np.array([-e[1], e[0]]) / np.linalg.norm(e))  # inward for a counter-clockwise hull
    shrunk = []
    for i in range(n):
        a0, n0 = h[i - 1] + margin * normals[i - 1], normals[i - 1]
        a1, n1 = h[i] + margin * normals[i], normals[i]
        # the moved lines n0 . x = n0 . a0 and n1 . x = n1 . a1 meet at the shrunk vertex
        m = np.array([n0, n1])
        if abs(np.linalg.det(m)) < 1e-12:
            shrunk.append(a1)
        else:
            shrunk.append(np.linalg.solve(m, np.array([n0 @ a0, n1 @ a1])))
    s = np.array(shrunk)
    c = h.mean(axis=0)
    if any((s[(i + 1) % n] - s[i]) @ (h[(i + 1) % n] - h[i]) <= 0.0 for i in range(n)):
        return c  # the margin consumes the polygon: its middle is the best there is
    if signed_distance(p, s) >= 0.0:
        return p.copy()
    cands = [_closest_on_segment(p, s[i], s[(i + 1) % n]) for i in range(n)]
    return min(cands, key=lambda q: float(np.linalg.norm(p - q)))
