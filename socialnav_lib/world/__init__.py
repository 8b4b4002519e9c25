"""The simulated world, with no method in it: the batched warehouse simulator (``sim/``: Social
Force pedestrians, the differential-drive robot and the one controller every method drives
through), the paper's scenarios and the larger crowds, episode records and their storage, the
social navigation metrics, and the one ``Policy`` interface with the closed-loop rollout. It may
import ``core`` only: a method reaches the world through ``rollout.Policy`` and is never imported
here (tests/test_layers.py)."""
