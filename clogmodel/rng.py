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

__all__ = ["seed_state", "seed_states", "next_u64", "uniform"]


def seed_state(seed) -> np.ndarray:
    """uint64[4] xoshiro256** state from an int seed or a numpy SeedSequence."""
    if not isinstance(seed, np.random.SeedSequence) and 0 <= seed < 1 << 64:
        return seed_states(np.array([seed], np.uint64))[0]
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    s = ss.generate_state(4, np.uint64)
    if not s.any():  # the all-zero state is the one fixed point
        s[0] = np.uint64(1)
    return s


# numpy's SeedSequence (numpy/random/bit_generator.pyx), pool size 4, 32-bit words
_M32 = 0xFFFFFFFF
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715


@njit(cache=True, nogil=True)
def seed_states(seeds):
    """uint64[n, 4] xoshiro256** states, row i = seed_state(seeds[i]) for integer seeds
    below 2**64: numpy's SeedSequence(seed).generate_state(4, uint64), bit for bit,
    without a Python object per seed."""
    n = seeds.shape[0]
    out = np.empty((n, 4), np.uint64)
    m32 = uint64(_M32)
    for r in range(n):
        x = uint64(seeds[r])
        ent = np.zeros(2, np.uint64)
        ent[0] = x & m32
        ent[1] = x >> uint64(32)
        n_ent = 2 if ent[1] != 0 else 1
        pool = np.zeros(4, np.uint64)
        hc = uint64(_INIT_A)
        for i in range(4):  # hashmix of each entropy word (0 past the end)
            v = ent[i] if i < n_ent else uint64(0)
            v = v ^ hc
            hc = (hc * uint64(_MULT_A)) & m32
            v = (v * hc) & m32
            v = v ^ (v >> uint64(16))
            pool[i] = v
        for i_src in range(4):
            for i_dst in range(4):
                if i_src != i_dst:
                    v = pool[i_src] ^ hc
                    hc = (hc * uint64(_MULT_A)) & m32
                    v = (v * hc) & m32
                    v = v ^ (v >> uint64(16))
                    res = (uint64(_MIX_L) * pool[i_dst] - uint64(_MIX_R) * v) & m32
                    pool[i_dst] = res ^ (res >> uint64(16))
        hb = uint64(_INIT_B)
        any_bits = uint64(0)
        for w in range(4):
            lo_hi = np.zeros(2, np.uint64)
            for half in range(2):
                v = pool[(2 * w + half) % 4] ^ hb
                hb = (hb * uint64(_MULT_B)) & m32
                v = (v * hb) & m32
                v = v ^ (v >> uint64(16))
                lo_hi[half] = v
            out[r, w] = lo_hi[0] | (lo_hi[1] << uint64(32))
            any_bits |= out[r, w]
        if any_bits == 0:  # the all-zero state is the one fixed point
            out[r, 0] = uint64(1)
    return out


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
