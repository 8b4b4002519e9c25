"""Seeds as a tree (NumPy's SeedSequence guidance).

One root seed spawns named streams; every stochastic function takes a generator made here, and
nothing touches global random state. The same (root, names) always gives the same stream, and
different names give independent streams.
"""

from __future__ import annotations

import zlib

import numpy as np
import torch


def _key(name: str | int) -> int:
    """A stable non-negative integer for a stream name (str via CRC32, int as it is)."""
    if isinstance(name, bool) or not isinstance(name, (str, int, np.integer)):
        raise TypeError(f"seed stream name must be str or int, got {type(name).__name__}")
    if isinstance(name, str):
        return zlib.crc32(name.encode("utf-8"))
    if name < 0:
        raise ValueError(f"seed stream name must be non-negative, got {name}")
    return int(name)


def seed_sequence(root: int, *names: str | int) -> np.random.SeedSequence:
    """The SeedSequence of the stream ``root / names[0] / names[1] / ...``."""
    if root < 0:
        raise ValueError(f"root seed must be non-negative, got {root}")
    return np.random.SeedSequence(entropy=int(root), spawn_key=tuple(_key(n) for n in names))


def rng(root: int, *names: str | int) -> np.random.Generator:
    """A NumPy generator for the named stream ``root / names...``."""
    return np.random.default_rng(seed_sequence(root, *names))


def torch_generator(root: int, *names: str | int) -> torch.Generator:
    """A CPU torch generator for the named stream ``root / names...``."""
    seed = int(seed_sequence(root, *names).generate_state(1, dtype=np.uint64)[0] >> 1)
    return torch.Generator().manual_seed(seed)
