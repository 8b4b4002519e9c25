"""Seeds: the named random streams, the seed ranges of the configurations, the run seeds.

**Streams** as a tree (NumPy's SeedSequence guidance): one root seed spawns named streams;
every stochastic function takes a generator made here, and nothing touches global random state.
The same (root, names) always gives the same stream, and different names give independent
streams.

**Configuration seeds** (docs/protocol.md, Evaluation protocol): every configuration of a
sub-scenario is drawn from its own seed, base + SEEDS_PER_SUB_SCENARIO x (the sub-scenario's
position in its list) + index (:func:`sub_scenario_seed`; ``scenarios.config_seed`` and
``scenarios.crowd_config_seed`` give the position). The ranges of root seed 0:

| range                      | base        | seeds                    |
|----------------------------|-------------|--------------------------|
| demonstrations             | 0           | [0, 160,000)             |
| Table I evaluation         | 1,000,000   | [1,000,000, 1,160,000)   |
| validation (the choices)   | 2,000,000   | [2,000,000, 2,160,000)   |
| crowd evaluation           | 3,000,000   | [3,000,000, 3,200,000)   |
| crowd demonstrations       | 3,200,000   | [3,200,000, 3,400,000)   |

Root seed k shifts every range by k x ROOT_STRIDE (:func:`seed_range`), and run r of root seed
k trains with seed RUN_STRIDE x k + r (:func:`run_seed`), so two root seeds never share a
configuration or a training seed.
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


DEMO_SEED_BASE = 0
"""First seed of the demonstration configurations."""
EVAL_SEED_BASE = 1_000_000
"""First seed of the evaluation configurations of Table I (disjoint from the demonstrations')."""
VALIDATION_SEED_BASE = 2_000_000
"""First seed of the validation configurations, on which the choices the paper leaves open
are made (``choices``); disjoint from the demonstrations' and from Table I's."""
SEEDS_PER_SUB_SCENARIO = 10_000
"""Seed stride between sub-scenarios: index in [0, 10000) keeps ranges disjoint."""
CROWD_SEED_BASE = 3_000_000
"""First seed of the crowd evaluation configurations (disjoint from the demonstration, Table I
and validation ranges)."""
CROWD_DEMO_SEED_BASE = 3_200_000
"""First seed of the crowd demonstrations that the models retrained with N_max = 30 learn from
(issue 14, way b): the range after CROWD_SEED_BASE's, so disjoint from every other."""
CROWD_SEED_BASES = (CROWD_SEED_BASE, CROWD_DEMO_SEED_BASE)
"""The seed ranges of the crowd sub-scenarios (``scenarios.crowd_config_seed``)."""
ROOT_STRIDE = 10_000_000
"""The seed ranges of root seed k are those of root 0 (all below 3,400,000) shifted by k
ROOT_STRIDE (:func:`seed_range`), so runs of different root seeds never share a configuration,
and each root keeps its ranges disjoint."""
RUN_STRIDE = 1000
"""Training seeds of one root seed: ``RUN_STRIDE * seed + r`` for r < RUN_STRIDE."""


def sub_scenario_seed(base: int, position: int, index: int) -> int:
    """Seed of configuration ``index`` of the sub-scenario at ``position`` (in its list) in the
    range ``base``: base + SEEDS_PER_SUB_SCENARIO * position + index; ValueError unless
    0 <= index < SEEDS_PER_SUB_SCENARIO (so the ranges of two sub-scenarios never overlap)."""
    if not 0 <= index < SEEDS_PER_SUB_SCENARIO:
        raise ValueError(f"index: expected 0 <= index < {SEEDS_PER_SUB_SCENARIO}, got {index}")
    return base + SEEDS_PER_SUB_SCENARIO * position + index


def seed_range(base: int, root: int) -> int:
    """The first seed of range ``base`` (a root-0 base such as ``EVAL_SEED_BASE``, or a range of
    any root: its root-0 part is taken) under root seed ``root``: base + ROOT_STRIDE root."""
    if isinstance(root, bool) or not isinstance(root, int) or root < 0:
        raise ValueError(f"root: expected an integer seed >= 0, got {root!r}")
    return base % ROOT_STRIDE + ROOT_STRIDE * root


def root_of(base: int) -> int:
    """The root seed whose range ``base`` is (:func:`seed_range`)."""
    return base // ROOT_STRIDE


def run_seed(seed: int, run: int) -> int:
    """Training seed of run ``run`` under root ``seed``: RUN_STRIDE * seed + run (seeds 0..4 for
    seed 0, 1000..1004 for seed 1): the runs of different root seeds never coincide."""
    if seed < 0 or run < 0:
        raise ValueError(f"seed / run: expected >= 0, got {seed} / {run}")
    if run >= RUN_STRIDE:
        raise ValueError(f"run: expected < {RUN_STRIDE}, got {run}")
    return RUN_STRIDE * seed + run
