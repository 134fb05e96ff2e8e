"""The tuner's exceptions (no rclpy)."""


class TunerError(Exception):
    """The run cannot go on (no worker, a bad bag to resume, ...); one line."""


class Interrupted(Exception):
    """A stop was requested (SIGINT, SIGTERM)."""
