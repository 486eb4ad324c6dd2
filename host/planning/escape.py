"""The way out of the margin: from a start the robot's body fits at, but its margin does not, up
the clearance to the nearest cell with the full clearance a plan needs.

The margin beyond the robot's radius is there for what the robot does not do exactly (tracking,
the camera's fix, a corner taken a little wide): a robot that ends up inside it is where the
margin was meant to let it be, not in a collision.  A plan from there leaves it first, the
steepest way (each step to the neighbour of most clearance: on a distance map that is straight
away from the nearest obstacle), and only then goes on as any plan does.  A start inside the
robot's own radius is another matter: that is a collision, and no plan starts there.

Cells are flat indices of the planner's padded grid; clearances are in cells.
"""

from __future__ import annotations

import numpy as np

# (row offset, column offset) of the eight moves; a diagonal also needs both cells beside it.
_MOVES = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


def climb(clearance: np.ndarray, start: tuple[int, int], need: float, body: float,
          max_steps: int) -> list[tuple[int, int]] | None:  # fmt: skip
    """Padded (row, column) cells from `start` to the first with clearance >= `need`, each step
    to the neighbour of most clearance and every cell on the way at least `body`; None when the
    climb stalls below `need` (a pocket the robot fits in but cannot plan from) or takes more
    than `max_steps`.  `start` itself must be at least `body`."""
    h, w = clearance.shape
    r, c = start
    if clearance[r, c] < body:
        return None
    out = [(r, c)]
    for _ in range(max_steps):
        here = float(clearance[r, c])
        if here >= need:
            return out
        best, best_rc = here, None
        for dr, dc in _MOVES:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < h and 0 <= nc < w):
                continue
            if dr and dc and min(clearance[r, nc], clearance[nr, c]) < body:
                continue  # a diagonal step squeezing between two cells the body does not fit
            v = float(clearance[nr, nc])
            if v > best:
                best, best_rc = v, (nr, nc)
        if best_rc is None:
            return None  # a local top below the need: no way out from here
        r, c = best_rc
        out.append(best_rc)
    return out if float(clearance[r, c]) >= need else None
