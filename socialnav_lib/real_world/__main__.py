"""``python -m socialnav_lib.real_world``: :func:`socialnav_lib.real_world.fetch.main`."""

import sys

from socialnav_lib.real_world.fetch import main

sys.exit(main())
