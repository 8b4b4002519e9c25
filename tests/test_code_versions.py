"""code_versions: a version per artefact kind, and the fingerprint that says when to bump it."""

from __future__ import annotations

import pytest

from socialnav_lib.core import code_versions as cv
from socialnav_lib.core.artefacts import ArtefactStore
from socialnav_lib.experiments import crowd_scaling, sim_eval, training
from socialnav_lib.experiments import gfae_study as embeddings
from socialnav_lib.experiments import real_world as real_world_experiment
from socialnav_lib.real_world import store as real_world_windows


def test_every_artefact_stage_has_a_version_and_nothing_else_does():
    stages = {
        training.TRAIN_KIND,
        sim_eval.EVAL_KIND,
        embeddings.GRAPHS_KIND,
        embeddings.ABLATION_KIND,
        crowd_scaling.KIND,
        real_world_windows.WINDOWS_KIND,
        real_world_experiment.GFAE_KIND,
        real_world_experiment.TRAIN_KIND,
        real_world_experiment.EVAL_KIND,
    }
    assert set(cv.CODE_VERSIONS) == stages
    assert all(isinstance(v, int) and v >= 1 for v, _ in cv.CODE_VERSIONS.values())


def test_the_recorded_fingerprints_match_the_code():
    if cv.recorded_python() != cv.python_version():  # ast.dump differs between Pythons
        pytest.skip(f"{cv.FILE.name} was taken with Python {cv.recorded_python()}")
    stale = cv.stale(cv.read_recorded(), cv.current())
    assert not stale, (
        "the code of these artefact kinds changed since code_versions.json was written:\n  "
        + "\n  ".join(stale)
        + "\nBump the artefact kind's version in socialnav_lib/core/code_versions.py if what it computes "
        "changed, then run `python -m socialnav_lib.core.code_versions --update` (if it computes "
        'the same: `... --update --same-results "reason"`).'
    )


def test_the_store_keys_with_the_stage_version(tmp_path, monkeypatch):
    store = ArtefactStore(tmp_path)
    before = store.key(training.TRAIN_KIND, {"a": 1})
    version, modules = cv.CODE_VERSIONS[training.TRAIN_KIND]
    monkeypatch.setitem(cv.CODE_VERSIONS, training.TRAIN_KIND, (version + 1, modules))
    assert store.key(training.TRAIN_KIND, {"a": 1}) != before
    with pytest.raises(ValueError, match="artefact kind 'no_such_stage': no code version"):
        store.entry("no_such_stage", {"a": 1})


SOURCE = '''"""Module docstring."""
X = 1
"""Attribute docstring."""


def f(a):
    """Docstring."""
    # a comment
    return a + X
'''


def test_docstrings_comments_and_layout_do_not_count_but_code_does():
    same = SOURCE.replace('"""Docstring."""', '"""Another docstring,\n    on two lines."""')
    same = same.replace("# a comment", "# another comment").replace("a + X", "a+X")
    same = same.replace('"""Attribute docstring."""\n', "")
    assert cv.normalised(same) == cv.normalised(SOURCE)
    assert cv.normalised(SOURCE.replace("a + X", "a - X")) != cv.normalised(SOURCE)
    only_doc = 'def g():\n    """Only a docstring."""\n'
    assert cv.normalised(only_doc) == cv.normalised("def g():\n    pass\n")


def _package(root, helper_body: str):
    pkg = root / cv.PACKAGE
    (pkg / "sub").mkdir(parents=True, exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "entry.py").write_text(
        '"""Entry."""\nimport numpy\n\n\ndef run():\n'
        "    from socialnav_lib.sub import helper\n\n    return helper.h()\n"
    )
    (pkg / "sub" / "helper.py").write_text(helper_body)
    (pkg / "other.py").write_text("Y = 2\n")
    return pkg


def test_the_fingerprint_follows_imports_transitively(tmp_path):
    pkg = _package(tmp_path, '"""Helper."""\n\n\ndef h():\n    return 1\n')
    assert cv.closure(["socialnav_lib.entry"], pkg) == [
        "socialnav_lib",
        "socialnav_lib.entry",
        "socialnav_lib.sub",
        "socialnav_lib.sub.helper",
    ]
    before = cv.fingerprint(["socialnav_lib.entry"], pkg)
    _package(tmp_path, '"""Helper, documented otherwise."""\n\n\ndef h():\n    return 1  # one\n')
    assert cv.fingerprint(["socialnav_lib.entry"], pkg) == before
    (pkg / "other.py").write_text("Y = 3\n")  # not imported by the entry
    assert cv.fingerprint(["socialnav_lib.entry"], pkg) == before
    _package(tmp_path, '"""Helper."""\n\n\ndef h():\n    return 2\n')
    assert cv.fingerprint(["socialnav_lib.entry"], pkg) != before
    with pytest.raises(ValueError, match="socialnav_lib.missing"):
        cv.fingerprint(["socialnav_lib.missing"], pkg)


def test_an_update_under_an_unchanged_version_needs_a_reason(tmp_path):
    old = {"s": {"version": 1, "modules": ["m"], "fingerprint": "sha256:a", "same_results": []}}
    changed = {"s": {"version": 1, "modules": ["m"], "fingerprint": "sha256:b"}}
    assert cv.stale(old, changed) and not cv.stale(old, old)
    with pytest.raises(ValueError, match=r"\['s'\].*bump their versions.*--same-results"):
        cv.updated(old, changed)
    kept = cv.updated(old, changed, same_results="renamed a variable")
    assert kept["s"]["fingerprint"] == "sha256:b"
    assert kept["s"]["same_results"] == ["renamed a variable"]
    bumped = {"s": {"version": 2, "modules": ["m"], "fingerprint": "sha256:b"}}
    assert cv.updated(kept, bumped)["s"]["same_results"] == []  # a new version starts afresh
    assert cv.updated(kept, kept)["s"]["same_results"] == ["renamed a variable"]
    path = tmp_path / "code_versions.json"
    cv.write(kept, path)
    assert cv.read_recorded(path) == kept


def test_the_update_command_refuses_without_a_reason(tmp_path, monkeypatch, capsys):
    path = tmp_path / "code_versions.json"
    monkeypatch.setattr(cv, "FILE", path)
    small = {"gfae_graphs": (1, ("socialnav_lib.core.seeding",))}
    monkeypatch.setattr(cv, "CODE_VERSIONS", small)
    assert cv.main(["--update"]) == 0 and cv.main([]) == 0  # first record, then up to date
    recorded = cv.read_recorded(path)
    recorded["gfae_graphs"]["fingerprint"] = "sha256:old"
    cv.write(recorded, path)
    assert cv.main([]) == 1 and "gfae_graphs" in capsys.readouterr().out
    assert cv.main(["--update"]) == 2 and "refused" in capsys.readouterr().err
    assert cv.read_recorded(path)["gfae_graphs"]["fingerprint"] == "sha256:old"
    assert cv.main(["--update", "--same-results", "only a rename"]) == 0
    assert cv.read_recorded(path)["gfae_graphs"]["same_results"] == ["only a rename"]
