"""Diffusion Policy (Chi et al.): the 1D U-Net with FiLM and its training with diffusers'
schedulers (``model``), its policy and forecast (``policy``), and the ``diffusion`` family
(``family``). Imports ``core``, ``world``, ``demos`` and ``methods`` (tests/test_layers.py)."""
