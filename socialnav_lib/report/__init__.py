"""``paper_results.md``: the paper's numbers and ours side by side, formatted from the typed
results files (a module per table or section), and a verdict on each of the paper's claims;
``python -m socialnav_lib.report`` writes or checks it. It may import ``stages`` and every layer
below them; it formats what the experiments computed and computes no experiment. Only the entry
points (pipeline, notebook_runner, notebook, score_clips) are above it (tests/test_layers.py)."""
