"""The navigation methods: the family registry and the method table (one row a method: a
family on a crowd state), the learning code the models share, the crowd encoder and the learned
policies behind ``rollout.Policy``, the open-loop forecasts, the GFAE (``gfae/``: the crowd graph
autoencoder), and one folder per family (``cnmp/``, ``bc/``, ``diffusion/``, ``kernel/``) holding
its model and its registration; importing this package registers the families. It may import
``real_world``, ``demos``, ``world`` and ``core``, never an experiment, a figure, a stage or the
report (tests/test_layers.py)."""

from socialnav_lib.methods.bc import family as _bc  # noqa: F401  (registers the families)
from socialnav_lib.methods.cnmp import family as _cnmp  # noqa: F401
from socialnav_lib.methods.diffusion import family as _diffusion  # noqa: F401
from socialnav_lib.methods.kernel import family as _kernel  # noqa: F401
