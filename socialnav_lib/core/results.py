"""The results files, typed: one dataclass per ``data/results/*.json``.

A stage returns its :class:`Results` and writes it with :meth:`Results.write`; a later stage
reads it with :meth:`Results.read`, which checks every top-level field, naming the file and the
field, before anything uses it. The report reads them with :meth:`Results.partial`, which
checks them the same way except that a missing field is an error (naming the file and the
field) only where it is read, so that it can render a partial run (``result_checks`` checks
their keys and values first). The JSON written is exactly the dataclass's fields (sorted keys,
as ``artefacts.write_json``), so a results file written before these classes existed reads
unchanged. The nested values stay JSON (dicts and lists); their layout is documented by the
stage that writes them.
"""

from __future__ import annotations

import types
import typing
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from socialnav_lib.core.artefacts import read_json_object
from socialnav_lib.core.atomic import write_json
from socialnav_lib.core.layout import Layout

_JSON_TYPES = {
    int: (int,),
    float: (int, float),
    str: (str,),
    bool: (bool,),
    dict: (dict,),
    list: (list,),
}
"""The Python types of a JSON value that a field annotated with each type accepts."""

R = TypeVar("R", bound="Results")


def _allowed(annotation: Any) -> tuple[tuple[type, ...], bool]:
    """(the JSON types a field of ``annotation`` accepts, whether null is accepted)."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(annotation)
        kinds = tuple(t for a in args if a is not type(None) for t in _allowed(a)[0])
        return kinds, type(None) in args
    base = origin or annotation
    return _JSON_TYPES[base], False


@dataclass(frozen=True)
class Results:
    """Base of the results files. Subclasses set ``FILE`` (the file name under
    ``data/results/``) and ``STAGE`` (the pipeline stage that writes it) and list the top-level
    fields; a field with a default may be absent from the file (and is left out when it is
    None)."""

    FILE: ClassVar[str]
    STAGE: ClassVar[str]
    deviations: list | None = field(default=None, kw_only=True)
    """A stage's own deviations from the paper, in words (the report lists them); absent in
    the files of a stage that reports none."""

    def to_json(self) -> dict[str, Any]:
        """The JSON object of the file (fields that may be absent are left out when None)."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.default is None:
                continue
            out[f.name] = value
        return out

    @classmethod
    def from_json(cls: type[R], obj: Any, source: str | None = None) -> R:
        """Check and wrap ``obj`` (the parsed file): ValueError naming ``source`` (default the
        file name) and the field when a field is missing, unknown or of the wrong type."""
        return cls(**cls._checked(obj, source or cls.FILE, partial=False))

    @classmethod
    def partial(cls: type[R], obj: Any, source: str | None = None) -> R:
        """``obj`` itself if it is a ``cls``; else ``obj`` (the parsed file) checked as
        :meth:`from_json` checks it, except that a field may be missing: reading a missing
        field raises ValueError naming ``source`` (default the file name) and the field. The
        result is for reading only (a missing field makes :meth:`to_json` raise too)."""
        if isinstance(obj, cls):
            return obj
        where = source or cls.FILE
        out = object.__new__(cls)
        for name, value in cls._checked(obj, where, partial=True).items():
            object.__setattr__(out, name, value)
        object.__setattr__(out, "_source", where)
        return out

    @classmethod
    def _checked(cls, obj: Any, where: str, partial: bool) -> dict[str, Any]:
        """{field: value} of ``obj`` with every value checked against the field's type;
        ValueError naming ``where`` and the field (a missing field only unless ``partial``)."""
        if not isinstance(obj, dict):
            raise ValueError(f"{where}: expected a JSON object, got {type(obj).__name__}")
        hints = typing.get_type_hints(cls)
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(obj) - set(known))
        if unknown:
            raise ValueError(f"{where}: unknown field(s) {', '.join(map(repr, unknown))}")
        values = {}
        for name, f in known.items():
            if name not in obj:
                if f.default is None or partial:
                    continue
                raise cls._missing(where, name)
            kinds, nullable = _allowed(hints[name])
            value = obj[name]
            ok = (value is None and nullable) or (
                isinstance(value, kinds) and not (isinstance(value, bool) and bool not in kinds)
            )
            if not ok:
                expected = " or ".join(k.__name__ for k in kinds) + (" or null" if nullable else "")
                raise ValueError(
                    f"{where}: field {name!r}: expected {expected}, got {type(value).__name__}"
                )
            values[name] = value
        return values

    @classmethod
    def _missing(cls, where: str, name: str) -> ValueError:
        """The error of a missing field ``name`` of the file ``where``."""
        return ValueError(f"{where}: missing field {name!r} (written by stage {cls.STAGE})")

    def __getattr__(self, name: str) -> Any:
        """Called only for an attribute the instance lacks: a field that the file read by
        :meth:`partial` lacks (ValueError naming the file and the field)."""
        if name.startswith("_") or name not in {f.name for f in fields(self)}:
            raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")
        raise self._missing(self.__dict__.get("_source", self.FILE), name)

    def require(self, name: str) -> Any:
        """The field ``name``; ValueError naming the file and the field where it is absent or
        null (a field that may be absent from the class but not from what reads it)."""
        value = self.get(name)
        if value is None:
            raise self._missing(self.__dict__.get("_source", self.FILE), name)
        return value

    def get(self, name: str, default: Any = None) -> Any:
        """The field ``name``, or ``default`` where the file read by :meth:`partial` lacks it
        or it is null; AttributeError for a name that is no field."""
        if name not in {f.name for f in fields(self)}:
            raise AttributeError(f"{type(self).__name__} has no field {name!r}")
        value = self.__dict__.get(name)
        return default if value is None else value

    @classmethod
    def read_path(cls: type[R], path: str | Path) -> R:
        """The results file at ``path``; FileNotFoundError names it and the stage to run."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: missing (run stage {cls.STAGE} first)")
        return cls.from_json(read_json_object(path), str(path))

    @classmethod
    def read(cls: type[R], layout: Layout, name: str | None = None) -> R:
        """The results file ``name`` (default ``FILE``) of ``layout``."""
        return cls.read_path(layout.results(name or cls.FILE))

    def write(self, layout: Layout, name: str | None = None) -> Path:
        """Write the file ``name`` (default ``FILE``) of ``layout`` atomically; its path."""
        return write_json(layout.results(name or self.FILE), self.to_json())


@dataclass(frozen=True)
class DemonstrationsQuality(Results):
    """How well the demonstrator did on the demonstrations' configurations (Table I's
    "Demonstrations" row; ``dataset.quality``)."""

    FILE = "demonstrations_quality.json"
    STAGE = "demonstrations"
    collection_seconds: float | None
    """Wall time of the collection [s] (null when the dataset's manifest lacks it)."""
    method: str
    """Method name of the records (the demonstrator's)."""
    n_demos: int
    """Demonstrations scored."""
    overall: dict
    """``metrics.aggregate`` over every demonstration: {metric: value}."""
    per_scenario: dict
    """{"<scenario>": the same over that scenario's demonstrations}."""
    stop: dict
    """How they end: ``radius`` [m] and ``hold_time`` [s] of the recording, ``arrived``
    (count), ``mean_stop_time`` [s], ``max_final_distance`` [m] to the goal."""


@dataclass(frozen=True)
class GFAEAblation(Results):
    """Paper Table II: the GFAE's test reconstruction MSE per layer, pooling and run
    (``gfae_study.ablation_summary``)."""

    FILE = "gfae_ablation.json"
    STAGE = "gfae_ablation"
    cpu_seconds: float | None
    """The jobs' total process CPU time [s] (null when a job did not record it)."""
    jobs: list
    """Each job's result (layer, pooling, run, seed, test and val MSE, epochs, seconds,
    whether it came from the cache)."""
    jobs_trained: int
    """Jobs trained in this call (the others came from the cache)."""
    keys: list
    """The jobs' artefact keys, sorted."""
    provenance: dict
    """Profile name, GFAE config, stride, dataset digest and graph counts per split."""
    runs: dict
    """{"<layer>/<pooling>": [test MSE of run 0, 1, ...]} (normalised positions)."""
    seconds: float
    """Wall time of the call that trained the jobs [s]."""
    seconds_this_call: float
    """Wall time of this call [s]."""


@dataclass(frozen=True)
class TSNE(Results):
    """Paper Fig. 5 made numbers: how well the scenario labels cluster in the raw state space
    and in the GFAE embedding space (``gfae_study.tsne_analysis``)."""

    FILE = "tsne.json"
    STAGE = "embeddings_tsne"
    gfae: dict
    """``stats.clustering_scores`` (and ``knn_accuracy_by_demo``) on z, full-dimensional."""
    gfae_tsne2d: dict
    """The same on the 2-D t-SNE coordinates of z."""
    k: int
    """Neighbours of the k-NN scenario classifier."""
    n_points: int
    """States scored."""
    per_scenario: dict
    """{"<scenario>": states of that scenario}."""
    perplexity: float
    """The t-SNE perplexity."""
    raw: dict
    """The scores on the raw padded states, full-dimensional."""
    raw_tsne2d: dict
    """The same on their 2-D t-SNE coordinates."""
    run: int
    """The run whose GFAE embedded the states."""
    seconds: float
    """Wall time of the t-SNE and the scores [s]."""
    seed: int
    """Root seed of the t-SNE and the k-NN folds."""
    spaces: dict
    """{space: what it is, in words}."""
    format: int | None = None
    """``gfae_study.TSNE_FORMAT`` of the file; absent in files older than the clustering tests
    (format 1)."""
    tests: dict | None = None
    """The clustering tests that can fail (``clustering.clustering_tests``; format 2 on)."""


@dataclass(frozen=True)
class Choices(Results):
    """The settings the paper leaves open, picked per method on validation episodes."""

    FILE = "choices.json"
    STAGE = "choose_settings"
    candidates: list
    episodes_per_run: int | list
    """Validation episodes per run (a sorted list of the counts if they differ)."""
    factors: dict
    """Per family, the training factors of phase 2 in their order, with their levels."""
    inherited: dict
    keys: list
    n_jobs: dict
    picked: dict
    rule: str
    runs: list
    seconds: float
    seconds_this_call: float
    seed_base: int


@dataclass(frozen=True)
class Training(Results):
    """Every (method, run) trained: parameter counts, times and validation losses."""

    FILE = "training.json"
    STAGE = "train_policies"
    jobs: int
    jobs_trained: int
    keys: list
    methods: dict
    seconds: float
    seconds_this_call: float


@dataclass(frozen=True)
class SimEval(Results):
    """Paper Table I: every method's metrics over the evaluation configurations."""

    FILE = "sim_eval.json"
    STAGE = "simulation_eval"
    episodes_per_run: int
    failures: dict
    keys: list
    latency_ms: dict
    methods: dict
    n_runs: int
    param_counts: dict
    per_scenario: dict
    rollout_seconds: dict
    seconds: float
    seconds_this_call: float
    metric_validity: dict | None = None
    """Which metrics tell the Demonstrations from the Straight line
    (``metric_validity.compare``); None in files older than it."""


@dataclass(frozen=True)
class OpenLoop(Results):
    """The CNMP's open-loop mean path checked against the demonstrations."""

    FILE = "open_loop.json"
    STAGE = "simulation_eval"
    after_seconds: float
    method: str
    n_demos: int
    n_runs: int
    per_scenario: dict


@dataclass(frozen=True)
class Fit(Results):
    """How well each method fits its demonstrations, open loop (``fit.fit_checkpoints``;
    docs/protocol.md, Fit to the demonstrations)."""

    FILE = "fit.json"
    STAGE = "simulation_eval"
    every: float
    """Seconds between conditioning steps [s] (t_k = 1, 2, ... s)."""
    methods: dict
    """{method: {"reference" (bool), "family" (null for a reference without a model), "runs"
    and "holds" (per run; null for those), "seconds" (of its forecasts, all runs), "overall":
    {"<tau>": cell}, "per_scenario": {"<s>": {"<tau>": cell}}}}; a cell is {"runs" (one mean
    error per run [m]), "mean", "std" (sample; null for one run), "min", "max"}, or null where
    the method predicts nothing (a one-step model at tau = 0)."""
    n_demos: int
    """Demonstrations scored (the test split's with at least one conditioning step)."""
    n_runs: int
    """Runs of the learned methods."""
    n_starts: int
    """Conditioning steps over all demonstrations (the same for every method and run)."""
    offsets: list
    """The times ahead tau scored [s] (their keys in the cells: ``"0"``, ``"1"``, ``"3"``)."""
    scenarios: dict
    """{"<s>": {"demos", "starts"}}: what each scenario's cells average over."""
    seconds: float
    """Wall time of the measure [s]."""
    split: str
    """The demonstrations' split scored ("test")."""


@dataclass(frozen=True)
class RealWorld(Results):
    """Paper Table III on one real-world dataset (file ``real_world_<dataset>.json``)."""

    FILE = "real_world_{dataset}.json"
    STAGE = "real_world"
    dataset: str
    dataset_name: str
    eval_seconds: dict
    folds: list
    format: int
    frame: dict
    intervals: dict
    keys: list
    methods: dict
    n_runs: int
    n_test_windows: int
    n_windows: dict
    parameter_count: dict
    robots: dict
    rows: list
    rules: dict
    scenes: dict
    seconds: float
    time_limit: float
    train_seconds: dict
    ground_truth_check: dict | None = None
    interval_of: str | None = None
    """What ``intervals`` are the bootstrap intervals of: ``"mean over runs"`` (each run's
    windows resampled within the run); None in older files, whose intervals are of the pooled
    windows' mean (the report leaves them out)."""
    metric_validity: dict | None = None
    """Which metrics tell the compliant robot from the non-compliant one and from the
    Straight line, per robot and pooled (``real_world_results.metric_validity``); None in
    files older than it or for a source without a reference row."""

    @staticmethod
    def file_of(dataset: str) -> str:
        """The results file of ``dataset`` (``real_world_navwareset.json``)."""
        return RealWorld.FILE.format(dataset=dataset)


@dataclass(frozen=True)
class CrowdScaling(Results):
    """Navigation against crowd size, way (a): Table I's models in larger crowds."""

    FILE = "crowd_scaling.json"
    STAGE = "crowd_scaling"
    demonstrator: dict
    episodes: dict
    format: int
    keys: list
    methods: dict
    n_runs: int
    ns: list
    paper_ns: list
    seconds: float
    seconds_this_call: float
    unseen_ns: list
    view: str


@dataclass(frozen=True)
class CrowdRetraining(CrowdScaling):
    """Navigation against crowd size, way (b): models retrained with N_max = 30."""

    FILE = "crowd_retraining.json"
    STAGE = "crowd_retraining"
    crowd_demonstrations_quality: dict | None = None
    demonstrations: dict | None = None
    gfae_mse: dict | None = None
    gfae_stride: int | None = None


@dataclass(frozen=True)
class Environment(Results):
    """The machine and library versions of a pipeline call."""

    FILE = "environment.json"
    STAGE = "(any: the pipeline writes it)"
    cores: int
    cpu: str
    libraries: dict
    platform: str
    profile: str
    python: str
    seed: int
    cpu_kernels: dict | None = None
    """The CPU kernels the run computed with (``pipeline.cpu_kernels``: the pin's variables,
    ATen's capability, numpy's dispatch); None in files older than the pin."""


@dataclass(frozen=True)
class BenchScaling(Results):
    """Cost against crowd size (``nox -s bench``)."""

    FILE = "bench_scaling.json"
    STAGE = "(nox -s bench)"
    clock: str
    costs: dict
    goals: dict
    machine: dict
    quick: bool
    ratios: dict
    sizes: dict
    threads: int
    versions: dict


TYPED = (
    DemonstrationsQuality,
    GFAEAblation,
    TSNE,
    Choices,
    Training,
    SimEval,
    OpenLoop,
    Fit,
    CrowdScaling,
    CrowdRetraining,
    Environment,
    BenchScaling,
)
"""Every results file with one fixed name, in pipeline order."""


def kind_of(name: str) -> type[Results] | None:
    """The class of the results file called ``name``, or None for a file of no fixed schema
    (``timings_<profile>.json``: {stage: seconds})."""
    for cls in TYPED:
        if cls.FILE == name:
            return cls
    if name.startswith("real_world_") and name.endswith(".json"):
        return RealWorld
    return None
