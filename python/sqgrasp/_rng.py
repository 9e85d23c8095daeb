"""Stable random streams: a numpy Generator derived from a user seed and a key string through
SeedSequence, independent of global state, process, worker count and the order work is done in."""

from __future__ import annotations

import hashlib

import numpy as np

from ._validate import integer


def stable_seed_sequence(seed: int, key: str) -> np.random.SeedSequence:
    """SeedSequence(entropy=seed, spawn_key=the first 128 bits of sha256(key)) as four 32-bit words."""
    seed = integer("seed", seed, low=0)
    if not isinstance(key, str):
        raise TypeError(f"key must be a str, got {type(key).__name__} {key!r}")
    digest = hashlib.sha256(key.encode("utf-8")).digest()
    words = tuple(int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4))
    return np.random.SeedSequence(entropy=seed, spawn_key=words)


def stable_rng(seed: int, key: str) -> np.random.Generator:
    """A PCG64 Generator for (seed, key); the same pair always gives the same stream."""
    return np.random.Generator(np.random.PCG64(stable_seed_sequence(seed, key)))
