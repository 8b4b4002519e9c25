"""The real-world data's pinned sources, the fetch that fills ``data/real_world/``, its checks.

The data live in the repository's ``data/real_world/`` (:data:`DEFAULT_DEST`, never committed),
filled by::

    python -m socialnav_lib.real_world fetch              # download from GitHub, pinned commits
    python -m socialnav_lib.real_world fetch --from DIR   # copy from a local copy of the data

Either way each file's SHA-256 is checked against ``sources.json`` (repository, commit, path and
checksum of every file, taken from the sources' READMEs) before it is written; the readers
(``readers``, ``navwareset_scenes``) check a file again before reading it (:func:`check_pinned`).
Every reader takes its data folder as an argument; only the fetch command has a default one.
The fetch needs the standard library only (its progress bar is tqdm's where tqdm is installed), so
that ``nox`` runs it before installing anything: a run that cannot have its data stops at once.
"""

from __future__ import annotations

import argparse
import json
import sys
import urllib.error
import urllib.request
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from socialnav_lib.core.atomic import sha256_bytes, sha256_file, write_bytes
from socialnav_lib.core.layout import REPOSITORY, Layout

DEFAULT_DEST = Layout(REPOSITORY).real_world_data
"""The repository's real-world data folder, ``data/real_world`` under ``core.layout.REPOSITORY``
(an absolute path, whatever the working directory; ignored by git): where the fetch command writes
unless ``--dest`` says otherwise, and the folder the real-world stage reads."""
FETCH_COMMAND = "python -m socialnav_lib.real_world fetch"
"""The command named by every error about missing real-world data (it downloads; ``--from DIR``
copies from a local copy instead)."""
SOURCES_FILE = Path(__file__).with_name("sources.json")
"""Pinned sources: repository, commit, path and SHA-256 of every file."""


class FetchError(RuntimeError):
    """A real-world file could not be obtained (no local folder and no network)."""


def missing_error(path: str | Path, what: str, root: str | Path) -> FileNotFoundError:
    """The error of a real-world file ``path`` (``what`` it is) that is not there: it names
    the data folder ``root`` it belongs to and the fetch command that fills that folder."""
    return FileNotFoundError(
        f"{path}: {what} not found; fill {root}/ first with: {FETCH_COMMAND} --dest {root} "
        "(it downloads the pinned files; add --from DIR to copy them from a local copy instead)"
    )


@dataclass(frozen=True)
class SourceFile:
    """One file of ``data/real_world`` and where it comes from (:data:`SOURCES_FILE`)."""

    path: str
    """Path relative to the data root."""
    repo: str
    """GitHub ``owner/name``."""
    commit: str
    """Pinned commit (40 hex digits)."""
    repo_path: str
    """Path inside the repository."""
    sha256: str
    """SHA-256 of the file's bytes (hex)."""
    size: int
    """File size [bytes]."""

    @property
    def url(self) -> str:
        """Raw download URL at the pinned commit."""
        return f"https://raw.githubusercontent.com/{self.repo}/{self.commit}/{self.repo_path}"


def load_sources(path: str | Path | None = None) -> list[SourceFile]:
    """The pinned source files listed in ``path`` (default :data:`SOURCES_FILE`)."""
    data = json.loads(Path(path or SOURCES_FILE).read_text(encoding="utf-8"))
    return [SourceFile(**entry) for entry in data["files"]]


def _check_digest(origin: str | Path, data: bytes, source: SourceFile) -> None:
    got = sha256_bytes(data)
    if got != source.sha256:
        raise ValueError(
            f"{origin}: SHA-256 {got} does not match the pinned {source.sha256} of "
            f"{source.repo}@{source.commit[:12]}:{source.repo_path}; "
            "the file is not the published one"
        )


def check_pinned(root: str | Path, rel: str, sources: dict[str, SourceFile] | None = None) -> None:
    """Check that ``root/rel`` has the SHA-256 pinned for ``rel`` (``sources``: path -> entry,
    default :func:`load_sources`); ValueError naming the file if it is not pinned or differs."""
    sources = sources if sources is not None else {s.path: s for s in load_sources()}
    if rel not in sources:
        raise ValueError(f"{rel}: no pinned checksum in {SOURCES_FILE.name}")
    path = Path(root) / rel
    _check_digest(path, path.read_bytes(), sources[rel])


def _download(url: str, timeout: float = 30.0) -> bytes:
    """The bytes at ``url`` (urllib; raises OSError / URLError on network failure)."""
    with urllib.request.urlopen(url, timeout=timeout) as response:  # noqa: S310 (https only)
        return response.read()


def fetch(
    dest: str | Path,
    source_dir: str | Path | None = None,
    *,
    progress: bool = True,
) -> list[Path]:
    """Fill ``dest`` with every pinned real-world file and verify its SHA-256.

    Files come from ``source_dir`` (the same layout) when given, else are
    downloaded from ``raw.githubusercontent.com`` at the pinned commits. A file already in
    ``dest`` with the right checksum is kept. Every file is obtained and verified before any is
    written (the whole set is 16 MB), so a fetch that fails on one file (a checksum that does
    not match: ValueError naming the file; no network: FetchError) leaves ``dest`` as it was;
    writes are atomic. Returns the files' paths.
    """
    dest = Path(dest)
    if source_dir is not None and not Path(source_dir).is_dir():
        raise FileNotFoundError(
            f"{source_dir}: source folder not found; pass the folder holding navwareset/, "
            "navwareset_tracks/ and eth_ucy/ with --from DIR, or download with --download"
        )
    kept, verified = [], {}
    for src in _progress(load_sources(), progress):
        target = dest / src.path
        if target.is_file() and sha256_file(target) == src.sha256:
            kept.append(target)
            continue
        if source_dir is not None:
            origin: str | Path = Path(source_dir) / src.path
            if not Path(origin).is_file():
                raise FileNotFoundError(f"{origin}: source file not found (needed for {src.path})")
            data = Path(origin).read_bytes()
        else:
            origin = src.url
            try:
                data = _download(src.url)
            except (OSError, urllib.error.URLError) as exc:
                raise FetchError(
                    f"could not download {src.url} ({exc}). Without network, copy the files "
                    f"from a local copy instead: {FETCH_COMMAND} --from DIR (DIR holds "
                    "navwareset/, navwareset_tracks/ and eth_ucy/)"
                ) from exc
        _check_digest(origin, data, src)
        verified[target] = data
    for target, data in verified.items():
        write_bytes(target, data)
    return kept + list(verified)


def _progress(sources: list[SourceFile], shown: bool):
    """``sources`` with tqdm's progress bar where tqdm is installed and ``shown``."""
    try:
        from tqdm import tqdm
    except ImportError:  # the fetch runs before the installs too
        return sources
    return tqdm(sources, desc="fetch real-world data", disable=not shown)


def verify(root: str | Path) -> None:
    """Check that every pinned file is under ``root`` with its checksum (raise otherwise)."""
    for src in load_sources():
        path = Path(root) / src.path
        if not path.is_file():
            raise missing_error(path, "real-world data file", root)
        _check_digest(path, path.read_bytes(), src)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: ``python -m socialnav_lib.real_world fetch [--from DIR | --download] [--dest DIR]``."""
    parser = argparse.ArgumentParser(
        prog="python -m socialnav_lib.real_world",
        description="The real-world data of Table III: fetch them into data/real_world/ "
        "(checksums verified), or verify what is there.",
        epilog="Exit status: 0 done; 1 the data could not be had or are not the pinned files "
        "(no network, a missing or changed file); 2 a bad argument (one line).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("fetch", help="download or copy the real-world data, verify checksums")
    way = p.add_mutually_exclusive_group()
    way.add_argument(
        "--from",
        dest="source_dir",
        help="copy from this local folder holding navwareset/, navwareset_tracks/ and eth_ucy/ "
        "(default: download)",
    )
    way.add_argument(
        "--download",
        action="store_true",
        help="download from GitHub at the pinned commits (the default)",
    )
    p.add_argument("--dest", default=DEFAULT_DEST, help=f"target folder (default {DEFAULT_DEST})")
    sub.add_parser("verify", help="check the fetched files' checksums").add_argument(
        "--dest", default=DEFAULT_DEST
    )
    args = parser.parse_args(argv)
    if getattr(args, "source_dir", None) and not Path(args.source_dir).is_dir():
        print(f"error: --from {args.source_dir}: no such folder", file=sys.stderr)
        return 2
    try:
        if args.command == "verify":
            verify(args.dest)
            print(f"{args.dest}: all {len(load_sources())} files present with pinned checksums")
            return 0
        paths = fetch(args.dest, args.source_dir)
    except (FetchError, FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {len(paths)} verified files under {args.dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
