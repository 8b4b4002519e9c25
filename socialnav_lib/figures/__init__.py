"""The figures of the replication: each function draws on its own matplotlib ``Figure`` (no
pyplot state, Agg rendering) and writes its file atomically. Below the stages that draw them: it
may import ``experiments`` and every layer below it, never a stage or the report
(tests/test_layers.py)."""
