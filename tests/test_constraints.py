"""constraints.txt, the exact versions the nox sessions install, against the versions that
computed the committed results (data/results/environment.json)."""

from __future__ import annotations

import json
import re

from socialnav_lib.core.layout import REPOSITORY, Layout

CONSTRAINTS = REPOSITORY / "constraints.txt"


def pinned() -> dict[str, str]:
    """{normalised package name: version} of every ``name==version`` line."""
    out = {}
    for line in CONSTRAINTS.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            out[re.sub(r"[-_.]+", "-", name).lower()] = version
    return out


def test_every_library_of_the_committed_results_is_pinned_at_its_version():
    env = json.loads(Layout(REPOSITORY).results("environment.json").read_text())
    versions = pinned()
    for name, version in env["libraries"].items():
        if version is not None:  # torch's local label (+cpu) names the build, not the release
            assert versions[re.sub(r"[-_.]+", "-", name).lower()] == version.split("+")[0], name


def test_the_sessions_install_from_the_constraints_and_the_pins_are_exact():
    assert '"-c", CONSTRAINTS' in (REPOSITORY / "noxfile.py").read_text()
    assert all(re.fullmatch(r"[0-9][0-9A-Za-z.]*", v) for v in pinned().values())
