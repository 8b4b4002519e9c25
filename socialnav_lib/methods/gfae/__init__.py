"""The Graph Feature Autoencoder (paper Sec. III-A): the dense graph layers (TransformerConv,
GATv2Conv, GCNConv, equal to PyG's) and poolings (``layers``), and the GFAE itself with its
training and the Table II ablation job (``model``). The crowd encoder that feeds a policy is
``methods.encoder``. Imports ``core``, ``world``, ``demos`` and ``methods``
(tests/test_layers.py)."""
