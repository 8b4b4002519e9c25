"""What every stage notebook does first, in one call: its parameters made into the arguments of
its stage's ``run``.

A stage notebook's parameters cell holds ``profile``, ``seed`` and ``out_dir``, and ``force`` and
``force_since`` where its stage caches anything; :func:`stage_args` turns them into the
``(profile, layout, seed, force)`` that every ``stages.<name>.run`` takes first, so the notebook
calls ``<stage>.run(*args)``. ``out_dir`` is resolved against the repository root (:data:`ROOT`),
so a notebook writes to the same folder whether the pipeline runs it or Jupyter opens it from
``notebooks/``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

from socialnav_lib.core.artefacts import Force, force_once
from socialnav_lib.core.layout import REPOSITORY as ROOT
from socialnav_lib.core.layout import Layout

if TYPE_CHECKING:
    from socialnav_lib.experiments.profiles import Profile


class StageArgs(NamedTuple):
    """The first arguments of a stage's ``run``, in its order: ``stage.run(*args)``."""

    profile: Profile
    """The profile under the root seed (``profiles.get_profile(name, seed)``)."""
    layout: Layout
    """The layout of the output folder (an absolute path)."""
    seed: int
    """The root seed."""
    force: Force
    """Whether (and since when) cached artefacts are recomputed (``artefacts.force_once``)."""


def stage_args(
    profile: str, seed: int, out_dir: str, force: bool = False, force_since: float = 0.0
) -> StageArgs:
    """The arguments of a stage's ``run`` from a notebook's parameters: the profile called
    ``profile`` under root seed ``seed``, the layout of ``out_dir`` (relative to :data:`ROOT`,
    whatever the working directory; an absolute path stays as it is), the seed, and ``force``
    with ``force_since`` (``artefacts.force_once``). ValueError names an unknown profile or a
    bad ``force_since``."""
    from socialnav_lib.experiments.profiles import get_profile  # imports torch: when called

    return StageArgs(
        get_profile(profile, seed),
        Layout((ROOT / out_dir).resolve()),
        seed,
        force_once(force, force_since),
    )
