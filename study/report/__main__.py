"""``python -m study.report`` = ``python -m study report``."""

import sys

from study.report.cli import main

sys.exit(main())
