"""socialnav_lib: a replication of "Trajectory Learning with Graph Representations for Social
Robot Navigation" (Kartal, Kilic, Yildirim, Ugur).

The world (``socialnav_lib.world.sim``, ``scenarios``) and the methods (``gfae``, ``cnmp``, ``bc``,
``diffusion``) meet only through the batched :class:`~socialnav_lib.world.rollout.Policy` interface;
``metrics`` and ``stats`` turn episode records into the paper's tables.
"""

__version__ = "0.1.0"
