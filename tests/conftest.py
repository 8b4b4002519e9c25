"""Test-wide settings: one torch thread (small models on a shared 2-core machine run several
times slower with two threads); the tiny project root that the training tests share. The
package is imported first, so that its CPU pin holds for numpy in the tests too."""

import socialnav_lib  # noqa: F401  (first: the CPU pin, before numpy and torch)

# isort: split
import numpy as np
import pytest
import torch

from socialnav_lib.core.layout import Layout
from socialnav_lib.core.seeding import DEMO_SEED_BASE, torch_generator
from socialnav_lib.demos import embedding_store
from socialnav_lib.demos.dataset import Dataset, save_dataset, split_indices
from socialnav_lib.demos.reference_policies import StraightLine
from socialnav_lib.experiments import gfae_study as embeddings
from socialnav_lib.methods.gfae.model import GFAE, GFAEConfig, save_gfae
from socialnav_lib.world.rollout import rollout
from socialnav_lib.world.scenarios import config_seed, make_config
from socialnav_lib.world.sim import WorldConfig

torch.set_num_threads(1)

WORLD = WorldConfig()


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A project root with a tiny dataset (2 sub-scenarios x 3, split 1/1/1, 20 s episodes),
    run 0's GFAE and its embeddings, laid out as the notebooks 02-04 write them: (its
    :class:`Layout`, the dataset)."""
    out = Layout(tmp_path_factory.mktemp("project"))
    configs = [
        make_config(s, n, config_seed(s, n, i, DEMO_SEED_BASE), WORLD)
        for s, n in ((1, 4), (3, 7))
        for i in range(3)
    ]
    records = rollout(
        WORLD,
        configs,
        StraightLine(speed=0.7, times=np.linspace(0.1, 4.0, 40)),
        time_limit=20.0,
        progress=False,
    )
    generator = {"world": {"n_max": WORLD.n_max}, "demos": {"stop_radius": 0.1, "hold_time": 10.0}}
    dataset = Dataset(records, split_indices(records, (1, 1, 1)), generator)
    save_dataset(out.demonstrations, dataset)
    cfg = GFAEConfig(hidden=8, decoder_hidden=8)
    gfae = GFAE(cfg, WORLD.n_max + 1, torch_generator(0, "gfae"))
    save_gfae(out.gfae(0), gfae, cfg)
    zs = embeddings.embed_records(gfae, records, WORLD.n_max)
    embedding_store.save_embeddings(out, 0, zs, {"test": True})
    return out, dataset
