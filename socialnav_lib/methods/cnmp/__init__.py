"""GE+CNMP and its ablations (paper Sec. III-B): the CNMP model, its training and losses
(``model``), its receding-horizon policy and open-loop forecast (``policy``), and its
registration as the ``cnmp`` family (``family``). Imports ``core``, ``world``, ``demos`` and
``methods`` (tests/test_layers.py)."""
