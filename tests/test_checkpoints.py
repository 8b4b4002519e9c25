"""checkpoints: the one model file format (tensors + verified sidecar), used by every loader."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest
import torch

from socialnav_lib.core import checkpoints
from socialnav_lib.core.atomic import sha256_file
from socialnav_lib.core.checkpoints import (
    FORMAT,
    copy_checkpoint,
    load_checkpoint,
    read_info,
    save_checkpoint,
    sidecar,
)
from socialnav_lib.methods.gfae.model import GFAE, GFAEConfig, load_gfae, save_gfae

PACKAGE = Path(checkpoints.__file__).parent


def _saved(tmp_path: Path) -> tuple[Path, torch.nn.Module]:
    model = torch.nn.Linear(3, 2)
    path = save_checkpoint(
        tmp_path / "ckpt" / "model.safetensors", model.state_dict(), {"hidden": (64, 64)}
    )
    return path, model


def test_round_trip(tmp_path):
    path, model = _saved(tmp_path)
    assert sidecar(path) == tmp_path / "ckpt" / "model.json"
    state, info = load_checkpoint(path)
    assert info == {"hidden": [64, 64]} == read_info(path)  # canonical JSON: tuples as lists
    assert set(state) == {"weight", "bias"}
    assert all(torch.equal(state[k], v) for k, v in model.state_dict().items())
    meta = json.loads(sidecar(path).read_text())
    assert meta["format"] == FORMAT and meta["sha256"] == sha256_file(path)
    with pytest.raises(TypeError, match=r"state_dict\['step'\]"):
        save_checkpoint(path, {"step": 3}, {})
    with pytest.raises(ValueError, match="'.safetensors'"):
        save_checkpoint(tmp_path / "model.pt", model.state_dict(), {})


def test_a_flipped_byte_in_the_tensors_is_refused_naming_the_file_and_sha256(tmp_path):
    path, _ = _saved(tmp_path)
    data = bytearray(path.read_bytes())
    data[-1] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"model\.safetensors: checksum .*'sha256'"):
        load_checkpoint(path)


def test_a_missing_file_is_named(tmp_path):
    path, _ = _saved(tmp_path)
    sidecar(path).unlink()
    with pytest.raises(FileNotFoundError, match=r"model\.json: missing"):
        load_checkpoint(path)
    path.unlink()
    with pytest.raises(FileNotFoundError, match=r"model\.safetensors: missing"):
        read_info(path)


def test_a_wrong_format_or_info_is_refused_naming_the_field(tmp_path):
    path, _ = _saved(tmp_path)
    meta = json.loads(sidecar(path).read_text())
    sidecar(path).write_text(json.dumps(meta | {"format": "other/1"}))
    with pytest.raises(ValueError, match=r"model\.json: field 'format'"):
        load_checkpoint(path)
    sidecar(path).write_text(json.dumps(meta | {"info": [1]}))
    with pytest.raises(ValueError, match=r"model\.json: field 'info'"):
        load_checkpoint(path)
    sidecar(path).write_text("{")
    with pytest.raises(ValueError, match=r"model\.json: not valid JSON"):
        read_info(path)


def test_copy_copies_both_files_and_verifies(tmp_path):
    path, model = _saved(tmp_path)
    dst = copy_checkpoint(path, tmp_path / "models" / "gfae_run0.safetensors")
    assert sidecar(dst).name == "gfae_run0.json"
    state, info = load_checkpoint(dst)
    assert info == {"hidden": [64, 64]} and torch.equal(state["weight"], model.weight)
    path.write_bytes(path.read_bytes()[:-4])
    with pytest.raises(ValueError, match="sha256"):
        copy_checkpoint(path, dst)
    assert load_checkpoint(dst)[1] == info  # a refused copy leaves the destination as it was


def test_a_gfae_is_a_checkpoint_with_its_config_and_slots(tmp_path):
    cfg = GFAEConfig(hidden=8, decoder_hidden=8)
    model = GFAE(cfg, 4)
    path = tmp_path / "gfae.safetensors"
    save_gfae(path, model, cfg)
    info = read_info(path)
    assert info["n_slots"] == 4 and GFAEConfig(**info["config"]) == cfg
    loaded, loaded_cfg = load_gfae(path)
    assert loaded_cfg == cfg and not loaded.training
    save_checkpoint(path, model.state_dict(), {"n_slots": 4})
    with pytest.raises(ValueError, match="gfae.safetensors: checkpoint field 'info'"):
        load_gfae(path)


def _calls_safetensors(tree: ast.AST) -> list[str]:
    """Names of safetensors' writers and readers that ``tree`` imports or calls."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("safetensors"):
            found += [
                a.name for a in node.names if a.name in ("save_file", "safe_open", "load_file")
            ]
        if isinstance(node, ast.Attribute) and node.attr in ("save_file", "safe_open", "load_file"):
            found.append(node.attr)
    return found


def test_every_model_file_of_the_project_goes_through_checkpoints():
    allowed = {"checkpoints.py"}  # and gfae_study.model_digest, a content digest (below)
    offenders = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        if path.name == "gfae_study.py":  # only model_digest may read a safetensors file
            for node in ast.walk(tree):
                if isinstance(node, ast.FunctionDef) and node.name != "model_digest":
                    if _calls_safetensors(node):
                        offenders[path.name] = node.name
            continue
        if path.name not in allowed and _calls_safetensors(tree):
            offenders[str(path.relative_to(PACKAGE))] = _calls_safetensors(tree)
    assert offenders == {}, f"model files written or read outside checkpoints.py: {offenders}"
    assert _calls_safetensors(ast.parse((PACKAGE / "checkpoints.py").read_text()))
