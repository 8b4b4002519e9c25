"""Every path under an output folder, in one place.

A :class:`Layout` is the project root a pipeline call writes to (``--out-dir``); each file or
folder that a stage reads or writes is one of its properties or methods, so no other module
spells a folder name. Stages take a layout; the functions below them take the layout or the
one path they need from it.

```
<root>/
  data/demonstrations/            demonstrations (stage demonstrations)
  data/cache/<kind>/<key>/        cached artefacts (artefacts.ArtefactStore)
  data/models/gfae_run<r>.*       the GFAE of run r, exported by stage gfae_ablation
  data/embeddings/run<r>.*        z_t of every demonstration under run r's GFAE
  data/episodes/simulation/       episode records of Table I's methods (stage simulation_eval)
  data/results/<stage file>.json  the results files the report reads
  data/executed/<profile>/        the executed notebooks
  data/crowd_nmax30/              the crowd-size study's own project root (a Layout)
  data/real_world/                the fetched real-world data
  figures/                        figures
  paper_results.md                the report
```
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[2]
"""The repository root: the folder holding ``socialnav_lib/``, ``notebooks/`` and ``docs/`` (of
the source checkout this package is imported from); the default output folder."""


@dataclass(frozen=True)
class Layout:
    """The paths under project root ``root`` (nothing is created until something is written)."""

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    @property
    def data(self) -> Path:
        return self.root / "data"

    @property
    def demonstrations(self) -> Path:
        """The demonstrations dataset folder (``dataset.save_dataset``)."""
        return self.data / "demonstrations"

    @property
    def cache(self) -> Path:
        """The root of the artefact store (``artefacts.ArtefactStore``)."""
        return self.data / "cache"

    @classmethod
    def of_cache(cls, cache: str | Path) -> Layout | None:
        """The layout whose artefact store is ``cache`` (how an artefact ``<cache>/<kind>/<key>``
        finds its project's results), or None when no layout keeps its store there."""
        cache = Path(cache)
        layout = cls(cache.parent.parent)
        return layout if layout.cache == cache else None

    @property
    def models(self) -> Path:
        return self.data / "models"

    def gfae(self, run: int) -> Path:
        """The GFAE of run ``run`` that every later stage uses (a checkpoint)."""
        return self.models / f"gfae_run{int(run)}.safetensors"

    def embeddings(self, run: int) -> tuple[Path, Path]:
        """(the z_t of run ``run``'s GFAE, ``.npz``; its manifest, ``.json``)."""
        folder = self.data / "embeddings"
        return folder / f"run{int(run)}.npz", folder / f"run{int(run)}.json"

    @property
    def episodes(self) -> Path:
        """The episode records of Table I's evaluation."""
        return self.data / "episodes" / "simulation"

    @property
    def results_dir(self) -> Path:
        return self.data / "results"

    def results(self, name: str) -> Path:
        """The results file ``name`` (``"training.json"``)."""
        return self.results_dir / name

    def timings(self, profile: str) -> Path:
        return self.results(f"timings_{profile}.json")

    def executed(self, profile: str, notebook: str) -> Path:
        """The executed copy of ``notebook`` (``"06_train_policies.py"``) under ``profile``."""
        return self.data / "executed" / profile / Path(notebook).with_suffix(".ipynb").name

    @property
    def crowd_retraining(self) -> Layout:
        """The own project root of the crowd-size study's retraining (way (b))."""
        return Layout(self.data / "crowd_nmax30")

    def robustness(self, perturbation: str) -> Layout:
        """The output folder, results only, of the run under a float-level ``perturbation``
        (``report.robustness``: committed beside the results it is compared with)."""
        return Layout(self.data / "robustness" / perturbation)

    @property
    def real_world_data(self) -> Path:
        """Where the real-world data are fetched to (``real_world.fetch``)."""
        return self.data / "real_world"

    @property
    def figures(self) -> Path:
        return self.root / "figures"

    def figure(self, name: str) -> Path:
        return self.figures / name

    @property
    def report(self) -> Path:
        return self.root / "paper_results.md"
