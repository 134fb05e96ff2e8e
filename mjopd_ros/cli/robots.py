"""``mjopd robots``: the shipped robots, their joints, limits and default tasks."""

import json

from mjopd_ros.robots.catalog import describe, SHIPPED

HELP = 'list the shipped robots (--robot NAME)'


def add_arguments(parser):
    """Add the ``mjopd robots`` arguments."""
    parser.add_argument('--json', action='store_true',
                        help='print [{"name", "urdf", "joints", "torque_limits", "payload_kg", '
                             '"default_task"}] as JSON')


def robot_line(entry):
    """Return one robot as a line: name, joint count, limits, payload and its URDF."""
    task = entry['default_task']
    limits = ', '.join(f'{v:g}' for v in entry['torque_limits'])
    return (f'{entry["name"]}: {len(entry["joints"])} joints ({", ".join(entry["joints"])}); '
            f'torque limits {limits} N m; payload {entry["payload_kg"]:g} kg; default task '
            f'{task["duration"]:g} s; {entry["urdf"]}')


def main(args):
    """Print the shipped robots."""
    entries = [describe(name) for name in SHIPPED]
    if args.json:
        print(json.dumps(entries))
    else:
        for entry in entries:
            print(robot_line(entry))
    return 0
