"""``paper_results.md``: the paper's numbers and ours side by side, with a verdict on each claim.

``python -m socialnav_lib.report [--out-dir DIR] [--check]``

The report is built only from ``DIR/data/results/*.json`` (written by the stages), the figures
present under ``DIR/figures/``, the paper's hand-typed numbers (``paper_reference.json``) and
the deviations table of docs/protocol.md (:func:`load_deviations`), so it is deterministic: the
same results give the same bytes (no clock, sorted keys). A missing results file makes its
section say "not run yet" and its claims "not tested yet". With ``--check`` nothing is written;
the exit status is 1 (with a unified diff summary) when the committed ``paper_results.md``
differs from what the results give, and 2 (with one line naming the file and the field) when a
results file is invalid or the folder mixes the results of two profiles or root seeds
(``folder_profile``), the same status as any run without ``--check`` on such results.

One module per section or table: :mod:`~socialnav_lib.report.table1` (Table I and the training),
:mod:`~socialnav_lib.report.table2` (Table II), :mod:`~socialnav_lib.report.tsne` (Fig. 5 made
numbers), :mod:`~socialnav_lib.report.table3` (Table III), :mod:`~socialnav_lib.report.studies`
(choices, open loop, fit), :mod:`~socialnav_lib.report.crowd` (crowd size, with its verdicts),
:mod:`~socialnav_lib.report.validity` (which metrics tell good from bad) and
:mod:`~socialnav_lib.report.claims` (the claims' verdicts and their decision rules), on the
shared helpers of :mod:`~socialnav_lib.report.common` and the formatting of
:mod:`~socialnav_lib.report.format`.
"""

from __future__ import annotations

import argparse
import difflib
import json
import sys
from pathlib import Path

from socialnav_lib.core.artefacts import read_json_object
from socialnav_lib.core.atomic import write_text
from socialnav_lib.core.layout import REPOSITORY, Layout
from socialnav_lib.core.result_checks import check_known_fields, check_values
from socialnav_lib.core.results import Environment, Results, kind_of
from socialnav_lib.experiments.folder_profile import mismatches
from socialnav_lib.report.claims import (
    VERDICTS_BEFORE,
    claims_section,
    evaluate_claims,
    load_verdicts_before,
    verdicts_json,
)
from socialnav_lib.report.common import not_run
from socialnav_lib.report.crowd import crowd_scaling_section
from socialnav_lib.report.format import PAPER_REFERENCE, load_paper_reference
from socialnav_lib.report.robustness import PERTURBATION, robustness_section
from socialnav_lib.report.studies import choices_section, fit_section, open_loop_section
from socialnav_lib.report.table1 import table_i_section, training_section
from socialnav_lib.report.table2 import table_ii_section
from socialnav_lib.report.table3 import table_iii_section
from socialnav_lib.report.tsne import tsne_section
from socialnav_lib.report.validity import metric_validity_section
from socialnav_lib.stages import STAGES

FIGURES = (
    ("scenarios.png", "Fig. 2: the four scenarios"),
    ("snapshots_ge_cnmp.png", "Fig. 3: snapshots of one GE+CNMP episode per scenario"),
    ("tsne_raw_vs_gfae.png", "Fig. 5: t-SNE of the raw crowd states and of the GFAE embeddings"),
    (
        "real_world_samples_navwareset.png",
        "Fig. 6 (NavWareSet): test windows, Ground Truth and each method's replay",
    ),
    (
        "real_world_samples_eth_ucy.png",
        "Fig. 6 (ETH/UCY): test windows, Ground Truth and each method's replay",
    ),
    ("demonstrations.png", "Ours: the demonstrations' robot paths per scenario and crowd size"),
    ("crowd_scaling.png", "Ours: Table I's models (trained on N ≤ 7) against crowd size"),
    (
        "crowd_scaling_retrained.png",
        "Ours: the models retrained with N_max = 30 slots, against crowd size",
    ),
    ("gfae_mse_by_n.png", "Ours: GFAE reconstruction error against crowd size"),
    (
        "cost_scaling.png",
        "Ours: cost of the simulator, the GFAE embedding and planning against size "
        "(benchmarks/bench_scaling.py)",
    ),
)
"""Figure file (in ``Layout.figures``) -> its caption: the paper figure it corresponds to and
what it shows; every caption differs from the others."""
ANIMATIONS = (
    ("demonstrations_scenario", "a demonstration of scenario {s}"),
    ("ge_cnmp_scenario", "a GE+CNMP episode of scenario {s} (the episode of Fig. 3)"),
)
"""Animated figures (``<prefix><scenario>.gif``) -> what each shows; linked under Figures."""
PROTOCOL = REPOSITORY / "docs" / "protocol.md"
"""The protocol, whose section :data:`DEVIATIONS_HEADING` holds the deviations table."""
DEVIATIONS_HEADING = "## Deviations from the paper"
"""The heading of the protocol's section whose table (paper | here | why) is every deviation."""


def load_deviations(path: str | Path = PROTOCOL) -> tuple[tuple[str, str, str], ...]:
    """The rows (paper, here, why) of the table in the section :data:`DEVIATIONS_HEADING` of
    ``path`` (docs/protocol.md), in order; ValueError naming the file when the section, its
    table or a row's three cells are missing."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    if DEVIATIONS_HEADING not in lines:
        raise ValueError(f"{path}: no section {DEVIATIONS_HEADING!r}")
    section = lines[lines.index(DEVIATIONS_HEADING) + 1 :]
    section = section[: next((i for i, s in enumerate(section) if s.startswith("## ")), None)]
    table = [s for s in section if s.startswith("|")]
    if table[:2] != ["| paper | here | why |", "|---|---|---|"]:
        raise ValueError(f"{path}: {DEVIATIONS_HEADING}: expected a table | paper | here | why |")
    rows = [tuple(c.strip() for c in s.strip().strip("|").split("|")) for s in table[2:]]
    for row in rows:
        if len(row) != 3 or not all(row):
            raise ValueError(f"{path}: {DEVIATIONS_HEADING}: expected 3 cells, got {row!r}")
    return tuple(rows)


def load_results(out_dir: str | Path) -> dict[str, Results | dict]:
    """Every ``out_dir/data/results/*.json`` as {file name: its class of ``core.results``, read
    by ``Results.partial`` (a field it lacks is a ValueError where a section reads it)}, sorted
    by name; a file of no class (``timings_<profile>.json``) as its parsed object. ValueError
    naming the file (and the field) when one is not a JSON object, holds a key its class does
    not know, a value of the wrong type or one the report cannot render
    (``result_checks.check_values``), or when the folder mixes profiles
    (:func:`check_one_profile`)."""
    folder = Layout(out_dir).results_dir
    parsed = {}
    for path in sorted(folder.glob("*.json")):
        parsed[path.name] = read_json_object(path)
        check_known_fields(path.name, parsed[path.name])
        check_values(path.name, parsed[path.name])
    check_one_profile(out_dir, parsed)
    return {
        name: obj if kind_of(name) is None else kind_of(name).partial(obj, name)
        for name, obj in parsed.items()
    }


def check_one_profile(out_dir: str | Path, results: dict[str, dict]) -> None:
    """ValueError naming the files when ``results`` (of ``out_dir``, {file name: parsed
    object}) come from another profile or root seed than the one ``environment.json`` names
    (``default``, 0 when it is absent): the report never prints one profile's name over
    another's tables."""
    env = results.get(Environment.FILE)
    if env is not None:
        env = Environment.from_json(env)
    profile, seed = (env.profile, env.seed) if env else ("default", 0)
    problems = mismatches(results, profile, seed)
    if problems:
        named = "environment.json" if env else "no environment.json, so assumed"
        raise ValueError(
            f"{Layout(out_dir).results_dir} mixes the results of two profiles or seeds "
            f"({named}: profile {profile}, seed {seed}): {'; '.join(problems)}. Rerun those "
            f"stages with --profile {profile} --seed {seed} into this folder, or run each "
            "profile into its own folder (python -m socialnav_lib.pipeline --out-dir DIR)"
        )


def _profile(results: dict) -> str | None:
    env = results.get(Environment.FILE)
    return None if env is None else str(env.profile)


def _intro(results: dict) -> str:
    profile = _profile(results) or "default"
    flag = "" if profile == "default" else f" -- --profile {profile}"
    return (
        "# Paper results: Trajectory Learning with Graph Representations for Social Robot "
        "Navigation\n\n"
        "A replication of Kartal, Kilic, Yildirim and Ugur: the paper's tables regenerated by "
        "this project's pipeline, its numbers and ours side by side, and a verdict on each of "
        "the paper's claims with the rule it follows. Every number below is written by "
        "`socialnav_lib.report` from `data/results/*.json` and the paper's own numbers "
        "(`socialnav_lib/report/paper_reference.json`); the only hand-typed numbers are the paper's.\n\n"
        "## How to reproduce\n\n"
        f"```bash\npip install nox && nox -s replicate{flag}   # fetches the real-world data first\n"
        "nox -s report -- --check   # fails if this file differs from what the results give\n"
        "```\n\nA whole run of the default profile ends by saying whether its results are "
        "identical to the committed ones (README, Reproducibility).\n\n"
        f"Profile of these results: `{profile}`"
        f"{'' if _profile(results) else ' (assumed; environment.json not run yet)'}.\n"
    )


def _environment(results: dict) -> str:
    head = "## Environment\n\n"
    env = results.get(Environment.FILE)
    if env is None:
        return head + not_run(Environment.FILE)
    lines = ["| Item | Value |", "|:---|:---|"]
    for key in ("python", "platform", "cpu", "cores", "profile", "seed"):
        lines.append(f"| {key} | {env.get(key, '—')} |")
    for name, version in sorted(env.get("libraries", {}).items()):
        lines.append(f"| {name} | {'not installed' if version is None else version} |")
    kernels = env.get("cpu_kernels")
    if kernels is None:
        lines.append("| CPU kernels | not recorded (a run from before the CPU pin) |")
    else:
        numpy_on = kernels["numpy_dispatch"]
        lines.append(f"| CPU kernels: ATen | {kernels['aten_capability']} |")
        lines.append(
            f"| CPU kernels: numpy dispatch | {', '.join(numpy_on) if numpy_on else '—'} |"
        )
        pinned = [f"`{k}={v}`" for k, v in sorted(kernels["variables"].items()) if v is not None]
        lines.append(f"| CPU pin (README, Reproducibility) | {' '.join(pinned) or 'off'} |")
    return head + "\n".join(lines) + "\n"


def _figures(out_dir: Path) -> str:
    figures = Layout(out_dir).figures
    captions = dict(FIGURES)
    shown = [(name, c) for name, c in FIGURES if (figures / name).is_file()]
    shown += [  # a figure with no caption yet: its file name says what it shows
        (path.name, f"Ours: {path.stem.replace('_', ' ')}")
        for path in sorted(figures.glob("*.png"))
        if path.name not in captions
    ]
    lines = [f"- {c}: `figures/{name}`\n\n  ![{c}](figures/{name})\n" for name, c in shown]
    gifs = [
        f"  - {what.format(s=path.stem.removeprefix(prefix))}: "
        f"[figures/{path.name}](figures/{path.name})"
        for prefix, what in ANIMATIONS
        for path in sorted(figures.glob(f"{prefix}*.gif"))
    ]
    if gifs:
        lines.append("- Animations (GIF):\n\n" + "\n".join(gifs) + "\n")
    body = "\n".join(lines) if lines else "*Not run yet*: no figures under `figures/`.\n"
    return "## Figures\n\n" + body


def _deviations(results: dict, protocol: str | Path) -> str:
    """The Deviations section: the protocol's table (:func:`load_deviations`), then the
    deviations the stages report in their results files."""
    lines = ["## Deviations\n", "| paper | here | why |", "|---|---|---|"]
    lines += [f"| {p} | {h} | {w} |" for p, h, w in load_deviations(protocol)]
    extra = [(name, d) for name, r in results.items() for d in r.get("deviations", [])]
    if extra:
        lines.append("\nReported by the stages:\n")
        lines += [f"- `{name}`: {d}" for name, d in extra]
    return "\n".join(lines) + "\n"


def _wall_time(results: dict) -> str:
    head = (
        "## Wall time\n\n"
        "Each stage's time in the latest call of the pipeline. A call that finds a stage's "
        "artefacts in the cache (a resumed or repeated run) takes less than a run from an empty "
        "cache, so the total is the time from an empty cache only when every stage computed "
        "everything it reports.\n\n"
    )
    profile = _profile(results)
    names = (
        [f"timings_{profile}.json"]
        if profile
        else sorted(n for n in results if n.startswith("timings_"))
    )
    out = []
    for name in names:
        if name not in results:
            out.append(not_run(name))
            continue
        t = {k: float(v) for k, v in results[name].items() if k != "deviations"}
        stages = [s.name for s in STAGES]
        order = [s for s in stages if s in t] + sorted(set(t) - set(stages))
        lines = [f"`{name}`:\n", "| Stage | Seconds | Minutes |", "|:---|---:|---:|"]
        lines += [f"| {s} | {t[s]:.1f} | {t[s] / 60:.1f} |" for s in order]
        lines += [f"| {s} | not run yet | — |" for s in stages if s not in t]
        total = sum(t.values())
        lines.append(f"| **total** | **{total:.1f}** | **{total / 60:.1f}** |")
        out.append("\n".join(lines) + "\n")
    return head + ("\n".join(out) if out else not_run("timings_<profile>.json"))


def build_report(
    out_dir: str | Path,
    reference: str | Path = PAPER_REFERENCE,
    before: str | Path = VERDICTS_BEFORE,
    protocol: str | Path = PROTOCOL,
) -> str:
    """The markdown of ``paper_results.md`` from ``out_dir/data/results/*.json``, the figures
    under ``out_dir/figures``, the paper's numbers in ``reference``, the earlier verdicts in
    ``before`` (if that file exists) and the deviations table of ``protocol``; deterministic.
    ValueError names the file and the field of invalid results, or the files of a folder that
    mixes profiles (:func:`check_one_profile`)."""
    out_dir = Path(out_dir)
    results = load_results(out_dir)
    paper = load_paper_reference(reference)
    params = json.loads(Path(reference).read_text()).get("param_counts", {}).get("approximate", {})
    verdicts = evaluate_claims(results, paper)
    perturbed_dir = Layout(out_dir).robustness(PERTURBATION).root
    perturbed = load_results(perturbed_dir) if Layout(perturbed_dir).results_dir.is_dir() else None
    sections = [
        _intro(results),
        _environment(results),
        choices_section(results),
        table_i_section(results, paper, params),
        open_loop_section(results),
        fit_section(results),
        crowd_scaling_section(results, paper),
        table_ii_section(results, paper),
        tsne_section(results),
        table_iii_section(results, paper),
        metric_validity_section(results),
        training_section(results),
        claims_section(verdicts, load_verdicts_before(before)),
        robustness_section(results, perturbed, verdicts, paper, (out_dir, perturbed_dir)),
        _figures(out_dir),
        _deviations(results, protocol),
        _wall_time(results),
    ]
    return "\n".join(s.rstrip("\n") + "\n" for s in sections)


def write_report(out_dir: str | Path, text: str) -> Path:
    """Write ``text`` to ``out_dir/paper_results.md`` atomically (temporary file + rename)."""
    return write_text(Layout(out_dir).report, text)


def check_report(out_dir: str | Path, text: str, max_lines: int = 40) -> tuple[bool, str]:
    """(whether ``out_dir/paper_results.md`` equals ``text``, a summary of the differences:
    counts of changed lines and the first ``max_lines`` lines of the unified diff)."""
    path = Layout(out_dir).report
    if not path.is_file():
        return False, f"{path} does not exist; run `python -m socialnav_lib.report` to write it"
    old = path.read_text(encoding="utf-8")
    if old == text:
        return True, f"{path} is up to date"
    diff = list(
        difflib.unified_diff(
            old.splitlines(), text.splitlines(), str(path), "from the results", lineterm=""
        )
    )
    added = sum(1 for d in diff if d.startswith("+") and not d.startswith("+++"))
    removed = sum(1 for d in diff if d.startswith("-") and not d.startswith("---"))
    shown = diff[:max_lines] + (
        [f"... ({len(diff) - max_lines} more diff lines)"] if len(diff) > max_lines else []
    )
    head = f"{path} differs from what the results give: {removed} line(s) -, {added} line(s) +"
    return False, "\n".join([head, *shown])


EXIT_DIFFERS = 1
"""``--check``: the committed report differs from what the results give."""
EXIT_INVALID = 2
"""A results file is invalid (the message names the file and the field) or the folder mixes
profiles or seeds; nothing is written."""


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: write the report, or with ``--check`` compare it."""
    parser = argparse.ArgumentParser(
        prog="python -m socialnav_lib.report",
        description="Write paper_results.md from the results files under DIR/data/results "
        "(the paper's numbers and ours side by side, a verdict on each claim), or with --check "
        "compare the committed one with what the results give.",
        epilog=f"Exit status: 0 written, or up to date (--check); {EXIT_DIFFERS} the report "
        f"differs from what the results give (--check); {EXIT_INVALID} invalid results (a "
        "results file with a wrong value, named with its field) or results of two profiles or "
        "seeds in one folder; nothing is written then.",
    )
    parser.add_argument(
        "--out-dir",
        default=".",
        type=Path,
        help="the output folder holding data/results/ and figures/ (default: the working "
        "directory, the project root)",
    )
    parser.add_argument("--check", action="store_true", help="compare, write nothing")
    parser.add_argument(
        "--save-verdicts",
        metavar="LABEL",
        help=f"record the claims' verdicts of these results as the earlier ones ({VERDICTS_BEFORE.name}; "
        "LABEL names the results, e.g. a commit), then write nothing else",
    )
    args = parser.parse_args(argv)
    found = Layout(args.out_dir).results_dir
    if not any(found.glob("*.json")):
        print(
            f"error: --out-dir {args.out_dir}: no results (*.json) under {found}", file=sys.stderr
        )
        return EXIT_INVALID
    try:
        if args.save_verdicts:
            verdicts = evaluate_claims(
                load_results(args.out_dir), load_paper_reference(PAPER_REFERENCE)
            )
        else:
            text = build_report(args.out_dir)
    except ValueError as exc:
        print(f"error: invalid results: {exc}", file=sys.stderr)
        return EXIT_INVALID
    if args.save_verdicts:
        data = verdicts_json(verdicts, args.save_verdicts)
        path = write_text(VERDICTS_BEFORE, json.dumps(data, indent=1, sort_keys=True) + "\n")
        print(f"[report] wrote {path}")
        return 0
    if args.check:
        same, summary = check_report(args.out_dir, text)
        print(summary)
        return 0 if same else EXIT_DIFFERS
    try:
        print(f"[report] wrote {write_report(args.out_dir, text)}")
    except OSError as exc:  # an unwritable folder
        print(f"error: --out-dir {args.out_dir}: cannot write the report ({exc})", file=sys.stderr)
        return EXIT_INVALID
    return 0


if __name__ == "__main__":
    sys.exit(main())
