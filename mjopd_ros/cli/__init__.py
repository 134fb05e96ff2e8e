"""
The ``mjopd`` command line: one module per verb, the registry in :mod:`.main`.

:mod:`.args` (argument types, the one-line parser) is a leaf module that any
command may import; :mod:`.options` holds the option groups shared by verbs.
"""

from mjopd_ros.cli.main import main

__all__ = ['main']
