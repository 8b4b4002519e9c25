"""The code version of every artefact kind, and the fingerprint that says when to bump it.

Every artefact key (``artefacts.ArtefactStore.key``) hashes its kind's version from
:data:`CODE_VERSIONS`, so a kind whose computation changed never reuses the artefacts of the
old code: bump its version and every artefact of that kind gets a new key.

To make a forgotten bump visible, ``code_versions.json`` records per kind its version and a
fingerprint of the code it runs (:func:`fingerprint`): the source of its entry modules and of
every module of ``socialnav_lib`` they import, transitively (imports found with ``ast``,
lazy ones inside functions included), each parsed and dumped without docstrings or other
string statements, so comments, docstrings and formatting do not count.
``tests/test_code_versions.py`` fails when a fingerprint differs from the recorded one. Then:

- if what the kind computes changed, bump its version here and run
  ``python -m socialnav_lib.core.code_versions --update``;
- if it did not (a refactor, a faster equal computation), run
  ``python -m socialnav_lib.core.code_versions --update --same-results "why"``: the reason is
  recorded in the file. Without ``--same-results`` the update refuses to record a new
  fingerprint under an unchanged version, so a change can never silently keep stale artefacts.

``ast.dump`` may differ between Python minor versions, so the file records the Python it was
taken with; under another the check is skipped and the command refuses.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import sys
from collections.abc import Mapping
from pathlib import Path

from socialnav_lib.core.atomic import write_json

PACKAGE = "socialnav_lib"
PACKAGE_DIR = Path(__file__).resolve().parent.parent
SELF = f"{PACKAGE}.core.code_versions"
"""This module: in no closure (see :func:`closure`)."""
FILE = Path(__file__).resolve().with_name("code_versions.json")
"""Where the fingerprints are recorded (part of the package)."""

CODE_VERSIONS: dict[str, tuple[int, tuple[str, ...]]] = {
    "gfae_graphs": (1, ("socialnav_lib.experiments.gfae_study",)),
    "gfae_ablation": (
        2,
        ("socialnav_lib.experiments.gfae_study", "socialnav_lib.methods.gfae.model"),
    ),
    "policies": (3, ("socialnav_lib.experiments.training",)),
    "sim_eval": (3, ("socialnav_lib.experiments.sim_eval",)),
    "crowd_demonstrator": (1, ("socialnav_lib.experiments.crowd_scaling",)),
    "real_world_windows": (1, ("socialnav_lib.real_world.store",)),
    "real_world_gfae": (
        2,
        ("socialnav_lib.experiments.real_world", "socialnav_lib.experiments.real_world_setup"),
    ),
    "real_world_policies": (
        3,
        ("socialnav_lib.experiments.real_world", "socialnav_lib.experiments.real_world_setup"),
    ),
    "real_world_eval": (
        3,
        ("socialnav_lib.experiments.real_world", "socialnav_lib.experiments.real_world_setup"),
    ),
}
"""{artefact kind: (code version, the modules that compute its artefacts)}. The kind names
are those of ``experiments.training.TRAIN_KIND``, ``experiments.sim_eval.EVAL_KIND``,
``experiments.gfae_study.GRAPHS_KIND`` / ``ABLATION_KIND``, ``experiments.crowd_scaling.KIND``,
``real_world.store.WINDOWS_KIND`` and ``experiments.real_world.*_KIND``."""


def version(kind: str) -> int:
    """The code version of ``kind``; ValueError naming it when it has none."""
    try:
        return CODE_VERSIONS[kind][0]
    except KeyError:
        raise ValueError(
            f"artefact kind {kind!r}: no code version (add it to CODE_VERSIONS in "
            f"{PACKAGE}/code_versions.py; known: {sorted(CODE_VERSIONS)})"
        ) from None


def module_file(module: str, package_dir: Path = PACKAGE_DIR) -> Path | None:
    """Source file of ``module`` (``socialnav_lib.x.y``) under ``package_dir``, or None when it
    is not a module of the package (e.g. a name imported from it)."""
    parts = module.split(".")
    if parts[0] != PACKAGE:
        return None
    base = package_dir.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _imports(tree: ast.AST, package_dir: Path) -> set[str]:
    """Modules of the package that ``tree`` imports anywhere (lazy imports included)."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            parts = name.split(".")  # `import a.b.c` imports a, a.b and a.b.c
            for i in range(1, len(parts) + 1):
                if module_file(".".join(parts[:i]), package_dir) is not None:
                    out.add(".".join(parts[:i]))
    return out


def normalised(source: str, where: str = "<source>") -> str:
    """``ast.dump`` of ``source`` without docstrings nor any other statement that is only a
    string (attribute docstrings): what the code does, not how it is commented or laid out."""
    tree = ast.parse(source, where)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if not isinstance(body, list):
            continue
        kept = [
            s
            for s in body
            if not (
                isinstance(s, ast.Expr)
                and isinstance(s.value, ast.Constant)
                and isinstance(s.value.value, str)
            )
        ]
        node.body = kept or [ast.Pass()]
    return ast.dump(tree, annotate_fields=False)


def closure(modules: tuple[str, ...] | list[str], package_dir: Path = PACKAGE_DIR) -> list[str]:
    """``modules`` and every module of the package they import, transitively, sorted; never
    this module (which ``artefacts`` imports for the versions: bumping one kind's version must
    not change the fingerprint of the others)."""
    seen: set[str] = {SELF}
    todo = list(modules)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = module_file(name, package_dir)
        if path is None:
            raise ValueError(f"module {name!r}: no source file under {package_dir.name}/")
        seen.add(name)
        todo.extend(_imports(ast.parse(path.read_text(), str(path)), package_dir) - seen)
    return sorted(seen - {SELF})


def fingerprint(
    modules: tuple[str, ...] | list[str],
    package_dir: Path = PACKAGE_DIR,
    memo: dict[str, str] | None = None,
) -> str:
    """SHA-256 over (name, :func:`normalised` source) of :func:`closure` of ``modules``
    (``memo``: {module: normalised source} shared between calls)."""
    memo = {} if memo is None else memo
    h = hashlib.sha256()
    for name in closure(modules, package_dir):
        if name not in memo:
            path = module_file(name, package_dir)
            memo[name] = normalised(path.read_text(), str(path))
        h.update(f"{name}\n{memo[name]}\n".encode())
    return "sha256:" + h.hexdigest()


def current(
    versions: Mapping[str, tuple[int, tuple[str, ...]]] = CODE_VERSIONS,
    package_dir: Path = PACKAGE_DIR,
) -> dict[str, dict]:
    """{kind: {"version", "modules", "fingerprint"}} of the code as it is now."""
    memo: dict[str, str] = {}
    return {
        kind: {
            "version": v,
            "modules": list(mods),
            "fingerprint": fingerprint(mods, package_dir, memo),
        }
        for kind, (v, mods) in sorted(versions.items())
    }


def read_recorded(path: Path = FILE) -> dict[str, dict]:
    """The recorded kinds of ``code_versions.json`` ({} when the file does not exist)."""
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())["kinds"]
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: expected a field 'kinds' ({exc})") from None


def stale(recorded: Mapping[str, dict], now: Mapping[str, dict]) -> list[str]:
    """What differs between the recorded and the current fingerprints, one line per kind."""
    out = []
    for kind in sorted(set(recorded) | set(now)):
        r, n = recorded.get(kind), now.get(kind)
        if r is None or n is None:
            out.append(f"{kind}: {'not recorded' if r is None else 'no longer a kind'}")
        elif (r.get("version"), r.get("fingerprint")) != (n["version"], n["fingerprint"]):
            out.append(
                f"{kind}: recorded version {r.get('version')} {str(r.get('fingerprint'))[:19]}, "
                f"now version {n['version']} {n['fingerprint'][:19]}"
            )
    return out


def updated(
    recorded: Mapping[str, dict], now: Mapping[str, dict], same_results: str | None = None
) -> dict[str, dict]:
    """The kinds to record: ``now``, where a kind whose fingerprint changed under the same
    version keeps the reasons given so far plus ``same_results``. ValueError names the kinds
    whose code changed under an unchanged version when no ``same_results`` reason is given."""
    out, refused = {}, []
    for kind, n in now.items():
        r = recorded.get(kind)
        entry = dict(n, same_results=[])
        if r is not None and r.get("version") == n["version"]:
            entry["same_results"] = list(r.get("same_results", []))
            if r.get("fingerprint") != n["fingerprint"]:
                if not same_results:
                    refused.append(kind)
                entry["same_results"].append(same_results)
        out[kind] = entry
    if refused:
        raise ValueError(
            f"code changed under an unchanged version for {refused}: bump their versions in "
            f"{PACKAGE}/code_versions.py if what they compute changed, else give "
            '--same-results "reason"'
        )
    return out


def python_version() -> str:
    """``major.minor`` of this Python: ``ast.dump`` may differ between minor versions, so a
    fingerprint is only comparable with one taken under the same."""
    return f"{sys.version_info.major}.{sys.version_info.minor}"


def recorded_python(path: Path = FILE) -> str | None:
    """The Python (``major.minor``) the fingerprints of ``path`` were taken with, or None."""
    try:
        return json.loads(path.read_text()).get("python")
    except (OSError, ValueError, AttributeError):
        return None


def write(kinds: Mapping[str, dict], path: Path = FILE) -> None:
    """Write ``code_versions.json`` atomically (with :func:`python_version`)."""
    write_json(path, {"python": python_version(), "kinds": dict(sorted(kinds.items()))})


def main(argv: list[str] | None = None) -> int:
    """``--check`` (default): exit 1 listing the stale kinds; ``--update``: record them."""
    parser = argparse.ArgumentParser(prog=f"python -m {PACKAGE}.code_versions")
    parser.add_argument("--update", action="store_true", help="record the current fingerprints")
    parser.add_argument(
        "--same-results",
        metavar="REASON",
        help="record a changed fingerprint under an unchanged version, for this reason",
    )
    args = parser.parse_args(argv)
    recorded, now = read_recorded(FILE), current(CODE_VERSIONS)
    if recorded and recorded_python(FILE) != python_version():
        print(
            f"{FILE.name}: taken with Python {recorded_python(FILE)}, this is "
            f"{python_version()}; fingerprints are not comparable (rerun under that Python)",
            file=sys.stderr,
        )
        return 2
    diff = stale(recorded, now)
    if not args.update:
        print("\n".join(diff) if diff else f"{FILE.name}: up to date")
        return 1 if diff else 0
    try:
        kinds = updated(recorded, now, args.same_results)
    except ValueError as exc:
        print(f"refused: {exc}", file=sys.stderr)
        return 2
    write(kinds, FILE)
    print(f"wrote {FILE} ({len(diff)} kind(s) changed)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
