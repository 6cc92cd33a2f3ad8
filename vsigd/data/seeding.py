"""Seeds derived from (build seed, object id, stage): every object and stage draws its own
stream, so results do not depend on the order, the slice or the worker that builds an object."""

from __future__ import annotations

import hashlib

import numpy as np


def stable_int(*parts) -> int:
    """A 64-bit integer from the parts' text, the same on every machine and Python run."""
    text = "\x1f".join(str(p) for p in parts)
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def rng_for(seed: int, *parts) -> np.random.Generator:
    return np.random.default_rng([int(seed), stable_int(*parts)])


def seed_for(seed: int, *parts) -> int:
    """A 32-bit seed (numpy's legacy global RNG, which mesh-to-sdf draws from, takes < 2**32)."""
    return stable_int(seed, *parts) % (2**32)
