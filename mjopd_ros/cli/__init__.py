"""
The ``mjopd`` command line: one module per verb, the registry in :mod:`.command`.

:mod:`.args` (argument types, the one-line parser) is a leaf module that any
command may import; :mod:`.options` holds the option groups shared by verbs.
This file imports nothing at module level, so that importing :mod:`.args`
loads no verb.
"""


def main(argv=None):
    """Run ``mjopd`` (:func:`mjopd_ros.cli.command.main`); return the exit status."""
    from mjopd_ros.cli.command import main as run
    return run(argv)
