"""
The tuner's stop request: a signal handler that only sets a flag (no rclpy).

Distinct from the nodes' ``StopRequest`` (:mod:`mjopd_ros.ros.shutdown`): here every
signal after the first raises KeyboardInterrupt, wherever the run is.
"""

import signal


class RunStop:
    """
    A signal handler that asks the tuner to stop; a second signal raises KeyboardInterrupt.

    Only sets a flag (safe at any point of the main thread); the tuner polls it.
    """

    def __init__(self):
        self.reason = None
        self.signum = None
        self.count = 0

    @property
    def exit_status(self):
        """Return the shell's status for the signal received: 130 (SIGINT), 143 (SIGTERM)."""
        return 128 + int(self.signum) if self.signum is not None else 0

    def __call__(self, signum, frame):
        """Record the signal (the signal-handler signature)."""
        del frame
        self.count += 1
        self.signum = signum
        self.reason = signal.Signals(signum).name
        if self.count > 1:
            raise KeyboardInterrupt

    def install(self, signals=(signal.SIGINT, signal.SIGTERM)):
        """Install as the handler of ``signals``; return the previous handlers."""
        return {sig: signal.signal(sig, self) for sig in signals}

    @staticmethod
    def restore(previous):
        """Put back handlers returned by :meth:`install`."""
        for sig, handler in previous.items():
            signal.signal(sig, handler)
