"""Seeds, the one rule every stochastic entry point of every engine follows: a seed is
a non-negative integer, and child seeds derive from it reproducibly. Imports nothing
of ours but the scene's error type."""
from __future__ import annotations

import numpy as np

from .scene import SceneError

__all__ = ["check_seed", "derive_seeds"]


def check_seed(seed) -> int:
    """``seed`` as an int; a SceneError (one line) unless a non-negative integer."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SceneError(f"seed = {seed!r}: must be a non-negative integer")
    return int(seed)


def derive_seeds(seed: int, n: int) -> list[int]:
    """n independent child seeds of ``seed`` (reproducible, order-independent)."""
    seed = check_seed(seed)
    return [int(c.generate_state(1, np.uint64)[0] >> np.uint64(1))
            for c in np.random.SeedSequence(seed).spawn(n)]
