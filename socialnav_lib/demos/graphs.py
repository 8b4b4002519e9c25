"""Crowd graphs: the GFAE's input, built densely with a node mask (paper Sec. III-A;
docs/protocol.md, Models).

The crowd at one instant is a complete graph over the robot and the pedestrians present. Node
slot 0 is the robot and slot k+1 pedestrian slot k, so a batch has n_max + 1 node slots; slots of
absent pedestrians are padding (mask False, features 0). Node features x_i are

    x_i = [ (p_i - centre) / scale , onehot_{n_max+1}(i) ]        (F = 2 + n_max + 1)

the normalised 2D position and the one-hot node index the GFAE decoder is queried with. Edges are
implied (every ordered pair of distinct real nodes); see ``socialnav_lib.methods.gfae.layers``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from socialnav_lib.world.records import EpisodeRecord, save_npz

POS_DIM = 2
"""Position features per node (x, y); node features are [position, one-hot index]."""
SIM_CENTRE = (11.0, 5.0)
"""Default normalisation centre [m]: the centre of the 22 x 10 m simulation hall."""
SIM_SCALE = 11.0
"""Default normalisation scale [m]: half the hall length, so positions in the hall lie in [-1, 1]."""


@dataclass(frozen=True)
class CrowdGraphs:
    """A batch of G crowd graphs with n = n_max + 1 node slots each (robot first)."""

    x: np.ndarray
    """(G, n, 2 + n) float32 node features: normalised position [-], then one-hot node slot."""
    mask: np.ndarray
    """(G, n) bool: the node is real (slot 0, the robot, always is); False = padding."""

    def __post_init__(self) -> None:
        if self.x.ndim != 3 or self.x.dtype != np.float32:
            raise ValueError(
                f"CrowdGraphs.x: expected float32 (G, n, F), got {self.x.dtype} {self.x.shape}"
            )
        G, n, F = self.x.shape
        if F != POS_DIM + n:
            raise ValueError(f"CrowdGraphs.x: expected F = {POS_DIM} + n = {POS_DIM + n}, got {F}")
        if self.mask.shape != (G, n) or self.mask.dtype != np.bool_:
            raise ValueError(
                f"CrowdGraphs.mask: expected bool {(G, n)}, got {self.mask.dtype} {self.mask.shape}"
            )
        if G and not self.mask[:, 0].all():
            raise ValueError(
                "CrowdGraphs.mask: node slot 0 (the robot) must be real in every graph"
            )

    def __len__(self) -> int:
        return self.x.shape[0]

    @property
    def n_slots(self) -> int:
        """n = n_max + 1 node slots."""
        return self.x.shape[1]

    @property
    def positions(self) -> np.ndarray:
        """(G, n, 2) normalised positions (0 on padded nodes)."""
        return self.x[..., :POS_DIM]

    def subset(self, idx: np.ndarray | slice) -> CrowdGraphs:
        """The graphs ``idx`` (an index array, boolean mask or slice over G)."""
        return CrowdGraphs(x=self.x[idx], mask=self.mask[idx])


def _crowd_arrays(
    robot_xy: np.ndarray, ped_xy: np.ndarray, ped_mask: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``robot_xy`` (G, 2), ``ped_xy`` (G, M, 2) float64 and ``ped_mask`` (G, M) bool, or a
    ValueError naming the argument of the wrong shape."""
    robot_xy = np.asarray(robot_xy, dtype=np.float64)
    ped_xy = np.asarray(ped_xy, dtype=np.float64)
    ped_mask = np.asarray(ped_mask, dtype=bool)
    G = robot_xy.shape[0]
    if robot_xy.shape != (G, 2):
        raise ValueError(f"robot_xy: expected shape (G, 2), got {robot_xy.shape}")
    if ped_xy.ndim != 3 or ped_xy.shape[0] != G or ped_xy.shape[2] != 2:
        raise ValueError(f"ped_xy: expected shape ({G}, M, 2), got {ped_xy.shape}")
    if ped_mask.shape != ped_xy.shape[:2]:
        raise ValueError(f"ped_mask: expected shape {ped_xy.shape[:2]}, got {ped_mask.shape}")
    return robot_xy, ped_xy, ped_mask


def nearest_crowd(
    robot_xy: np.ndarray, ped_xy: np.ndarray, ped_mask: np.ndarray, n_max: int
) -> tuple[np.ndarray, np.ndarray]:
    """The nearest-N_max view of G crowds: ``robot_xy`` (G, 2) [m], ``ped_xy`` (G, M, 2) [m],
    ``ped_mask`` (G, M) bool -> positions (G, n_max, 2) [m] and mask (G, n_max) bool.

    Keeps the ``n_max`` present pedestrians nearest to the robot (Euclidean; ties to the lower
    index), in their index order from slot 0, then padding (mask False, position 0): how a model
    trained with N_max slots sees a larger crowd (issue 14; the real-world protocol keeps the
    nearest 10 likewise, ``windows.select_crowd``). Where every slot fits (M <= n_max) the slots
    are kept as they are, so the view equals the plain padded crowd the models were trained on.
    """
    robot_xy, ped_xy, ped_mask = _crowd_arrays(robot_xy, ped_xy, ped_mask)
    if isinstance(n_max, bool) or not isinstance(n_max, (int, np.integer)) or n_max < 1:
        raise ValueError(f"n_max: expected an integer >= 1, got {n_max!r}")
    G, M = ped_mask.shape
    if M <= n_max:
        keep = np.broadcast_to(np.arange(M), (G, M))
    else:
        dist = np.linalg.norm(ped_xy - robot_xy[:, None], axis=-1)  # (G, M)
        dist = np.where(ped_mask, dist, np.inf)
        keep = np.argsort(dist, axis=1, kind="stable")[:, :n_max]  # (G, n_max) nearest first
        present = np.take_along_axis(ped_mask, keep, axis=1)
        keep = np.take_along_axis(keep, np.argsort(np.where(present, keep, M + keep)), axis=1)
    mask = np.zeros((G, n_max), dtype=bool)
    xy = np.zeros((G, n_max, POS_DIM))
    mask[:, : keep.shape[1]] = np.take_along_axis(ped_mask, keep, axis=1)
    xy[:, : keep.shape[1]] = np.take_along_axis(ped_xy, keep[..., None], axis=1)
    return np.where(mask[..., None], xy, 0.0), mask


def crowd_graphs(
    robot_xy: np.ndarray,
    ped_xy: np.ndarray,
    ped_mask: np.ndarray,
    n_max: int,
    centre: Sequence[float] = SIM_CENTRE,
    scale: float = SIM_SCALE,
) -> CrowdGraphs:
    """Crowd graphs from positions: ``robot_xy`` (G, 2) [m], ``ped_xy`` (G, M, 2) [m],
    ``ped_mask`` (G, M) bool with M <= ``n_max`` (the slots beyond M are padding; a larger
    crowd goes through :func:`nearest_crowd` first).

    Positions are normalised as (p - centre) / scale; padded nodes get all-zero features.
    """
    robot_xy, ped_xy, ped_mask = _crowd_arrays(robot_xy, ped_xy, ped_mask)
    G, M = ped_mask.shape
    if M > n_max:
        raise ValueError(f"ped_xy: {M} pedestrian slots exceed n_max = {n_max}")
    if not scale > 0:
        raise ValueError(f"scale: expected > 0, got {scale}")
    n = n_max + 1
    mask = np.zeros((G, n), dtype=bool)
    mask[:, 0] = True
    mask[:, 1 : M + 1] = ped_mask
    pos = np.zeros((G, n, POS_DIM))
    pos[:, 0] = robot_xy
    pos[:, 1 : M + 1] = ped_xy
    pos = (pos - np.asarray(centre, dtype=np.float64)) / scale
    if not np.isfinite(pos[mask]).all():
        raise ValueError("robot_xy/ped_xy: real nodes must have finite positions")
    one_hot = np.broadcast_to(np.eye(n), (G, n, n))
    x = np.concatenate([pos, one_hot], axis=-1) * mask[..., None]  # (G, n, 2 + n)
    return CrowdGraphs(x=x.astype(np.float32), mask=mask)


def graphs_from_records(
    records: Sequence[EpisodeRecord],
    n_max: int,
    centre: Sequence[float] = SIM_CENTRE,
    scale: float = SIM_SCALE,
    stride: int = 1,
) -> tuple[CrowdGraphs, np.ndarray]:
    """The crowd graph of every ``stride``-th step of every record, and an index (G, 2) int64
    whose row is (record i, step j) of that graph. Pedestrian k of a record is node slot k + 1;
    pedestrians not present at a step (``ped_present`` False) are padding.
    """
    if stride < 1:
        raise ValueError(f"stride: expected >= 1, got {stride}")
    robot, peds, present, index = [], [], [], []
    for i, rec in enumerate(records):
        if rec.n_peds > n_max:
            raise ValueError(f"records[{i}]: {rec.n_peds} pedestrians exceed n_max = {n_max}")
        steps = np.arange(0, len(rec.t), stride)
        pad = n_max - rec.n_peds
        robot.append(rec.robot_pose[steps, :2])
        peds.append(np.pad(rec.ped_pos[steps], ((0, 0), (0, pad), (0, 0))))
        present.append(np.pad(rec.ped_present[steps].astype(bool), ((0, 0), (0, pad))))
        index.append(np.stack([np.full(len(steps), i), steps], axis=1))
    if not records:
        n = n_max + 1
        empty = CrowdGraphs(np.zeros((0, n, POS_DIM + n), np.float32), np.zeros((0, n), bool))
        return empty, np.zeros((0, 2), np.int64)
    graphs = crowd_graphs(
        np.concatenate(robot), np.concatenate(peds), np.concatenate(present), n_max, centre, scale
    )
    return graphs, np.concatenate(index).astype(np.int64)


def raw_states(graphs: CrowdGraphs) -> np.ndarray:
    """(G, 2 (n_max + 1)) float32 padded raw states [robot x, y, ped_0 x, y, ...] with the
    graphs' normalisation and 0 for absent pedestrians: the state of BC and of the raw t-SNE.
    """
    return np.ascontiguousarray(graphs.positions.reshape(len(graphs), -1))


def save_graph_splits(path: str | Path, splits: dict[str, CrowdGraphs]) -> None:
    """Write named sets of graphs (e.g. train / val / test) to one ``.npz``, atomically."""
    arrays = {}
    for name, g in splits.items():
        if "/" in name:
            raise ValueError(f"splits: name {name!r} must not contain '/'")
        arrays[f"{name}/x"], arrays[f"{name}/mask"] = g.x, g.mask
    save_npz(path, arrays)


def load_graph_splits(path: str | Path) -> dict[str, CrowdGraphs]:
    """Read what :func:`save_graph_splits` wrote; ValueError naming the file and split if bad."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such crowd-graph file")
    with np.load(path, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    names = sorted({k.split("/")[0] for k in contents})
    splits = {}
    for name in names:
        if f"{name}/x" not in contents or f"{name}/mask" not in contents:
            raise ValueError(f"{path}: split {name!r} needs both 'x' and 'mask'")
        try:
            splits[name] = CrowdGraphs(x=contents[f"{name}/x"], mask=contents[f"{name}/mask"])
        except ValueError as exc:
            raise ValueError(f"{path}: split {name!r}: {exc}") from exc
    return splits
