"""Graph modules of mjopd_ros."""
