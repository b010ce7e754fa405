"""Out of a collision: a joint path along which the arm's penetration only decreases.

An arm can end up in collision though every motion was checked: a back-off that could
not go straight back, a case pushed against it by physics. Planning cannot start from
there (OMPL refuses an invalid start), so the arm first escapes: back along its last
straight move while that helps, then greedy joint steps, each the one that lowers the
summed penetration depth (:meth:`~depal.cell.planning.CollisionScene.penetration`) most.
"""

from __future__ import annotations

import numpy as np

from depal.cell.planning import CollisionScene

__all__ = ["escape_path"]


def escape_path(
    scene: CollisionScene, q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    back: np.ndarray | None = None, ignore: frozenset[int] = frozenset(), *,
    step: float = 0.01, widest: float = 0.16, most: int = 400,
) -> np.ndarray | None:
    """Joint waypoints from ``q`` to a free configuration, penetration never rising; None
    when no step within ``widest`` rad lowers it. ``back`` is the last straight move
    (ending at ``q``), tried in reverse first."""
    depth = scene.penetration(q, ignore)
    path = [np.asarray(q, dtype=float)]
    if back is not None:
        for q_back in back[::-1][1:]:
            d = scene.penetration(q_back, ignore)
            if d > depth + 1e-9:
                break
            path.append(np.asarray(q_back, dtype=float))
            depth = d
            if d == 0.0:
                break
    while depth > 0.0 and step <= widest and len(path) < most:
        here = path[-1]
        best: tuple[float, np.ndarray] | None = None
        for j in range(len(here)):
            for sign in (1.0, -1.0):
                cand = here.copy()
                cand[j] = float(np.clip(cand[j] + sign * step, lower[j], upper[j]))
                d = scene.penetration(cand, ignore)
                if best is None or d < best[0]:
                    best = (d, cand)
        if best is None or best[0] >= depth - 1e-9:
            step *= 2.0  # a wider look around
            continue
        depth = best[0]
        path.append(best[1])
    return np.array(path) if depth == 0.0 else None
