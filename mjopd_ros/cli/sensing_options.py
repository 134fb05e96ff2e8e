"""
The hardware-profile and sensing flags of every command with a task.

The default plant is the robot's hardware profile (docs/design.md section 10,
:func:`mjopd_ros.robots.profiles.robot_profile`): the paper arm's ideal plant, a shipped
robot's ``robots/<name>.profile.yaml``, ``typical`` for a user's URDF; ``--profile FILE``
reads another. ``--sensing ideal`` gives the ideal plant (every stage and the gravity
compensation off), ``--sensing typical`` the typical values of section 7 (the
profile's gravity compensation kept); each explicit flag overrides, and
``--control-period`` overrides the profile's period.
"""

from mjopd_ros.cli.args import choice, integer, number, UsageError
from mjopd_ros.core import hardware_profile as profile_mod
from mjopd_ros.core import sensing as sensing_mod
from mjopd_ros.robots.profiles import load_profile_file, ProfileError, robot_profile

MAX_NOISE_SEED = 2 ** 63 - 1


def add_sensing_arguments(parser):
    """Add ``--sensing`` and the flags of each sensing and actuation stage."""
    group = parser.add_argument_group(
        "hardware profile, sensing and actuation (default: the robot's profile; mjopd robots "
        'shows it)')
    group.add_argument('--profile', default=None, metavar='FILE',
                       help='a hardware profile YAML (keys: ' + ', '.join(profile_mod.KEYS)
                            + "; keys left out keep the robot's profile)")
    group.add_argument('--sensing', type=choice('sensing preset', sensing_mod.PRESETS),
                       default=None, metavar='{' + ','.join(sensing_mod.PRESETS) + '}',
                       help='instead of the profile: ideal (exact state, no delay, no gravity '
                            'compensation) or typical (a 2^17-count encoder, differenced '
                            'velocity low-passed at 100 Hz, 1 period of delay, 1000 N m/s '
                            'rate limit); the flags below override it')
    group.add_argument('--gravity-compensation', type=choice('gravity compensation',
                                                             ('on', 'off')),
                       default=None, metavar='{on,off}',
                       help='whether the robot adds its own gravity compensation to the '
                            "torque (default the profile's)")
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


def profile_name(args):
    """Return the name whose profile is the default: ``--robot``'s, a URDF's (None)."""
    if getattr(args, 'urdf', None) is not None:
        return None
    return getattr(args, 'robot', None) or 'paper_2dof'


def base_profile(args, name):
    """Return the profile the flags start from: ``--profile FILE`` or ``name``'s."""
    default = robot_profile(name) if name is not None else profile_mod.typical()
    path = getattr(args, 'profile', None)
    if path is None:
        return default
    try:
        return load_profile_file(path, base=default)
    except ProfileError as exc:
        raise UsageError(f'argument --profile: {exc}') from None


def profile_from_args(args, name='paper_2dof'):
    """Return the :class:`~mjopd_ros.core.hardware_profile.Profile` the flags describe."""
    base = base_profile(args, name)
    preset = getattr(args, 'sensing', None)
    if preset == 'ideal':
        base = profile_mod.ideal(base.control_period)
    elif preset == 'typical':
        compensated = base.sensing.gravity_compensation
        base = profile_mod.typical(base.control_period)
        base = base.with_sensing(sensing_mod.with_overrides(
            base.sensing, gravity_compensation=compensated))
    values = {key: getattr(args, key, None) for key in FLAGS}
    switch = getattr(args, 'gravity_compensation', None)
    values['gravity_compensation'] = None if switch is None else switch == 'on'
    try:
        sensing = sensing_mod.with_overrides(base.sensing, **values)
    except ValueError as exc:
        raise UsageError(f'argument --sensing: {exc}') from None
    period = getattr(args, 'control_period', None)
    profile = base.with_sensing(sensing)
    if period is not None:
        profile = profile_mod.Profile(control_period=period, sensing=sensing,
                                      name=profile.name, source=profile.source)
    return profile


def sensing_from_args(args, robot_name='paper_2dof'):
    """Return the :class:`~mjopd_ros.core.sensing.Sensing` of the flags (of the profile)."""
    return profile_from_args(args, robot_name).sensing


def check_delay(sensing, n_samples):
    """Raise UsageError if ``--command-delay`` is not shorter than the rollout."""
    try:
        sensing.check_task(n_samples)
    except ValueError as exc:
        raise UsageError(f'argument --command-delay: {exc}') from None
