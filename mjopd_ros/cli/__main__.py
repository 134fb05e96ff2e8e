"""Run ``mjopd`` as ``python -m mjopd_ros.cli``."""

import sys

from mjopd_ros.cli.main import main

sys.exit(main())
