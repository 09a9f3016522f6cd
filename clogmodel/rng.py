"""A counter-free, explicit-state random number generator for numba kernels.

xoshiro256** (Blackman & Vigna, 2018): 256 bits of state in a uint64[4] array that
the caller owns. Because the state is an argument, a kernel's random stream depends
only on its seed, never on the thread it runs on, and it can be saved and resumed.
Seeds are expanded with numpy's SeedSequence, so neighbouring seeds give unrelated
streams.
"""
from __future__ import annotations

import numpy as np
from numba import njit, uint64

__all__ = ["seed_state", "next_u64", "uniform"]


def seed_state(seed) -> np.ndarray:
    """uint64[4] xoshiro256** state from an int seed or a numpy SeedSequence."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    s = ss.generate_state(4, np.uint64)
    if not s.any():  # the all-zero state is the one fixed point
        s[0] = np.uint64(1)
    return s


@njit(inline="always")
def _rotl(x, k):
    return (x << uint64(k)) | (x >> uint64(64 - k))


@njit(cache=True, inline="always")
def next_u64(s):
    """Next 64 random bits; advances the state array s in place."""
    result = _rotl(s[1] * uint64(5), 7) * uint64(9)
    t = s[1] << uint64(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], 45)
    return result


@njit(cache=True, inline="always")
def uniform(s):
    """A double in [0, 1) with 53 random bits."""
    return float(next_u64(s) >> uint64(11)) * (1.0 / 9007199254740992.0)


@njit(inline="always")
def uniform4(s0, s1, s2, s3):
    """uniform() on a state held in four local variables (kept in registers by the
    hot loop): returns (u, s0, s1, s2, s3). The same stream as uniform()."""
    result = _rotl(s1 * uint64(5), 7) * uint64(9)
    t = s1 << uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    return float(result >> uint64(11)) * (1.0 / 9007199254740992.0), s0, s1, s2, s3
