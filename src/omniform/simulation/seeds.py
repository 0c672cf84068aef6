"""Many episodes' start noise, each exactly what ``np.random.default_rng(seed)`` draws, made fast.

``np.random.default_rng(seed)`` spends about 11 µs per seed hashing it (``SeedSequence``) and
seeding a PCG64 bit generator, which was 15 % of a 10,000-episode run of the fused kernel. The
same hash and the PCG64 seeding are computed here for all seeds at once with numpy's integer
arithmetic, and the normals are drawn from one reused generator whose state is written per seed:
the draws are bit for bit those of ``default_rng`` (for the pinned numpy;
``tests/simulation/test_seeds.py`` holds the two to each other).

The algorithms, as numpy specifies them:
- ``SeedSequence`` (M. E. O'Neill's ``seed_seq_fe``, pool of 4 uint32 words): the seed's uint32
  words are hashed into the pool, the pool words mixed with each other, and the output words
  hashed out of the pool in turn.
- PCG64 ``srandom``: from the first two output uint64 words as the 128-bit initial state and the
  last two as the stream, state = ((0·M + inc) + initstate)·M + inc with inc = 2·stream + 1 and the
  128-bit multiplier M.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence

import numpy as np

_MASK32 = 0xFFFFFFFF
_INIT_A = 0x43B0D7E5
_MULT_A = 0x931E8875
_INIT_B = 0x8B51F9DD
_MULT_B = 0x58F38DED
_MIX_MULT_L = 0xCA01F9DD
_MIX_MULT_R = 0x4973F715
_XSHIFT = 16
_POOL = 4
_PCG_MULT = (2549297995355413924 << 64) + 4865540595714422341


class _Hash:
    """The running multiplier of ``SeedSequence``'s hash (the same sequence for every seed)."""

    def __init__(self, init: int, mult: int) -> None:
        self.value = init
        self.mult = mult

    def mix_in(self, words: np.ndarray) -> np.ndarray:
        """SeedSequence's hashmix of the uint32 words v (B,) with the running multiplier h:
        v ^= h; h *= mult; v *= h; v ^= v >> 16 (all mod 2³²)."""
        out = words ^ np.uint32(self.value)
        self.value = (self.value * self.mult) & _MASK32
        out = out * np.uint32(self.value)
        return out ^ (out >> np.uint32(_XSHIFT))


def _mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """SeedSequence's mix of two pool words (B,): r = L·x − R·y; r ^= r >> 16 (mod 2³²)."""
    r = np.asarray(np.uint32(_MIX_MULT_L) * x - np.uint32(_MIX_MULT_R) * y, dtype=np.uint32)
    return r ^ (r >> np.uint32(_XSHIFT))


def fast_seeds(seeds: Sequence[int]) -> bool:
    """Whether every seed takes the vectorized path (one uint32 word: 0 ≤ seed < 2³²)."""
    return all(0 <= int(s) <= _MASK32 for s in seeds)


def _mul_hi(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The high 64 bits of the 128-bit products a·b of uint64 arrays (by 32-bit halves)."""
    lo32 = np.uint64(_MASK32)
    s32 = np.uint64(32)
    a0, a1, b0, b1 = a & lo32, a >> s32, b & lo32, b >> s32
    p01 = a0 * b1
    p10 = a1 * b0
    mid = ((a0 * b0) >> s32) + (p01 & lo32) + (p10 & lo32)
    return a1 * b1 + (p01 >> s32) + (p10 >> s32) + (mid >> s32)


def _add(ah: np.ndarray, al: np.ndarray, bh: np.ndarray, bl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(high, low) of the 128-bit sums a + b mod 2¹²⁸."""
    lo = al + bl
    return ah + bh + (lo < al).astype(np.uint64), lo


def _mul_pcg(xh: np.ndarray, xl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(high, low) of x·M mod 2¹²⁸, M the PCG64 multiplier."""
    mh = np.uint64(_PCG_MULT >> 64)
    ml = np.uint64(_PCG_MULT & ((1 << 64) - 1))
    return _mul_hi(xl, np.full_like(xl, ml)) + xl * mh + xh * ml, xl * ml


def pcg64_states(seeds: Sequence[int]) -> np.ndarray:
    """(B, 4) uint64: the 128-bit state and increment of ``np.random.PCG64(seed)`` as their
    (low, high) words, [state_lo, state_hi, inc_lo, inc_hi], for seeds 0 ≤ seed < 2³²
    (:func:`fast_seeds`)."""
    entropy = np.asarray([int(s) for s in seeds], dtype=np.uint32)
    with np.errstate(over="ignore"):
        h = _Hash(_INIT_A, _MULT_A)
        zeros = np.zeros_like(entropy)
        pool = [h.mix_in(entropy)] + [h.mix_in(zeros) for _ in range(_POOL - 1)]
        for src in range(_POOL):
            for dst in range(_POOL):
                if src != dst:
                    pool[dst] = _mix(pool[dst], h.mix_in(pool[src]))
        out = _Hash(_INIT_B, _MULT_B)
        words = [out.mix_in(pool[k % _POOL]).astype(np.uint64) for k in range(8)]
        # little-endian uint32 pairs -> uint64 words w0..w3; initstate = w0:w1, stream = w2:w3
        w0, w1, w2, w3 = (words[2 * k] | (words[2 * k + 1] << np.uint64(32)) for k in range(4))
        one = np.uint64(1)
        inc_h, inc_l = (w2 << one) | (w3 >> np.uint64(63)), (w3 << one) | one
        sh, sl = _add(inc_h, inc_l, w0, w1)  # 0·M + inc + initstate
        sh, sl = _mul_pcg(sh, sl)
        sh, sl = _add(sh, sl, inc_h, inc_l)
    return np.stack([sl, sh, inc_l, inc_h], axis=1)


#: below this many seeds numpy's own path is quicker (the vectorized hash costs some 0.3 ms of numpy
#: calls whatever the batch; ``default_rng`` 15 µs a seed, the vectorized path about 2 µs)
FAST_FROM = 32
_layout: list[bool] = []  # whether the state layout check passed (made once per process)


def _state_words(bits: np.random.PCG64) -> np.ndarray | None:
    """A writable (4,) uint64 view of a PCG64's 128-bit state and increment in its own memory
    ([state_lo, state_hi, inc_lo, inc_hi], through its documented ``ctypes.state_address``), or
    None where the layout is not that one (checked once per process by writing a known state and
    reading it back through the public ``state``)."""
    try:
        addr = ctypes.c_void_p.from_address(bits.ctypes.state_address).value
        if not addr:
            return None
        view = np.ctypeslib.as_array((ctypes.c_uint64 * 4).from_address(addr))
        if not _layout:
            view[:] = pcg64_states([1])[0]
            _layout.append(bits.state["state"] == np.random.PCG64(1).state["state"])
    except (AttributeError, TypeError, ValueError, OSError):
        return None
    return view if _layout[0] else None


def standard_normals(seeds: Sequence[int], shape: tuple[int, ...]) -> np.ndarray:
    """(B, *shape): ``np.random.default_rng(seed).standard_normal(shape)`` for each seed."""
    b = len(seeds)
    out = np.empty((b, *shape))
    view = None
    if b >= FAST_FROM and fast_seeds(seeds):
        bits = np.random.PCG64(0)  # its state is overwritten for every seed
        view = _state_words(bits)
    if view is None:
        for k, s in enumerate(seeds):
            out[k] = np.random.default_rng(s).standard_normal(shape)
        return out
    gen = np.random.Generator(bits)
    for k, words in enumerate(pcg64_states(seeds)):
        view[:] = words
        gen.standard_normal(out=out[k])
    return out
