"""TODO"""

from socialnav_lib.methods.bc import family as _bc  # noqa: F401  (registers the families)
from socialnav_lib.methods.cnmp import family as _cnmp  # noqa: F401
from socialnav_lib.methods.diffusion import family as _diffusion  # noqa: F401
from socialnav_lib.methods.kernel import family as _kernel  # noqa: F401
