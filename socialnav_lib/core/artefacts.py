"""Hashed, atomic, resumable artefact cache (docs/protocol.md, Pipeline and artefacts).

An artefact (demonstrations, a checkpoint, embeddings, episode records) is a directory
``<root>/<kind>/<key>/`` where ``key`` hashes the config that produced it and the digests of its
inputs. :meth:`ArtefactStore.load_or_compute` reuses a verified entry or computes it into a
temporary directory that is renamed into place, with a ``meta.json``, in one atomic step: an
interrupted replication resumes where it stopped, and a corrupted or incomplete entry is
detected by its checksums, deleted and recomputed, never used.

The key also hashes the code version of its kind (``code_versions.CODE_VERSIONS``; a kind
without one is refused), so a kind of artefact whose computation changed gets new keys and never reuses the
artefacts of the old code. ``meta.json`` records the config, the inputs, the code version, the
seed (if the config has one), library versions, wall time, creation time and the SHA-256 of
every file.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import os
import shutil
import sys
import time
import uuid
from collections.abc import Callable, Mapping
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from socialnav_lib.core.atomic import sha256_bytes, sha256_file
from socialnav_lib.core.code_versions import version

META = "meta.json"
#: Arrays with more elements than this enter a key by their SHA-256 instead of their values.
_MAX_INLINE = 1000
_KEY_CHARS = 16


def read_json_object(path: str | Path) -> dict:
    """The JSON object in the file ``path``; ValueError naming the file when it is not valid
    JSON (truncated, not UTF-8) or not an object (FileNotFoundError when it is missing)."""
    path = Path(path)
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(obj, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(obj).__name__}")
    return obj


def canonical(obj: Any, where: str = "config") -> Any:
    """``obj`` as plain JSON data: dataclasses and mappings become dicts (str keys), tuples and
    sets lists, numpy scalars/arrays Python values (large arrays: dtype, shape and SHA-256),
    paths POSIX strings, enums their values. TypeError names the offending field."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, float)) and not isinstance(obj, enum.Enum):
        return obj
    if isinstance(obj, enum.Enum):
        return canonical(obj.value, where)
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        if obj.size <= _MAX_INLINE and obj.dtype != object:
            return {"__ndarray__": obj.tolist(), "dtype": str(obj.dtype)}
        blob = np.ascontiguousarray(obj).tobytes()
        return {
            "__ndarray_sha256__": sha256_bytes(blob),
            "dtype": str(obj.dtype),
            "shape": list(obj.shape),
        }
    if isinstance(obj, PurePath):
        return obj.as_posix()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        fields = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
        return canonical(fields, where)
    if isinstance(obj, Mapping):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"{where}: mapping keys must be str, got {type(k).__name__} {k!r}")
            out[k] = canonical(v, f"{where}.{k}")
        return out
    if isinstance(obj, (list, tuple)):
        return [canonical(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, (set, frozenset)):
        items = [canonical(v, f"{where}{{}}") for v in obj]
        return sorted(items, key=lambda v: json.dumps(v, sort_keys=True))
    raise TypeError(f"{where}: cannot hash a value of type {type(obj).__name__} ({obj!r:.80})")


def _dumps(obj: Any) -> str:
    """Stable JSON text (sorted keys, no whitespace)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def key(
    config: Any, inputs: list[str] | tuple[str, ...] = (), code_version: int | None = None
) -> str:
    """Key of the artefact made by ``config`` (dict or dataclass) from ``inputs`` (strings, e.g.
    :func:`digest` of other artefacts) by the code of version ``code_version`` (its kind's, see
    :meth:`ArtefactStore.key`): the first 16 hex digits of a SHA-256 over canonical JSON. Equal
    configs give equal keys whatever the dict order or container type."""
    if not all(isinstance(i, str) for i in inputs):
        raise TypeError(f"inputs must be a list of str, got {inputs!r:.200}")
    hashed = {"config": canonical(config), "inputs": list(inputs)}
    if code_version is not None:
        if isinstance(code_version, bool) or not isinstance(code_version, int):
            raise TypeError(f"code_version: expected an int, got {code_version!r}")
        hashed["code_version"] = code_version
    text = _dumps(hashed)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:_KEY_CHARS]


def _checksums(directory: Path) -> dict[str, str]:
    """{relative POSIX path: SHA-256} of every file under ``directory`` except meta.json."""
    files = sorted(p for p in directory.rglob("*") if p.is_file() or p.is_symlink())
    return {
        p.relative_to(directory).as_posix(): sha256_file(p)
        for p in files
        if p.relative_to(directory).as_posix() != META
    }


def digest(path: str | Path) -> str:
    """Content digest of a file or an artefact directory, to use it as another's input.

    A directory's digest covers its files' relative paths and SHA-256 (read from a verified
    ``meta.json`` when present), not the meta data, so equal content gives an equal digest.
    """
    path = Path(path)
    if path.is_file():
        return "sha256:" + sha256_file(path)
    if not path.is_dir():
        raise FileNotFoundError(f"cannot digest {path}: no such file or directory")
    files = verify(path) if (path / META).is_file() else _checksums(path)
    if files is None:
        raise ValueError(f"cannot digest {path}: its checksums do not match its meta.json")
    return "sha256:" + hashlib.sha256(_dumps(files).encode("utf-8")).hexdigest()


def verify(entry: str | Path) -> dict[str, str] | None:
    """The checksums of a complete, intact artefact directory, or None if its ``meta.json`` is
    missing or unreadable, a file is missing or extra, or a checksum differs."""
    entry = Path(entry)
    try:
        files = json.loads((entry / META).read_text())["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(files, dict):
        return None
    try:
        return files if _checksums(entry) == files else None
    except OSError:
        return None


def _version(dist: str) -> str | None:
    """Installed version of a distribution, else the module's __version__, else None."""
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return getattr(sys.modules.get(dist), "__version__", None)


def library_versions() -> dict[str, str | None]:
    """Versions of python, numpy, torch and socialnav_lib (for meta.json)."""
    from socialnav_lib import __version__

    return {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "torch": _version("torch"),
        "socialnav_lib": __version__,
    }


def _remove(path: Path) -> None:
    """Remove a directory: renamed aside first, so its name disappears atomically."""
    trash = path.with_name(f".trash-{path.name}-{uuid.uuid4().hex[:8]}")
    try:
        os.rename(path, trash)
    except FileNotFoundError:
        return
    shutil.rmtree(trash, ignore_errors=True)


def _install(tmp: Path, final: Path) -> None:
    """Rename ``tmp`` to ``final`` (atomic). If another process installed a valid ``final``
    first, keep theirs and discard ``tmp``; an invalid one in the way is removed once."""
    for attempt in range(2):
        try:
            os.rename(tmp, final)  # fails if `final` exists and is not empty
            return
        except OSError:
            if verify(final) is not None:
                shutil.rmtree(tmp, ignore_errors=True)  # another process won the race
                return
            if attempt:
                raise
            _remove(final)


Force = bool | float
"""What a ``force`` argument may be: False (reuse verified artefacts), True (recompute them), or
a Unix time (recompute only the artefacts created before it; the pipeline passes its start time,
so that with ``--force`` each artefact is computed at most once in one pipeline call)."""


def force_once(force: bool, since: float) -> Force:
    """The ``force`` of a notebook given its ``force`` and ``force_since`` parameters: ``since``
    (a Unix time) when both are set, so that artefacts made after it are kept; else ``force``."""
    if isinstance(since, bool) or not isinstance(since, (int, float)) or since < 0:
        raise ValueError(f"force_since: expected a Unix time >= 0 (0: unset), got {since!r}")
    return float(since) if force and since > 0 else bool(force)


def created_at(entry: str | Path) -> float:
    """Unix time at which the artefact ``entry`` started to be computed (its meta.json)."""
    return datetime.fromisoformat(
        json.loads((Path(entry) / META).read_text())["created_at"]
    ).timestamp()


def reusable(entry: str | Path, force: Force = False) -> bool:
    """Whether the artefact directory ``entry`` may be used as it is under ``force``
    (:data:`Force`): it verifies, and ``force`` is False or a time at or before its creation."""
    if isinstance(force, bool):
        return not force and verify(entry) is not None
    if not isinstance(force, (int, float)):
        raise ValueError(f"force: expected a bool or a Unix time, got {force!r}")
    if verify(entry) is None:
        return False
    try:
        return created_at(entry) >= force
    except (KeyError, TypeError, ValueError):  # no readable creation time: recompute
        return False


class ArtefactStore:
    """Artefacts under ``root``: ``root/<kind>/<key>/`` with a ``meta.json`` each.

    ``versions`` ({kind: code version}) defaults to ``code_versions.CODE_VERSIONS``; every key
    is computed here (:meth:`key`) with the kind's version."""

    def __init__(self, root: str | Path, versions: Mapping[str, int] | None = None):
        self.root = Path(root)
        self.versions = None if versions is None else dict(versions)

    def code_version(self, kind: str) -> int:
        """The code version of ``kind``; ValueError naming a kind that has none."""
        if self.versions is None:
            return version(kind)
        if kind not in self.versions:
            raise ValueError(
                f"artefact kind {kind!r}: no code version (known: {sorted(self.versions)})"
            )
        return self.versions[kind]

    def key(self, kind: str, config: Any, inputs: list[str] | tuple[str, ...] = ()) -> str:
        """The key of (``config``, ``inputs``) in ``kind``: :func:`key` with the kind's code
        version (:meth:`code_version`)."""
        return key(config, inputs, self.code_version(kind))

    def entry(self, kind: str, config: Any, inputs: list[str] | tuple[str, ...] = ()) -> Path:
        """Directory of the artefact of (``config``, ``inputs``) in ``kind`` (it may not exist
        yet): what :meth:`load_or_compute` returns for them."""
        if not kind or "/" in kind or kind.startswith("."):
            raise ValueError(f"artefact kind must be a plain directory name, got {kind!r}")
        return self.root / kind / self.key(kind, config, inputs)

    def load_or_compute(
        self,
        kind: str,
        config: Any,
        inputs: list[str] | tuple[str, ...],
        compute: Callable[[Path], None],
        force: Force = False,
    ) -> Path:
        """Directory of the artefact for (``config``, ``inputs``), computing it if needed.

        A present entry is verified (:func:`verify`) and reused; an invalid one is deleted and
        recomputed. ``compute(tmp_dir)`` writes the artefact's files into an empty temporary
        directory (not ``meta.json``); if it raises, nothing is kept. When another process
        installs the same key first, its entry is used and this result is discarded.
        ``force=True`` recomputes and replaces an existing entry; ``force`` a Unix time (the
        start of a pipeline call) does so only for an entry created before that time.
        """
        final = self.entry(kind, config, inputs)
        k = final.name
        if final.exists() and force is not True:
            if reusable(final, force):
                return final
            if verify(final) is None:
                print(
                    f"artefacts: {final} is corrupted or incomplete; recomputing", file=sys.stderr
                )
                _remove(final)
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(f".tmp-{k}-{os.getpid()}-{uuid.uuid4().hex[:8]}")
        tmp.mkdir()
        try:
            start, created = time.perf_counter(), datetime.now(timezone.utc).isoformat()
            compute(tmp)
            if (tmp / META).exists():
                raise ValueError(
                    f"artefact kind {kind!r}: compute must not write {META} (reserved)"
                )
            conf = canonical(config)
            meta = {
                "kind": kind,
                "key": k,
                "config": conf,
                "inputs": list(inputs),
                "code_version": self.code_version(kind),
                "seed": conf.get("seed") if isinstance(conf, dict) else None,
                "versions": library_versions(),
                "created_at": created,
                "wall_time_s": time.perf_counter() - start,
                "files": _checksums(tmp),
            }
            (tmp / META).write_text(
                json.dumps(meta, indent=1, sort_keys=True)
            )  # tmp: installed atomically
            if force:
                _remove(final)
            _install(tmp, final)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return final

    def meta(self, entry: str | Path) -> dict:
        """The ``meta.json`` of an artefact directory."""
        return json.loads((Path(entry) / META).read_text())
