"""NavWareSet's 34 scenes: the dataset authors' labels, the clips of each scene, folds by scene.

**Labels** (the README of the fetched ``navwareset_tracks/`` folder, from NavWareSet-Quant's
analysis notebook): five scenarios, two robots (Toyota HSR, Clearpath Jackal) and two robot behaviours,
compliant (socially aware navigation) and non-compliant (minimal social awareness). Learning
from demonstrations learns from the compliant scenes only; the non-compliant ones are the same
scenarios driven badly. Scene 13's clips are cut from a continuous recording
(``navwareset/scene_13/``, pinned in ``sources.json`` but not read: it is not part of the
experiment).

**Folds** (issue 12: splits by scene, never by time inside a scene). The 15 compliant scenes
are dealt to 5 folds, stratified by robot and scenario: sorted by (robot, scenario, scene
number), the i-th scene goes to fold i mod 5. A (scenario, robot) stratum holds at most two
scenes, consecutive in that order, so no fold holds two scenes of one stratum, and every fold
gets 3 scenes of 3 scenarios and both robots. Run r tests on fold r and trains on the other
four, less a validation part held out by scene: for each robot, its first scene in the folds
after r (fold (r + 1) mod 5 first).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from socialnav_lib.real_world.fetch import check_pinned, load_sources, missing_error
from socialnav_lib.real_world.readers import TRACKS_DIR, Tracks, read_navwareset_clip

ROBOTS = ("HSR", "Jackal")
"""The two robots: Toyota HSR and Clearpath Jackal."""
SCENARIOS = (
    "Frontal Approach",
    "Pedestrian Obstruction",
    "Blind Corner",
    "Perpendicular Crossing",
    "Circular Crossing",
)
"""The five scenarios, in the data README's order."""


@dataclass(frozen=True)
class SceneLabel:
    """The dataset authors' label of one NavWareSet scene."""

    scene: int
    """Scene number (its clips' folder is ``NN_poses``)."""
    scenario: str
    """One of :data:`SCENARIOS`."""
    robot: str
    """One of :data:`ROBOTS`."""
    compliant: bool
    """The robot navigates socially aware (True) or with minimal social awareness (False)."""

    @property
    def name(self) -> str:
        """Scene name of its tracks and windows, ``scene_NN``."""
        return f"scene_{self.scene:02d}"

    @property
    def folder(self) -> str:
        """Its clips' folder relative to the data root, ``navwareset_tracks/NN_poses``."""
        return f"{TRACKS_DIR}/{self.scene:02d}_poses"


_README_TABLE = {
    # scenario: (HSR compliant, HSR non-compliant, Jackal compliant, Jackal non-compliant)
    "Frontal Approach": ((1,), (8, 34), (15, 41), (21, 47)),
    "Pedestrian Obstruction": ((2, 28), (9, 35), (16,), (22,)),
    "Blind Corner": ((3,), (10, 36), (17, 43), (23, 49)),
    "Perpendicular Crossing": ((5, 31), (12, 38), (19,), (25, 51)),
    "Circular Crossing": ((6,), (13, 39), (20, 46), (26, 52)),
}
"""The data README's scene table as printed there: the scene numbers of each cell."""
_README_COLUMNS = (("HSR", True), ("HSR", False), ("Jackal", True), ("Jackal", False))

SCENE_LABELS: dict[int, SceneLabel] = dict(
    sorted(
        (n, SceneLabel(n, scenario, robot, compliant))
        for scenario, cells in _README_TABLE.items()
        for (robot, compliant), scenes in zip(_README_COLUMNS, cells, strict=True)
        for n in scenes
    )
)
"""Scene number -> its label, for all 34 scenes (the one table of labels)."""


def scene_label(scene: int) -> SceneLabel:
    """The label of ``scene``; ValueError naming the known scenes if there is none."""
    if scene not in SCENE_LABELS:
        known = list(SCENE_LABELS)
        raise ValueError(f"unknown NavWareSet scene {scene!r}; expected one of {known}")
    return SCENE_LABELS[scene]


def compliant_scenes(robot: str | None = None) -> tuple[int, ...]:
    """The compliant scenes (of ``robot`` only, when given), in number order."""
    if robot is not None and robot not in ROBOTS:
        raise ValueError(f"robot: expected one of {ROBOTS}, got {robot!r}")
    return tuple(
        n for n, lab in SCENE_LABELS.items() if lab.compliant and robot in (None, lab.robot)
    )


def scene_clips(scene: int, root: str | Path) -> list[Path]:
    """The clip files of ``scene`` under the data folder ``root``
    (``navwareset_tracks/NN_poses/*.csv``), sorted by name; FileNotFoundError naming the folder
    and the fetch command if there are none."""
    folder = Path(root) / scene_label(scene).folder
    clips = sorted(folder.glob("*.csv")) if folder.is_dir() else []
    if not clips:
        raise missing_error(folder, f"clips (*.csv) of NavWareSet scene {scene}", root)
    return clips


def load_clips(scene: int, root: str | Path, verify: bool = True) -> list[Tracks]:
    """Every clip of ``scene`` under the data folder ``root`` read
    (``readers.read_navwareset_clip``), named ``scene_NN``.

    With ``verify`` each file's SHA-256 is checked against the pinned sources first.
    """
    label = scene_label(scene)
    sources = {s.path: s for s in load_sources()} if verify else None
    out = []
    for path in scene_clips(scene, root):
        if sources is not None:
            check_pinned(root, f"{label.folder}/{path.name}", sources)
        out.append(read_navwareset_clip(path, scene=label.name))
    return out


# --------------------------------------------------------------------------- folds by scene


@dataclass(frozen=True)
class FoldSplit:
    """The scenes of run r of the fold protocol (module doc); no scene in two parts."""

    fold: int
    """r, the test fold."""
    train: tuple[int, ...]
    """Scenes trained on: those of the other folds less :attr:`val`, in number order."""
    val: tuple[int, ...]
    """Validation scenes (model selection), one per robot, held out by scene."""
    test: tuple[int, ...]
    """The scenes of fold r."""


def scene_folds(
    n_folds: int = 5, scenes: Sequence[int] | None = None
) -> tuple[tuple[int, ...], ...]:
    """``n_folds`` disjoint folds of ``scenes`` (default: the compliant ones), stratified by robot
    and scenario: sorted by (robot, scenario, number), the i-th scene goes to fold i mod n_folds
    (module doc). Deterministic; each fold lists its scenes in deal order."""
    pool = compliant_scenes() if scenes is None else tuple(scenes)
    if len(set(pool)) != len(pool):
        raise ValueError(f"scene_folds: scenes listed twice in {pool}")
    if not 1 <= n_folds <= len(pool):
        raise ValueError(f"scene_folds: expected 1 <= n_folds <= {len(pool)}, got {n_folds}")

    def stratum(n: int) -> tuple:
        lab = scene_label(n)
        return ROBOTS.index(lab.robot), SCENARIOS.index(lab.scenario), n

    order = sorted(pool, key=stratum)
    return tuple(tuple(order[i::n_folds]) for i in range(n_folds))


def fold_split(r: int, folds: Sequence[Sequence[int]] | None = None) -> FoldSplit:
    """Train, validation and test scenes of run ``r``: test = fold r; validation = for each
    robot, its first scene in folds r+1, r+2, ... (mod the number of folds); train = the rest
    of the other folds. ``folds`` defaults to :func:`scene_folds`."""
    folds = scene_folds() if folds is None else tuple(tuple(f) for f in folds)
    if not 0 <= r < len(folds):
        raise ValueError(f"fold_split: expected 0 <= r < {len(folds)}, got {r}")
    others = [n for j in range(1, len(folds)) for n in folds[(r + j) % len(folds)]]
    val = []
    for robot in ROBOTS:
        val += [n for n in others if scene_label(n).robot == robot][:1]
    train = tuple(sorted(n for n in others if n not in val))
    return FoldSplit(fold=r, train=train, val=tuple(val), test=tuple(folds[r]))
