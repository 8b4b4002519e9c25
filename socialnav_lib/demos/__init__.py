"""The demonstrations and what is derived from them before any learned method: the
demonstrator (the planner standing in for the paper's teleoperator), the reference policies that
ignore people, the versioned demonstration dataset and its split, the crowd graphs (the GFAE's
input) and the store of each run's seed and crowd states z_t. It may import ``world`` and
``core``, never a method (tests/test_layers.py)."""
