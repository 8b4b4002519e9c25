"""The real-world data of Table III: the pinned sources and their fetch (``python -m
socialnav_lib.real_world fetch``), the readers into one trajectory table per scene, the 5 s
windows, one window source per dataset (NavWareSet with its scenes and folds, ETH/UCY), the window
store, and the replay of a policy among the recorded people. It may import ``demos``, ``world``
and ``core``, never a method (a policy comes in through ``rollout.Policy``;
tests/test_layers.py)."""
