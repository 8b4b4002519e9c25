"""The section "Robustness to float-level noise": the results beside those of one run of the same
command and seed under a float-level perturbation, so that a verdict or a pick that rests on a
near-tie is named rather than hidden by the CPU pin.

The perturbation (:data:`PERTURBATION`) is ATen at its AVX-512 kernels with the rest of the pin
held (``SOCIALNAV_ATEN_CAPABILITY=avx512``): the kernels that the host of this project's runs
picks by itself, which round differently from AVX2. Its results are committed under
``data/robustness/<perturbation>/data/results`` (``Layout.robustness``).
"""

from __future__ import annotations

from collections.abc import Mapping

from socialnav_lib.core.result_checks import compare_results
from socialnav_lib.core.results import Choices
from socialnav_lib.core.stats import summarise
from socialnav_lib.report.claims import evaluate_claims
from socialnav_lib.report.common import not_run, ordered, typed
from socialnav_lib.report.format import PaperTable, format_cell
from socialnav_lib.report.table1 import sim_runs

PERTURBATION = "aten_avx512"
"""The folder name of the perturbed run under ``data/robustness/``."""
PERTURBATION_TEXT = (
    "torch's own kernels (ATen) at AVX-512 instead of AVX2, every other library held by the pin "
    "(`SOCIALNAV_ATEN_CAPABILITY=avx512 nox -s replicate -- --out-dir DIR` on a CPU with AVX-512)"
)
"""The perturbation in words, with the command that reruns it."""


def _verdicts(verdicts) -> dict[int, str]:
    return {v.claim: v.verdict for v in verdicts}


def _mark(same: bool) -> str:
    return "same" if same else "**changed**"


def robustness_section(
    results: Mapping,
    perturbed: Mapping | None,
    verdicts: list,
    paper: Mapping[str, PaperTable],
    folders: tuple,
) -> str:
    """The section from the pinned ``results`` with their claims' ``verdicts``, the
    ``perturbed`` results (None: not run), the paper's tables (``paper``) and the two output
    folders (pinned, perturbed) whose results files are compared."""
    head = "## Robustness to float-level noise\n\n"
    if perturbed is None:
        return head + (
            f"*Not run yet*: no results under `data/robustness/{PERTURBATION}/data/results/`, "
            f"the results of a run with {PERTURBATION_TEXT}, copied there.\n"
        )
    pinned, other = _verdicts(verdicts), _verdicts(evaluate_claims(perturbed, paper))
    diffs = compare_results(*folders)
    return "".join(
        [
            head,
            "The same command and root seed, run once more with one float-level perturbation: "
            f"{PERTURBATION_TEXT}. Every number below comes from the two runs' results files; a "
            "verdict, pick or row that changes rests on differences of the size of float "
            "rounding, amplified by training and closed-loop navigation.\n\n",
            _summary(results, perturbed, pinned, other),
            f"Results files that differ: {len(diffs)} "
            f"({', '.join(d.split(':', 1)[0] for d in diffs) or 'none'}).\n\n",
            "| Claim | Pinned (the results above) | Perturbed | |\n|:---|:---|:---|:---|\n",
            *(
                f"| {c} | {pinned[c]} | {other.get(c, '—')} | {_mark(pinned[c] == other.get(c))} |\n"
                for c in sorted(pinned)
            ),
            _picks(results, perturbed),
            _table_i(results, perturbed, paper["table_I"]),
        ]
    )


def _summary(results: Mapping, perturbed: Mapping, pinned: dict, other: dict) -> str:
    """One line: how many claims' verdicts and validation picks the perturbation changed."""
    a, b = typed(results, Choices), typed(perturbed, Choices)
    picks = [] if a is None or b is None else sorted(set(a.picked) & set(b.picked))
    moved = [m for m in picks if a.picked[m].get("label") != b.picked[m].get("label")]
    verdicts = [c for c in pinned if pinned[c] != other.get(c)]
    return (
        f"Changed by the perturbation: {len(verdicts)} of {len(pinned)} claims' verdicts"
        f"{' (claim ' + ', '.join(map(str, verdicts)) + ')' if verdicts else ''}; "
        f"{len(moved)} of {len(picks)} picks of the validation study"
        f"{' (' + ', '.join(moved) + ')' if moved else ''}. A changed pick trains another "
        "model, so its Table I row changes with it.\n\n"
    )


def _picks(results: Mapping, perturbed: Mapping) -> str:
    a, b = typed(results, Choices), typed(perturbed, Choices)
    if a is None or b is None:
        return "\n" + not_run(Choices.FILE, Choices.STAGE)
    lines = [
        "\nThe validation study's picks:\n\n",
        "| Method | Pinned | Perturbed | |\n|:---|:---|:---|:---|\n",
    ]
    for m in ordered(set(a.picked) | set(b.picked)):
        x, y = (s.picked.get(m, {}).get("label", "—") for s in (a, b))
        lines.append(f"| {m} | {x} | {y} | {_mark(x == y)} |\n")
    return "".join(lines)


def _table_i(results: Mapping, perturbed: Mapping, paper: PaperTable) -> str:
    a, b = sim_runs(results), sim_runs(perturbed)
    if a is None or b is None:
        return "\n" + not_run("sim_eval.json")
    lines = [
        "\nTable I, the paper's rows (mean ± std over runs):\n\n",
        "| Method | Metric | Pinned | Perturbed | Perturbed − pinned |\n"
        "|:---|:---|---:|---:|---:|\n",
    ]
    for r in paper.rows:
        for c in paper.columns:
            if c not in a.get(r, {}) or c not in b.get(r, {}):
                continue
            d = paper.digits[c]
            x, y = summarise(a[r][c]), summarise(b[r][c])
            lines.append(
                f"| {paper.row_names[r]} | {paper.column_names[c]} | {format_cell(*x, d)} | "
                f"{format_cell(*y, d)} | {y[0] - x[0]:+.{d}f} |\n"
            )
    return "".join(lines)
