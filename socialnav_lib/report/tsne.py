"""The t-SNE section (Fig. 5 made numbers) of ``paper_results.md``: silhouette and k-NN scenario
accuracy in the raw and the GFAE spaces, then the clustering tests that can fail
(``clustering.clustering_tests``) that claim 4 follows. :func:`tsne_tests_problem` and
:func:`tsne_test_cells` are shared with claim 4.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from socialnav_lib.core.results import TSNE
from socialnav_lib.core.stats import interval_sign
from socialnav_lib.experiments.clustering import ORDERS
from socialnav_lib.experiments.gfae_study import TSNE_FORMAT
from socialnav_lib.report.common import field, interval_text, not_run, num, signed, typed

TSNE_TEST_NAMES = {"cross_n_knn": "Cross-N k-NN accuracy", "silhouette": "Silhouette"}
"""The clustering tests of ``tsne.json`` (``clustering.TESTS``) as printed."""
TSNE_VIEW_NAMES = {"full": "full space", "tsne2d": "2-D t-SNE map"}
"""The views of the tests (``clustering.VIEWS``) as printed."""


def tsne_section(results: Mapping) -> str:
    """Fig. 5 made numbers: silhouette and k-NN scenario accuracy in the raw and GFAE spaces,
    then the clustering tests that can fail (:func:`tsne_tests_table`) that claim 4 follows."""
    head = "## t-SNE (Fig. 5)\n\n"
    if TSNE.FILE not in results:
        return head + not_run(TSNE.FILE, TSNE.STAGE)
    r = typed(results, TSNE)
    lines = [
        "The paper shows this only as a picture (states cluster by scenario in the GFAE space, "
        "not in the raw space). Scores of the scenario labels in each space (not of the 2-D "
        "t-SNE map):\n",
        "| Space | Silhouette | k-NN scenario accuracy | Chance (majority class) |",
        "|:---|---:|---:|---:|",
    ]
    for key, name in (("raw", "Raw padded states"), ("gfae", "GFAE embedding z")):
        s = getattr(r, key)
        vals = [float(field(s, k, f"tsne.json: {key}")) for k in ("silhouette", "knn_accuracy")]
        chance = float(field(s, "chance", f"tsne.json: {key}"))
        lines.append(f"| {name} | {vals[0]:.3f} | {vals[1]:.3f} | {chance:.3f} |")
    out = [head + "\n".join(lines) + "\n", "\n### Clustering tests that can fail (claim 4)\n\n"]
    problem = tsne_tests_problem(results)
    if problem is not None:
        return "".join(out) + problem
    tests = r.tests
    out.append(
        "Both scores above saturate: the sub-scenario layouts are nearly fixed and the "
        "pedestrian slots keep their roles across crowd sizes. Here a state's k nearest "
        f"neighbours (k = {tests.get('k', '?')}) come only from demonstrations of another "
        "crowd size N (cross-N k-NN accuracy), and the pedestrian slots are also shuffled once "
        "per demonstration (what a tracker's ids would give; the GFAE is fed that order). "
        f"{tests.get('n_states', '?')} states of {tests.get('n_demos', '?')} demonstrations; "
        "a score is the mean over the states (the GFAE's also over its runs: "
        f"{tests.get('runs', {}).get('full', '?')} in the full space, "
        f"{tests.get('runs', {}).get('tsne2d', '?')} on the 2-D map, whose t-SNE takes tens "
        "of seconds); [bootstrap 95 % interval] resampling whole demonstrations (and the "
        "GFAE's runs), the same demonstrations for both spaces. Chance (majority class): "
        f"{num(tests.get('chance')):.3f}. Difference: `stats.interval_sign` of GFAE − raw "
        "(no difference where the interval holds 0).\n\n"
    )
    out.append(tsne_tests_table(tests))
    return "".join(out)


def tsne_tests_problem(results: Mapping) -> str | None:
    """Why ``tsne.json`` has no clustering tests, as a markdown line (missing, or format 1,
    older than the tests); None when it has them. ValueError for an unknown format."""
    if TSNE.FILE not in results:
        return not_run(TSNE.FILE, TSNE.STAGE)
    obj = typed(results, TSNE)
    fmt = obj.get("format", 1)
    if fmt == TSNE_FORMAT:
        obj.require("tests")
        return None
    if fmt == 1:
        return (
            "*Not run yet*: `data/results/tsne.json` is format 1, older than the clustering "
            f"tests (format {TSNE_FORMAT}); rerun the stage `embeddings_tsne`.\n"
        )
    raise ValueError(f"tsne.json: format: expected 1 or {TSNE_FORMAT}, got {fmt!r}")


def tsne_test_cells(tests: Mapping) -> dict[tuple[str, str, str], dict]:
    """{(test, view, order): cell} of ``tsne.json``'s ``tests.scores``, every test, view and
    order present, each cell with ``raw``, ``gfae`` and ``difference``, each with a ``value``
    and a two-number ``interval``; ValueError naming the missing field."""
    scores = field(tests, "scores", "tsne.json: tests")
    out = {}
    for test in TSNE_TEST_NAMES:
        for view in TSNE_VIEW_NAMES:
            for order in ORDERS:
                where = f"tsne.json: tests.scores.{test}.{view}"
                cell = field(field(field(scores, test, where), view, where), order, where)
                for part in ("raw", "gfae", "difference"):
                    score = field(cell, part, f"{where}.{order}")
                    field(score, "value", f"{where}.{order}.{part}")
                    if len(field(score, "interval", f"{where}.{order}.{part}")) != 2:
                        raise ValueError(f"{where}.{order}.{part}.interval: expected [lo, hi]")
                out[(test, view, order)] = cell
    return out


def _with_interval(score: Mapping) -> str:
    return f"{num(score['value']):.3f}{interval_text(score['interval'], 3)}"


def tsne_tests_table(tests: Mapping) -> str:
    """Markdown table of the clustering tests (``clustering.clustering_tests``): per test,
    view and slot order, the raw and the GFAE score and GFAE − raw, each with its bootstrap
    interval, the GFAE's per-run scores, and ``stats.interval_sign`` of the difference."""
    lines = [
        "| Test | View | Slots | Raw | GFAE | GFAE per run | GFAE − raw | Difference |",
        "|:---|:---|:---|---:|---:|:---|---:|:---|",
    ]
    for (test, view, order), cell in tsne_test_cells(tests).items():
        runs = ", ".join(f"{num(x):.3f}" for x in cell["gfae"].get("runs", []))
        diff = cell["difference"]
        lo, hi = (signed(num(x), 3) for x in diff["interval"])
        sign = interval_sign(diff["interval"])
        lines.append(
            f"| {TSNE_TEST_NAMES[test]} | {TSNE_VIEW_NAMES[view]} | {order} | "
            f"{_with_interval(cell['raw'])} | {_with_interval(cell['gfae'])} | {runs} | "
            f"{signed(num(diff['value']), 3)} [{lo}, {hi}] | "
            f"{sign if sign == 'no difference' else 'GFAE ' + sign} |"
        )
    return "\n".join(lines) + "\n"


TSNE_SPACES = {
    "raw": "Raw padded states (full-dim)",
    "gfae": "GFAE z (full-dim)",
    "raw_tsne2d": "Raw states, 2-D t-SNE",
    "gfae_tsne2d": "GFAE z, 2-D t-SNE",
}
"""The spaces of ``tsne.json`` (``embeddings.tsne_analysis``) and their names in
:func:`tsne_table`."""


def tsne_table(scores: TSNE | Mapping) -> str:
    """Markdown table of ``tsne.json`` (``embeddings.tsne_analysis``'s scores; the file or its
    JSON object): silhouette,
    k-NN scenario accuracy (with folds over states and over demonstrations) and chance, in the
    full-dimensional and the 2-D t-SNE spaces; ``n/a`` for a NaN score."""
    lines = [
        "| Space | Silhouette | k-NN scenario accuracy | k-NN, other demos only | Chance |",
        "|:---|---:|---:|---:|---:|",
    ]
    scores = TSNE.partial(scores)
    for key, name in TSNE_SPACES.items():
        s = getattr(scores, key)
        cells = [s["silhouette"], s["knn_accuracy"], s["knn_accuracy_by_demo"], s["chance"]]
        lines.append(f"| {name} | " + " | ".join(_score(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def _score(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{x:.3f}"
