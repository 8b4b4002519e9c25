"""Test-wide settings: one torch thread (small models on a shared 2-core machine run several
times slower with two threads)."""

import torch

torch.set_num_threads(1)
