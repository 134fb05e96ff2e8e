"""
End a node process on SIGINT or SIGTERM in order, from its main thread.

rclpy's own signal handlers (``rclpy.init()`` with the default
``signal_handler_options``) act from a native thread: on a signal it triggers
the executors' guard conditions, then shuts every context down, while the main
thread goes on. Racing it, a node

* may never stop: the executor, woken by the trigger, checks the context
  before the shutdown lands and goes back to an unbounded wait that nothing
  ends (an idle node waits until SIGKILL when SIGINT reaches Python as
  ``SIG_IGN``, as in a background job, or on SIGTERM);
* may fail with a traceback (exit status 1): ``publish`` or the executor's
  wait set meet the context shut down under them ("context is invalid"), and
  a KeyboardInterrupt raised while rclpy converts a taken message comes out
  as pybind11's "Unable to convert call argument" RuntimeError;
* may hang in exit: the thread acts on the guard conditions and contexts
  that the main thread is destroying, and rclpy's static destructor, which
  joins it at exit, was seen waiting forever; rclpy's SIGTERM handler (still
  installed: ``try_shutdown`` does not remove it) does nothing then, so the
  process ignores SIGINT and SIGTERM until SIGKILL.

So :func:`mjopd_ros.ros.runner.run_node` inits rclpy with
``SignalHandlerOptions.NO`` (no native handlers: that thread never acts) and
uses :class:`StopRequest`, a Python-level handler that records the first
signal (a second one interrupts a callback that takes too long).
:func:`spin` spins the node while no signal is recorded and the context is
up; a steady-clock timer wakes the executor at least every
:data:`POLL_PERIOD` seconds so that a signal that arrived during a wait is
seen. Then the node is destroyed and rclpy shut down by the main thread alone.

One hang is in the middleware itself: when the node's participant is
destroyed (``rcl_node_fini``) while one of its discovery callbacks runs
(typically for a peer of the graph that leaves at the same moment), Fast DDS
2.14's ``DomainParticipant::set_listener`` spins (a wait with an infinite
``system_clock`` deadline that returns at once) for that callback to end,
and the callback waits for the lock the spinning loop keeps retaking. The
main thread holds the GIL there: no signal handler can run. :class:`ExitDeadline`
bounds the teardown: a native timer thread ends the process with the intended
exit status if the teardown takes more than :data:`TEARDOWN_TIMEOUT` seconds.
"""

import ctypes
import signal
import sys
import threading

POLL_PERIOD = 0.1
"""Longest time (s) between a signal and the spin loop seeing it."""

SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals that end a node."""

TEARDOWN_TIMEOUT = 3.0
"""Longest time (s) a node's teardown may take (GraphBringup sends SIGTERM after 5 s)."""


class StopRequest:
    """
    SIGINT/SIGTERM handler: the first signal is recorded, a second one interrupts.

    True once a signal arrived. The first signal raises nothing, so no rclpy
    call is cut short: the spin loop (:func:`spin`) polls it and the node
    stops when the callback running returns. A later signal while the node
    still spins (a callback that takes long, e.g. the plant's first JIT
    compilation on a loaded machine; GraphBringup sends SIGTERM 5 s after
    SIGINT) raises KeyboardInterrupt once, like Ctrl-C twice; :attr:`forced`
    is then true. Signals during the teardown are only recorded.
    """

    def __init__(self):
        self.signum = None
        self.forced = False
        self.interruptible = False  # Set by spin() while it spins.

    def __call__(self, signum, frame):
        """Record the first signal; raise KeyboardInterrupt on a later one while spinning."""
        if self.signum is None:
            self.signum = signum
        elif self.interruptible and not self.forced:
            self.forced = True
            raise KeyboardInterrupt

    def __bool__(self):
        """Return True once a signal was recorded."""
        return self.signum is not None

    def install(self):
        """
        Become the handler of :data:`SIGNALS`; return False outside the main thread.

        The handlers stay until the process exits (a signal during the
        teardown or the exit is recorded too). A SIGINT that Python ignores on
        entry (``SIG_IGN``: a background job) is handled as well.
        """
        if threading.current_thread() is not threading.main_thread():
            return False
        for sig in SIGNALS:
            signal.signal(sig, self)
        return True


def _wake():
    """Do nothing: the timer only ends the executor's wait."""


def spin(node, stop, executor=None, until=None):
    """
    Spin ``node`` until ``stop`` is true, its context is shut down or ``until`` is done.

    Parameters
    ----------
    node : rclpy.node.Node or list of rclpy.node.Node
        The node to spin, or the nodes of one context (one process) to spin together.
    stop : StopRequest
        True once the node must stop.
    executor : rclpy.executors.Executor, optional
        Default: a SingleThreadedExecutor of the node's context, shut down after.
    until : rclpy.task.Future, optional
        Also stop once it is done.

    """
    from rclpy.clock import Clock
    from rclpy.clock import ClockType
    from rclpy.executors import SingleThreadedExecutor

    nodes = list(node) if isinstance(node, (list, tuple)) else [node]
    first = nodes[0]
    own = executor is None
    if own:
        executor = SingleThreadedExecutor(context=first.context)
    # Steady, not the node's clock: a use_sim_time node's clock stands still without /clock.
    timer = first.create_timer(POLL_PERIOD, _wake,
                               clock=Clock(clock_type=ClockType.STEADY_TIME))
    try:
        for each in nodes:
            executor.add_node(each)
        stop.interruptible = True
        while not stop and first.context.ok() and not (until is not None and until.done()):
            executor.spin_once()
    finally:
        stop.interruptible = False
        for each in nodes:
            executor.remove_node(each)
        first.destroy_timer(timer)
        if own:
            executor.shutdown()


class _Sigevent(ctypes.Structure):
    # struct sigevent of Linux (64 bytes) for SIGEV_THREAD.
    _fields_ = [('value', ctypes.c_void_p), ('signo', ctypes.c_int), ('notify', ctypes.c_int),
                ('function', ctypes.c_void_p), ('attribute', ctypes.c_void_p),
                ('_pad', ctypes.c_int * 8)]


class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [('interval', _Timespec), ('value', _Timespec)]


_SIGEV_THREAD = 2
_CLOCK_MONOTONIC = 1
_ARMED = []  # The deadlines set: their message buffers must outlive any reference.


class ExitDeadline:
    """
    End the process with ``status`` unless :meth:`cancel` is called within ``seconds``.

    A POSIX timer (``timer_create`` with ``SIGEV_THREAD``) calls libc's
    ``perror(message)`` and then ``_exit(status)`` from a thread of its own, so
    it works while the main thread is stuck in native code holding the GIL.
    Python's buffered output is flushed when the deadline is set. Does
    nothing where the timer is not available (not Linux).
    """

    def __init__(self, seconds, status, message):
        self._timers = []
        self._message = ctypes.create_string_buffer(message.encode())  # Kept for perror.
        if not sys.platform.startswith('linux'):
            return
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (AttributeError, OSError, ValueError):
                pass
        try:
            self._libc = ctypes.CDLL(None, use_errno=True)
            self._start(seconds, self._libc.perror, ctypes.addressof(self._message))
            self._start(seconds + 0.2, self._libc._exit, int(status))
        except (AttributeError, OSError):
            self.cancel()
        else:
            _ARMED.append(self)

    def _start(self, seconds, function, argument):
        event = _Sigevent()
        event.notify = _SIGEV_THREAD
        event.value = argument  # The function's one argument (a union sigval).
        event.function = ctypes.cast(function, ctypes.c_void_p).value
        timer = ctypes.c_void_p()
        if self._libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event),
                                   ctypes.byref(timer)) != 0:
            raise OSError(ctypes.get_errno(), 'timer_create failed')
        self._timers.append(timer)
        when = _Itimerspec()
        when.value.tv_sec = int(seconds)
        when.value.tv_nsec = int(round((seconds - int(seconds)) * 1e9))
        if self._libc.timer_settime(timer, 0, ctypes.byref(when), None) != 0:
            raise OSError(ctypes.get_errno(), 'timer_settime failed')

    def cancel(self):
        """Disarm the deadline (the process goes on)."""
        while self._timers:
            self._libc.timer_delete(self._timers.pop())
        if self in _ARMED:
            _ARMED.remove(self)
