"""Bench modules of mjopd_ros."""
