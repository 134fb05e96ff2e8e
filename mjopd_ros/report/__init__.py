"""Report modules of mjopd_ros."""
