"""Run r's data: its embeddings z_t stored with a manifest."""

from __future__ import annotations

import json

import numpy as np
import pytest

from socialnav_lib.core.layout import Layout
from socialnav_lib.demos.dataset import Dataset
from socialnav_lib.demos.embedding_store import (
    dataset_n_max,
    load_embeddings,
    read_embeddings_manifest,
    save_embeddings,
)


def test_n_max_comes_from_the_generator_and_its_absence_names_the_field():
    empty = {"train": (), "val": (), "test": ()}
    assert dataset_n_max(Dataset((), empty, {"world": {"n_max": 12}})) == 12
    with pytest.raises(ValueError, match="world.n_max"):
        dataset_n_max(Dataset((), empty, {"demos": {}}))


def test_embeddings_round_trip_and_a_damaged_manifest_is_refused(tmp_path):
    layout = Layout(tmp_path)
    zs = [np.arange(6, dtype=np.float64).reshape(3, 2), np.full((5, 2), -1.5)]  # T_i = 3, 5
    npz = save_embeddings(layout, 2, zs, {"model_digest": "sha256:m"})
    assert npz == layout.embeddings(2)[0]
    manifest = read_embeddings_manifest(layout, 2)
    assert manifest["lengths"] == [3, 5] and manifest["embedding_dim"] == 2
    assert manifest["run"] == 2 and manifest["model_digest"] == "sha256:m"
    loaded = load_embeddings(layout, 2)
    assert [z.dtype for z in loaded] == [np.float32, np.float32]
    for a, b in zip(zs, loaded, strict=True):
        np.testing.assert_array_equal(a, b)
    assert read_embeddings_manifest(layout, 0) is None
    with pytest.raises(FileNotFoundError, match="run 0"):
        load_embeddings(layout, 0)
    path = layout.embeddings(2)[1]
    path.write_text(json.dumps(manifest | {"lengths": [4, 4]}))
    with pytest.raises(ValueError, match="'lengths'"):
        load_embeddings(layout, 2)
