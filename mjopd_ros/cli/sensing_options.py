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

from mjopd_ros.cli.args import choice, UsageError
from mjopd_ros.config.schema import add_arguments, SENSING
from mjopd_ros.core import hardware_profile as profile_mod
from mjopd_ros.core import sensing as sensing_mod
from mjopd_ros.robots.profiles import load_profile_file, ProfileError, robot_profile


def add_sensing_arguments(parser):
    """Add ``--sensing`` and the flags of each sensing and actuation stage (the schema's)."""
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
    add_arguments(group, SENSING)


FLAGS = {p.dest: p.flag for p in SENSING if p.kind != 'bool' and p.flag != '--noise-seed'}
"""The flags of the sensing stages, by their ``Sensing`` field."""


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
