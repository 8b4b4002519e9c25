"""The checks of a results file's JSON before the report renders it.

``results.Results.read`` checks the top-level fields of a file a stage reads; the report reads
the files as JSON to render a partial run, so it checks them here first: no top-level key that
the file's class (``results.kind_of``) does not know (:func:`check_known_fields`), and no value
it cannot render (:func:`check_values`: mixed lists, run counts, percentages, per-run lists of
the wrong length). And the comparison of two output folders' results, field by field, bookkeeping
left out (:func:`compare_results`: the pipeline's ``--compare``, its comparison with the committed
results, and the report's robustness section).
"""

from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path
from typing import Any

from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import kind_of


def check_known_fields(name: str, obj: dict) -> None:
    """ValueError naming the file and the key when the results file ``name`` holds a top-level
    key that its class does not know (a misspelt key would otherwise be read by nobody). Fields
    may be missing: the report renders a partial run and names a missing field where it uses
    it."""
    cls = kind_of(name)
    if cls is None:
        return
    unknown = sorted(set(obj) - {f.name for f in fields(cls)})  # incl. Results.deviations
    if unknown:
        raise ValueError(
            f"{name}: unknown field(s) {', '.join(map(repr, unknown))} (results.{cls.__name__})"
        )


PER_RUN_FIELDS = ("methods", "candidates", "runs")
"""Top-level fields whose numeric lists (below the field's own level) hold one value per run:
as many as the file's ``n_runs``, or as each other where the file records no ``n_runs``."""
PERCENT_KEYS = ("success",)
"""Keys whose numbers are percentages (0..100)."""


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_values(name: str, obj: dict) -> None:
    """ValueError naming the file ``name`` and the field (a dotted path) of a value the report
    cannot render: a list that mixes numbers with anything but null, an ``n_runs`` that is not
    an integer >= 1, a success rate outside 0..100 %, or per-run lists (:data:`PER_RUN_FIELDS`)
    that do not hold one value per run: the lists of one method (or candidate: the field's
    first two levels) all of one length, none longer than ``n_runs`` and the longest as long
    (a method may have fewer runs: the ablations, ``Profile.ablation_runs``). A list of one
    value is a value that does not depend on the run (a reference that needs no model, such as
    fit.json's blind mean path) and is not held to ``n_runs``."""
    lengths: dict[str, int] = {}

    def walk(value: Any, path: str, key: str) -> None:
        where = f"{name}: field {path!r}"
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{path}.{k}" if path else str(k), str(k))
            return
        if key == "n_runs" and not (type(value) is int and value >= 1):
            raise ValueError(f"{where}: expected an integer >= 1 (runs), got {value!r}")
        numbers = [value] if _is_number(value) else []
        if isinstance(value, list):
            numbers = [v for v in value if _is_number(v)]
            others = [(i, v) for i, v in enumerate(value) if v is not None and not _is_number(v)]
            if numbers and others:
                i, v = others[0]
                raise ValueError(f"{where}: expected numbers (or null), got {v!r} at index {i}")
            if numbers and "." in path and path.split(".")[0].split("[")[0] in PER_RUN_FIELDS:
                lengths[path] = len(value)
            for i, v in others:
                walk(v, f"{path}[{i}]", key)
        if key in PERCENT_KEYS and any(v < 0 or v > 100 for v in numbers):
            raise ValueError(f"{where}: expected percentages in 0..100, got {value!r}")

    walk(obj, "", "")
    n_runs = obj.get("n_runs")
    varying = {path: n for path, n in lengths.items() if n != 1}  # 1: the same for every run
    groups: dict[str, dict[str, int]] = {}  # per method (or candidate): its lists' lengths
    for path, n in varying.items():
        groups.setdefault(".".join(path.split(".")[:2]), {})[path] = n
    for group in groups.values():
        longest = max(group, key=group.get)
        for path, n in group.items():
            if isinstance(n_runs, int) and n > n_runs:
                raise ValueError(
                    f"{name}: field {path!r}: {n} values, expected one per run (n_runs = {n_runs})"
                )
            if n != group[longest]:
                raise ValueError(
                    f"{name}: field {path!r}: {n} values, expected one per run as field "
                    f"{longest!r} has ({group[longest]})"
                )
    most = max((max(g.values()) for g in groups.values()), default=None)
    if isinstance(n_runs, int) and most is not None and most != n_runs:
        path = next(p for g in groups.values() for p, n in g.items() if n == most)
        raise ValueError(
            f"{name}: field {path!r}: {most} values, expected one per run (n_runs = {n_runs})"
        )


TIMING_KEYS = (
    "seconds",
    "seconds_this_call",
    "latency_ms",
    "cached",
    "keys",
    "provenance",
    "jobs_trained",
)
"""Results keys that describe the machine or the artefact cache, not the method (wall times,
cache keys, which depend on the output folder, and how many jobs this call computed rather than
found cached): ignored by :func:`compare_results`, any key equal to or ending in one of these."""
NOT_COMPARED = ("environment.json", "timings_", "bench_")
"""Results files that describe the machine, not the method: the environment, the wall times and
the benchmarks (written by ``nox -s bench``, not the pipeline)."""


def _strip_timing(obj):
    if isinstance(obj, dict):
        return {k: _strip_timing(v) for k, v in obj.items() if not str(k).endswith(TIMING_KEYS)}
    if isinstance(obj, list):
        return [_strip_timing(v) for v in obj]
    return obj


def field_differences(a, b, where: str = "") -> list[tuple[str, float]]:
    """Where the JSON values ``a`` and ``b`` differ: (field path, relative difference; inf
    where the two are not numbers of one kind), in key order."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b), key=str):
            path = f"{where}.{k}" if where else str(k)
            both = k in a and k in b
            out += field_differences(a[k], b[k], path) if both else [(path, math.inf)]
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in field_differences(x, y, f"{where}[{i}]")
        ]
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (a, b))
    if a == b or (numbers and math.isnan(a) and math.isnan(b)):  # NaN: one missing value
        return []
    if numbers and math.isfinite(a) and math.isfinite(b):
        return [(where, abs(a - b) / max(abs(a), abs(b)))]
    return [(where, math.inf)]


def compare_results(dir_a: Path, dir_b: Path, shown: int = 3) -> list[str]:
    """Differences between two runs' ``data/results/*.json``, one line per file naming up to
    ``shown`` differing fields and the largest relative difference, bookkeeping
    (:data:`TIMING_KEYS`) and the files of :data:`NOT_COMPARED` left out; an empty list means
    the runs gave identical results."""
    res_a, res_b = (Layout(d).results_dir for d in (dir_a, dir_b))
    names = sorted({p.name for r in (res_a, res_b) for p in r.glob("*.json")})
    diffs = []
    for name in names:
        if name.startswith(NOT_COMPARED):
            continue
        a, b = res_a / name, res_b / name
        if not (a.is_file() and b.is_file()):
            diffs.append(f"{name}: only in {res_a if a.is_file() else res_b}")
            continue
        fields = field_differences(
            _strip_timing(json.loads(a.read_text())), _strip_timing(json.loads(b.read_text()))
        )
        if fields:
            largest = max(r for _, r in fields)
            diffs.append(
                f"{name}: {len(fields)} field(s) differ ({', '.join(f for f, _ in fields[:shown])}"
                f"{', ...' if len(fields) > shown else ''}); largest relative difference "
                f"{'not a number' if math.isinf(largest) else f'{largest:.1e}'}"
            )
    return diffs
