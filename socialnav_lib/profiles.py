"""Experiment profiles: the one place where sizes live.

- ``smoke``: the whole pipeline at toy size, minutes on a CPU (CI).
- ``default``: the paper's protocol sized to a 2-core CPU (the committed results).
- ``paper``: the paper's model sizes (Diffusion Policy with about 67M parameters), for a GPU.

Each stage's config class lives beside the code it configures (its defaults are the ``default``
profile); a :class:`Profile` bundles one of each. Notebooks select a profile by name and never
restate a size.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

PROFILE_NAMES = ("smoke", "default", "paper")


@dataclass(frozen=True)
class Profile:
    """All sizes of one replication run."""

    name: str
    """Profile name, one of :data:`PROFILE_NAMES`."""
    n_runs: int = 5
    """Independent runs (seeds 0..n_runs-1) of every trained thing; the paper uses 5."""
    workers: int = 2
    """Local worker processes for independent jobs (runs x methods)."""


def _profiles() -> dict[str, Profile]:
    default = Profile(name="default")
    return {
        "smoke": replace(default, name="smoke", n_runs=2),
        "default": default,
        "paper": replace(default, name="paper"),
    }


def get_profile(name: str) -> Profile:
    """The profile called ``name``; ValueError naming the known profiles otherwise."""
    profiles = _profiles()
    if name not in profiles:
        raise ValueError(f"unknown profile {name!r}; expected one of {', '.join(PROFILE_NAMES)}")
    return profiles[name]
