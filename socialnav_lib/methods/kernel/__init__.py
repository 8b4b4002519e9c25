"""Kernel regression, Table I's non-parametric reference row (not a method of the paper): the
kernel-weighted mean of the training demonstrations' future positions (``model``), its policy
(``policy``) and the ``kernel`` family (``family``). Imports ``core``, ``world``, ``demos`` and
``methods`` (tests/test_layers.py)."""
