"""
Robot models from URDF (docs/design.md section 6).

:mod:`urdf` loads one, :mod:`catalog` ships three.

Pinocchio (``pin``) parses the URDF and is imported only inside the loading functions.
"""
