"""The report layer: ``paper_results.md``, the paper's numbers and ours side by side with a
verdict on each claim, built only from the results files (``data/results/*.json``), the figures
and the paper's hand-typed numbers (``paper_reference.json``): one module per table or section
(``table1``, ``table2``, ``tsne``, ``table3``, ``studies``, ``crowd``, ``validity``, ``claims``)
on the shared helpers of ``common`` and the markdown of ``format``, assembled by ``build``
(``python -m socialnav_lib.report``). It formats and decides; it computes no statistic of its
own (``core.stats``) and trains or simulates nothing. It may import every layer below it (core,
world, demos, real_world, methods, experiments, figures, stages), never an entry point (tests/test_layers.py).
"""
