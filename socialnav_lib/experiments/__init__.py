"""The experiments, as cached jobs and their summaries: the profiles (every size of a run in one
place) and the one profile per output folder, the closed-loop evaluation of Table I, the training
of every method, the choices made on validation episodes, the GFAE study (Table II, embeddings,
t-SNE) and its clustering tests, the open-loop check and the fit to the demonstrations, the
crowd-size study, the real-world experiment and its results, and the metric-validity comparison.
It may import ``methods`` and every layer below it, and one experiment may compose another's
jobs; never a figure, a stage or the report (tests/test_layers.py)."""
