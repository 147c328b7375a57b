"""`python -m rw_ros.cli`: the same as the `rw-ros` command."""

import sys

from rw_ros.cli import main

sys.exit(main())
