"""``python -m socialnav_lib.real_world``: :func:`socialnav_lib.real_world.readers.main`."""

import sys

from socialnav_lib.real_world.readers import main

sys.exit(main())
