"""Behaviour Cloning and GE+BC: the MLP and its training (``model``), the policy that rolls it
forward and its forecast (``policy``), and the ``bc`` family (``family``). Imports ``core``,
``world``, ``demos`` and ``methods`` (tests/test_layers.py)."""
