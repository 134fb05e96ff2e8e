"""Params modules of mjopd_ros."""
