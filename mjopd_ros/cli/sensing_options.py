"""
The sensing flags of every command with a task (docs/design.md section 7).

``--sensing ideal|typical`` picks a preset (:func:`mjopd_ros.core.sensing.preset`, per
robot); each explicit flag overrides it. All off by default: the paper's ideal plant.
"""

from mjopd_ros.cli.args import choice, integer, number, UsageError
from mjopd_ros.core import sensing as sensing_mod

MAX_NOISE_SEED = 2 ** 63 - 1


def add_sensing_arguments(parser):
    """Add ``--sensing`` and the flags of each sensing and actuation stage."""
    group = parser.add_argument_group('sensing and actuation (default: ideal, all off)')
    group.add_argument('--sensing', type=choice('sensing preset', sensing_mod.PRESETS),
                       default=None, metavar='{' + ','.join(sensing_mod.PRESETS) + '}',
                       help='a preset: ideal (exact state, no delay) or typical (a 2^17-count '
                            'encoder, differenced velocity low-passed at 100 Hz, 1 period of '
                            'delay, 1000 N m/s rate limit); the flags below override it')
    group.add_argument('--encoder-counts', type=integer(0, sensing_mod.MAX_COUNTS),
                       default=None, metavar='N',
                       help=f'encoder counts per revolution (0 = exact, up to '
                            f'{sensing_mod.MAX_COUNTS})')
    group.add_argument('--position-noise', type=number(0.0, sensing_mod.MAX_NOISE,
                                                       unit='radians'),
                       default=None, metavar='RAD',
                       help=f'standard deviation of the position noise (rad, 0 to '
                            f'{sensing_mod.MAX_NOISE:g})')
    group.add_argument('--noise-seed', type=integer(0, MAX_NOISE_SEED), default=0,
                       metavar='N', help='seed of the position noise, default 0')
    group.add_argument('--velocity-estimate',
                       type=choice('velocity estimate', sensing_mod.VELOCITY_ESTIMATES),
                       default=None,
                       metavar='{' + ','.join(sensing_mod.VELOCITY_ESTIMATES) + '}',
                       help='exact velocity, or the difference of measured positions')
    group.add_argument('--velocity-filter-hz', type=number(0.0, sensing_mod.MAX_FILTER_HZ,
                                                           unit='Hz'),
                       default=None, metavar='F',
                       help='first-order low-pass cutoff of the differenced velocity (Hz, '
                            '0 = none)')
    group.add_argument('--command-delay', type=integer(0, sensing_mod.MAX_DELAY),
                       default=None, metavar='D',
                       help=f'control periods between a command and its application (0 to '
                            f'{sensing_mod.MAX_DELAY}, shorter than the rollout)')
    group.add_argument('--torque-rate-limit', type=number(0.0, sensing_mod.MAX_RATE,
                                                          unit='N m/s'),
                       default=None, metavar='R',
                       help='largest torque change per second (N m/s, 0 = none)')


FLAGS = {'encoder_counts': '--encoder-counts', 'position_noise': '--position-noise',
         'velocity_estimate': '--velocity-estimate',
         'velocity_filter_hz': '--velocity-filter-hz', 'command_delay': '--command-delay',
         'torque_rate_limit': '--torque-rate-limit'}


def sensing_from_args(args, robot_name='paper_2dof'):
    """Return the :class:`~mjopd_ros.core.sensing.Sensing` of the flags."""
    base = sensing_mod.preset(getattr(args, 'sensing', None) or 'ideal', robot_name)
    values = {key: getattr(args, key, None) for key in FLAGS}
    try:
        return sensing_mod.with_overrides(base, **values)
    except ValueError as exc:
        raise UsageError(f'argument --sensing: {exc}') from None


def check_delay(sensing, n_samples):
    """Raise UsageError if ``--command-delay`` is not shorter than the rollout."""
    try:
        sensing.check_task(n_samples)
    except ValueError as exc:
        raise UsageError(f'argument --command-delay: {exc}') from None
