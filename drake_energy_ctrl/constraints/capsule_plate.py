"""Signed distance between capsules and rectangular plates (and planes), vectorised over K capsules x W walls.

A capsule is the set of points within ``r`` of its axis segment ``A B``; its
signed distance to a wall is ``delta - r``, where ``delta`` is the signed
distance of the segment.  In a wall's frame (coordinates ``(s, t, z)``, the
plate ``|s| <= h1, |t| <= h2, z = 0``; ``h = inf`` for a plane) a segment point
``p(lambda) = A + lambda (B - A)``, ``lambda`` in [0, 1], has the squared
distance to the closed plate::

    g(lambda)^2 = (s - clip(s, -h1, h1))^2 + (t - clip(t, -h2, h2))^2 + z^2

which is convex and piecewise quadratic in ``lambda``, with its pieces split
where ``s`` or ``t`` crosses an edge line (at most four breakpoints, so five
pieces).  Minimising each piece's quadratic on its interval and taking the
least gives the exact Euclidean distance ``D`` between segment and plate and
the segment's nearest point, with no case analysis of parallel or crossing
segments (a segment through the plate has a piece where ``g = 0``).

Side (the point rule of ``rectangle.py``, generalised to segments).  The part
of the segment over the rectangle (``|s| <= h1, |t| <= h2``, an interval of
``lambda``, possibly empty) is what can penetrate.  Each (capsule, wall) pair
keeps a side ``+1`` / ``-1`` (the face it is on) while that part is not empty,
and ``0`` (undecided) while no part of the segment is over the rectangle:

- when a part first comes over the rectangle (stored side 0), the side becomes
  the sign of ``z`` of that part: a capsule that reaches the back of the plate
  around its edge is on the back face from then on, pushed away from it;
- while a part is over the rectangle the side does not change, so a segment
  pushed through the plate within its extent has penetrated:
  ``delta = min over that part of side * z`` (< 0, the depth of its deepest
  point, always at an end of the part), and the push is ``side * n``, back to
  its own face.

Otherwise ``delta = D`` with the direction from the plate's nearest point to the
segment's.  So ``d`` is continuous in the capsule's pose everywhere it can go
without passing through the plate, and 1-Lipschitz where ``d > -r``; ``u`` is
continuous where ``d > 0``.  The witness point is ``q - r u`` (``q`` the
segment's nearest, or deepest, point): the capsule's point nearest the wall.
The start state is +1 (the allowed face), as for points.
"""

from __future__ import annotations

import numpy as np


#: Stand-in for a zero axis component (a segment parallel to an edge line): its breakpoints go to +-1e31.
_TINY = 1e-30


def segment_plate(la, lb, h, side=None):
    """Signed distance of segments to plates, in the plates' frames.

    Args:
        la, lb: (3, W, K) wall-frame coordinates (s, t, z) of the segments' end points.
        h: (2, W, 1) half-extents (h1, h2) (inf for a plane).
        side: (W, K) stored side (+1, -1, 0 = undecided), or None (+1 everywhere).

    Returns:
        ``delta`` (W, K) signed distance of each segment, m; ``lam`` (W, K) the
        parameter of its nearest (or deepest) point; ``u_C`` (3, W, K) the unit
        repelling direction in the wall frame; the side after this step (W, K).

    Written for few numpy calls on small arrays (boolean products instead of
    ``np.where`` where they give the same numbers): it runs every control tick.
    """
    e = lb - la
    la2, e2 = la[:2], e[:2]
    # lambda where s (t) crosses -h and +h; a zero component gives +-1e31 (always or never inside).
    inv = 1.0 / np.where(np.abs(e2) < _TINY, _TINY, e2)
    l1 = (-h - la2) * inv
    l2 = (h - la2) * inv
    b_lo = np.minimum(l1, l2)  # (2, W, K): over the extent along s (t) for b_lo <= lambda <= b_hi
    b_hi = np.maximum(l1, l2)
    W, K = la.shape[1:]
    knots = np.empty((6, W, K))
    knots[0], knots[5] = 0.0, 1.0
    knots[1:3], knots[3:5] = b_lo, b_hi
    np.maximum(knots, 0.0, out=knots)
    np.minimum(knots, 1.0, out=knots)
    knots.sort(axis=0)
    # g^2 is convex, so its slope (half of it: e2 . (x - clip x) + z1 z) is nondecreasing and linear
    # between knots: the minimiser is the slope's zero in the piece where it changes sign (or an end).
    x = la2[:, None] + knots * e2[:, None]  # (2, 6, W, K)
    beyond = x - np.minimum(np.maximum(x, -h[:, None]), h[:, None])
    slope = np.vecdot(beyond, e2[:, None], axis=0) + (la[2] + knots * e[2]) * e[2]  # (6, W, K)
    neg = slope < 0.0
    change = neg[:-1] & ~neg[1:]  # (5, W, K): the slope's zero lies in this piece
    k0, k1, s0, s1 = knots[:-1], knots[1:], slope[:-1], slope[1:]
    root = k0 - s0 * (k1 - k0) / (s1 - s0 + ~change)
    lam_n = np.vecdot(change, root, axis=0) + neg[-1]  # 0 if the slope is >= 0 at 0, 1 if < 0 at 1
    q = la + lam_n * e  # (3, W, K) the segment's nearest point
    off = q.copy()
    off[:2] -= np.minimum(np.maximum(q[:2], -h), h)
    D = np.sqrt(np.vecdot(off, off, axis=0))
    z0, z1 = la[2], e[2]
    # The part over the rectangle, its end values of z, and the side.
    in_lo = np.maximum(b_lo.max(axis=0), 0.0)
    in_hi = np.minimum(b_hi.min(axis=0), 1.0)
    over = in_lo <= in_hi
    z_lo = z0 + in_lo * z1
    z_hi = z0 + in_hi * z1
    entering = 1.0 - 2.0 * (z_lo + z_hi < 0.0)
    if side is None:
        s = 1.0 * over
    else:
        s = np.where(side != 0.0, side, entering) * over
    d_lo, d_hi = s * z_lo, s * z_hi
    deepest = np.minimum(d_lo, d_hi)
    pen = over & (deepest < 0.0)
    if not pen.any() and D.all():  # the usual case: every segment clear of its plate
        return D, lam_n, off / D, s
    delta = np.where(pen, deepest, D)
    lam_w = np.where(pen, np.where(d_lo <= d_hi, in_lo, in_hi), lam_n)
    # Direction: from the plate's nearest point; the own face's normal when penetrating or touching.
    flat = pen | (D == 0.0)
    u_C = off * (~flat / (D + flat))
    u_C[2] += flat * np.where(s != 0.0, s, 1.0 - 2.0 * (off[2] < 0.0))
    return delta, lam_w, u_C, s
