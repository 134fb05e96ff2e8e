"""Run ``mjopd`` as ``python -m mjopd_ros.cli``."""

import sys

from mjopd_ros.cli.command import main

sys.exit(main())
