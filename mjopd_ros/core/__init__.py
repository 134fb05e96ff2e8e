"""
Pure numerical core of MJ-OPD (numpy, scipy, optional numba; never rclpy).

Modules are named after their concept: :mod:`trajectory`, :mod:`robot`,
:mod:`control_law`, :mod:`rollout`, :mod:`record`, :mod:`joints`, :mod:`objective`, :mod:`ga`,
:mod:`ziegler_nichols`, :mod:`metrics` and :mod:`gains` (presets).
"""
