"""The one checkpoint format of the project: every model file is written and read here.

A checkpoint is two files side by side:

- ``<name>.safetensors``: the tensors of a ``state_dict`` (moved to the CPU), no metadata;
  safetensors never unpickles, so loading a checkpoint cannot run code;
- ``<name>.json`` (:func:`sidecar`): ``{"format": FORMAT, "info": ..., "sha256": ...}``, where
  ``info`` is what the model is (canonical JSON: its config, sizes, frame, how its training
  went; what a loader needs to rebuild it) and ``sha256`` the SHA-256 of the tensors' file.

:func:`save_checkpoint` writes the tensors, then the sidecar, each atomically (the sidecar is
removed first, so a checkpoint being rewritten never has a valid sidecar);
:func:`load_checkpoint` refuses a checkpoint whose sidecar is missing, of another format, or
whose checksum does not match, naming the file and the field. A damaged or replaced model is
never used.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from safetensors import safe_open
from safetensors.torch import save_file

from socialnav_lib.core.artefacts import canonical, read_json_object
from socialnav_lib.core.atomic import atomic_path, sha256_file, write_json

FORMAT = "socialnav_lib.checkpoint/1"
"""The ``format`` field of every sidecar (bump when the layout of a checkpoint changes)."""
SUFFIX = ".safetensors"
"""How the name of a checkpoint's tensors file ends."""


def sidecar(path: str | Path) -> Path:
    """The sidecar of the checkpoint ``path``: ``model.safetensors`` -> ``model.json``."""
    path = Path(path)
    if path.suffix != SUFFIX:
        raise ValueError(f"{path}: a checkpoint's file name must end in {SUFFIX!r}")
    return path.with_suffix(".json")


def save_checkpoint(
    path: str | Path, state_dict: Mapping[str, Any], info: Mapping[str, Any]
) -> Path:
    """Write the checkpoint ``path`` (a ``.safetensors`` name): the tensors of ``state_dict``
    (CPU copies) and the sidecar with ``info`` (canonical JSON) and the tensors' SHA-256, each
    atomically. TypeError names a value of ``state_dict`` that is not a tensor or a field of
    ``info`` that is not JSON data. Returns ``path``."""
    path = Path(path)
    meta = sidecar(path)
    tensors = {}
    for name, value in state_dict.items():
        if not isinstance(value, torch.Tensor):
            raise TypeError(f"state_dict[{name!r}] must be a tensor, got {type(value).__name__}")
        tensors[name] = value.detach().to("cpu").contiguous().clone()  # clone: no shared storage
    info = canonical(dict(info), "info")
    meta.unlink(missing_ok=True)  # no valid sidecar while the tensors are rewritten
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp))
    write_json(meta, {"format": FORMAT, "info": info, "sha256": sha256_file(path)})
    return path


def read_info(path: str | Path) -> dict:
    """The ``info`` of the checkpoint ``path`` after verifying it (format and checksum; the
    tensors are not loaded). FileNotFoundError names a missing file; ValueError names the file
    and the field that is wrong."""
    path = Path(path)
    meta = sidecar(path)
    for p in (path, meta):
        if not p.is_file():
            raise FileNotFoundError(f"{p}: missing (checkpoint {path.name} is incomplete)")
    obj = read_json_object(meta)
    if obj.get("format") != FORMAT:
        raise ValueError(f"{meta}: field 'format': expected {FORMAT!r}, got {obj.get('format')!r}")
    if not isinstance(obj.get("info"), dict):
        raise ValueError(f"{meta}: field 'info': expected an object, got {obj.get('info')!r:.80}")
    if sha256_file(path) != obj.get("sha256"):
        raise ValueError(f"{path}: checksum mismatch with {meta.name} field 'sha256'")
    return obj["info"]


def load_checkpoint(path: str | Path) -> tuple[dict[str, torch.Tensor], dict]:
    """``(state_dict, info)`` of the checkpoint ``path`` (CPU tensors), verified as in
    :func:`read_info`."""
    info = read_info(path)
    with safe_open(str(path), framework="pt", device="cpu") as f:
        return {name: f.get_tensor(name) for name in f.keys()}, info


def copy_checkpoint(src: str | Path, dst: str | Path) -> Path:
    """Copy the checkpoint ``src`` (verified) to ``dst``, both files, atomically each (the
    destination's sidecar is removed first). Returns ``dst``."""
    src, dst = Path(src), Path(dst)
    read_info(src)
    sidecar(dst).unlink(missing_ok=True)
    with atomic_path(dst) as tmp:
        tmp.write_bytes(src.read_bytes())
    with atomic_path(sidecar(dst)) as tmp:
        tmp.write_bytes(sidecar(src).read_bytes())
    read_info(dst)
    return dst
