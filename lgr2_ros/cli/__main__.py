"""``python -m lgr2_ros.cli``: the ``lgr2`` command."""

import sys

from lgr2_ros.cli import main

sys.exit(main())
