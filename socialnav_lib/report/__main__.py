"""``python -m socialnav_lib.report``: :func:`socialnav_lib.report.build.main`."""

import sys

from socialnav_lib.report.build import main

sys.exit(main())
