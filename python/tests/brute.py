"""Brute-force float64 oracles in numpy for the point and all-hits queries: every triangle
tested, no tree."""

import numpy as np


def closest_point(v, f, points):
    """Ericson's closest point on every triangle, per point: (point, distance, prim), ties to
    the lower index."""
    tri = np.asarray(v, np.float64)[f]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac = b - a, c - a
    out_p, out_d, out_i = [], [], []
    for p in np.asarray(points, np.float64):
        ap, bp, cp = p - a, p - b, p - c
        d1, d2 = (ab * ap).sum(1), (ac * ap).sum(1)
        d3, d4 = (ab * bp).sum(1), (ac * bp).sum(1)
        d5, d6 = (ab * cp).sum(1), (ac * cp).sum(1)
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        with np.errstate(divide="ignore", invalid="ignore"):
            e_ab = a + ab * (d1 / (d1 - d3))[:, None]
            e_ac = a + ac * (d2 / (d2 - d6))[:, None]
            w_bc = ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None]
            e_bc = b + (c - b) * w_bc
            denom = va + vb + vc
            face = a + ab * (vb / denom)[:, None] + ac * (vc / denom)[:, None]
        conds = [
            (d1 <= 0) & (d2 <= 0),
            (d3 >= 0) & (d4 <= d3),
            (vc <= 0) & (d1 >= 0) & (d3 <= 0),
            (d6 >= 0) & (d5 <= d6),
            (vb <= 0) & (d2 >= 0) & (d6 <= 0),
            (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0),
        ]
        q = face.copy()
        done = np.zeros(len(a), bool)
        for cond, pt in zip(conds, [a, b, e_ab, c, e_ac, e_bc]):
            m = cond & ~done
            q[m] = pt[m]
            done |= m
        d = np.linalg.norm(q - p, axis=1)
        i = int(np.argmin(d))
        out_p.append(q[i])
        out_d.append(d[i])
        out_i.append(i)
    return np.array(out_p), np.array(out_d), np.array(out_i)


def winding_number(v, f, points):
    """The generalized winding number (van Oosterom and Strackee's solid angles)."""
    tri = np.asarray(v, np.float64)[f]
    w = []
    for p in np.asarray(points, np.float64):
        a, b, c = tri[:, 0] - p, tri[:, 1] - p, tri[:, 2] - p
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        num = (a * np.cross(b, c)).sum(1)
        den = la * lb * lc + (a * b).sum(1) * lc + (b * c).sum(1) * la + (c * a).sum(1) * lb
        w.append(np.arctan2(num, den).sum() / (2 * np.pi))
    return np.array(w)


def ray_hits(v, f, origin, direction, t_min=0.0, t_max=np.inf):
    """Every triangle a ray meets (Möller–Trumbore in float64): (t, prim, facing) sorted by t,
    facing the sign of the geometric normal along the ray."""
    tri = np.asarray(v, np.float64)[f]
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    o = np.asarray(origin, np.float64)
    d = np.asarray(direction, np.float64)
    p = np.cross(d, e2)
    det = (p * e1).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - a
        u = (s * p).sum(1) * inv
        q = np.cross(s, e1)
        w = (q * d).sum(1) * inv
        t = (q * e2).sum(1) * inv
    ok = (det != 0) & (u >= 0) & (w >= 0) & (u + w <= 1) & (t >= t_min) & (t <= t_max)
    idx = np.flatnonzero(ok)
    order = np.lexsort((idx, t[idx]))
    idx = idx[order]
    facing = np.sign((np.cross(e1[idx], e2[idx]) * d).sum(1)).astype(int)
    return t[idx], idx, facing


#: The inside test's three ray directions (python/src/surface.rs, VOTE_DIRS), each turned
#: away from the centre of the mesh's box.
VOTE_DIRS = np.array([
    [0.5773503, 0.5742994, 0.5803784],
    [0.7151136, 0.1436182, 0.6840941],
    [0.2461531, 0.8920573, 0.3789995],
], np.float32)


def contains_by_vote(v, f, points):
    """The inside test's definition: most of the three rays have a winding number (the sum of
    their hits' facings) other than zero."""
    v32 = np.asarray(v, np.float32)[np.unique(f)] if len(f) else np.zeros((1, 3), np.float32)
    center = (v32.min(0) + v32.max(0)) * np.float32(0.5)
    out = []
    for p in np.asarray(points, np.float32):
        sign = np.where(p - center >= 0, 1, -1).astype(np.float32)
        votes = sum(ray_hits(v, f, p.astype(np.float64), (d * sign).astype(np.float64))[2]
                    .sum() != 0 for d in VOTE_DIRS)
        out.append(votes >= 2)
    return np.array(out)
