"""The method table: every navigation method is one row, a model family on a crowd state.

Table I's four methods (paper order), our two GE+CNMP ablations and the Kernel regression
reference are data, not code: a :class:`MethodSpec` names a family of
:data:`socialnav_lib.methods.registry.FAMILIES` and the crowd state z it is trained on;
:func:`model_config` gives its model config from one config per family (``Profile.models``). A
new variant is one row of :data:`METHODS`, a new family one module of
``socialnav_lib.methods.registry``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from socialnav_lib.methods.registry import family


@dataclass(frozen=True)
class MethodSpec:
    """One navigation method: which model family, on which crowd state."""

    name: str
    """Method name (Table I row; written into every episode record)."""
    family: str
    """Model family: a name of ``registry.FAMILIES`` ("cnmp", "bc", "diffusion", "kernel")."""
    crowd: str
    """Crowd state z: "gfae" (the run's GFAE embedding) or "raw" (padded raw positions)."""
    lambda_state: float | None = None
    """lambda of L_state for this method, for a family whose config has that field (CNMP);
    None: the profile's config as it is."""
    ablation: bool = False
    """One of our ablations of GE+CNMP (not a row of the paper): trained and evaluated on
    ``Profile.ablation_runs`` runs instead of ``Profile.n_runs``."""

    def __post_init__(self) -> None:
        try:
            family(self.family)
        except ValueError as exc:
            raise ValueError(f"MethodSpec.family: {exc}") from None
        if self.crowd not in ("gfae", "raw"):
            raise ValueError(f"MethodSpec.crowd: expected 'gfae' or 'raw', got {self.crowd!r}")

    @property
    def overrides(self) -> dict[str, Any]:
        """The fields of the family's config this method sets (``Family.configure``)."""
        return {} if self.lambda_state is None else {"lambda_state": self.lambda_state}

    @property
    def include_p(self) -> bool:
        """BC family: the state holds p_t beside z (GE+BC: [z, p, g]); the raw state already
        holds the robot position (BC: [raw state, g])."""
        return self.crowd == "gfae"


METHODS: dict[str, MethodSpec] = {
    m.name: m
    for m in (
        MethodSpec("BC", "bc", "raw"),
        MethodSpec("Diffusion Policy", "diffusion", "raw"),
        MethodSpec("GE+BC", "bc", "gfae"),
        MethodSpec("GE+CNMP", "cnmp", "gfae"),
        MethodSpec("GE+CNMP (lambda=0)", "cnmp", "gfae", lambda_state=0.0, ablation=True),
        MethodSpec("CNMP (raw states)", "cnmp", "raw", ablation=True),
        MethodSpec("Kernel regression", "kernel", "raw"),
    )
}
"""Table I's four methods (paper order), our two GE+CNMP ablations and the Kernel regression
reference (not a method of the paper: a reference row, ``socialnav_lib.methods.kernel.model``):
a new variant is one entry here, a new family one module that calls ``registry.register``."""


def model_config(spec: MethodSpec, models: Mapping[str, Any]):
    """The model config of ``spec``: ``models[spec.family]`` (one config per family, e.g.
    ``Profile.models``) with the method's overrides (``MethodSpec.overrides``); ValueError
    naming the family when ``models`` has none for it."""
    if spec.family not in models:
        raise ValueError(
            f"models: no config of family {spec.family!r} (method {spec.name}); got {sorted(models)}"
        )
    return family(spec.family).configure(models[spec.family], spec.overrides)
