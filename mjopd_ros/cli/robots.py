"""``mjopd robots``: the shipped robots, their joints, limits, default tasks and profiles."""

import json

from mjopd_ros.core.hardware_profile import profile_dict
from mjopd_ros.robots.catalog import describe, SHIPPED
from mjopd_ros.robots.profiles import robot_profile

HELP = 'list the shipped robots (--robot NAME)'


def add_arguments(parser):
    """Add the ``mjopd robots`` arguments."""
    parser.add_argument('--json', action='store_true',
                        help='print [{"name", "urdf", "joints", "torque_limits", "payload_kg", '
                             '"default_task", "profile"}] as JSON (profile: the hardware '
                             'profile of docs/design.md section 10)')


def entry_of(name):
    """Return the ``--json`` entry of a shipped robot: its description and its profile."""
    return {**describe(name), 'profile': profile_dict(robot_profile(name))}


def profile_text(profile):
    """Return a profile (a :func:`~mjopd_ros.core.hardware_profile.profile_dict`) briefly."""
    velocity = profile['velocity_estimate']
    if velocity == 'difference' and profile['velocity_filter_hz'] > 0:
        velocity += f' low-passed at {profile["velocity_filter_hz"]:g} Hz'
    counts = profile['encoder_counts']
    rate = profile['torque_rate_limit']
    return (f'{1.0 / profile["control_period"]:g} Hz, encoder '
            f'{f"{counts} counts" if counts else "exact"}, velocity {velocity}, delay '
            f'{profile["command_delay"]}, rate limit {f"{rate:g} N m/s" if rate else "none"}, '
            f'gravity compensation {"on" if profile["gravity_compensation"] else "off"}')


def robot_line(entry):
    """Return one robot as a line: name, joints, limits, payload, task, profile and URDF."""
    task = entry['default_task']
    limits = ', '.join(f'{v:g}' for v in entry['torque_limits'])
    return (f'{entry["name"]}: {len(entry["joints"])} joints ({", ".join(entry["joints"])}); '
            f'torque limits {limits} N m; payload {entry["payload_kg"]:g} kg; default task '
            f'{task["duration"]:g} s; profile {profile_text(entry["profile"])}; '
            f'{entry["urdf"]}')


def main(args):
    """Print the shipped robots."""
    entries = [entry_of(name) for name in SHIPPED]
    if args.json:
        print(json.dumps(entries))
    else:
        for entry in entries:
            print(robot_line(entry))
    return 0
