"""The foundations every layer uses: the artefact store (hashed, atomic, resumable) and the
code version of each of its stages, the one checkpoint format, the job executor, the layout of
every path under an output folder, the typed results files, the seed tree and the statistics over
runs. The lowest layer: it imports no other subpackage of ``socialnav_lib`` (only the package's
``__version__``); tests/test_layers.py checks every layer's imports (docs/architecture.md)."""
