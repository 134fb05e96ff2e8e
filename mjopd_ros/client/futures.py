"""
Coroutines over :class:`rclpy.task.Future` objects, run as executor tasks.

The one async style of the client and the tuner: a coroutine awaits rclpy futures
(service answers, timers, other tasks). :func:`spawn` runs one as a task of an
executor and returns a Future of its outcome (an executor re-raises the exception of
a task it runs, so the coroutine's exception goes into that Future instead);
:func:`first_of` is done when one of several futures is; :class:`TimerFutures` makes
one-shot timer futures of a node and destroys them together; awaiting
:class:`Yield` hands an executor task's turn back to the executor once.
"""

from functools import partial

from rclpy.task import Future


class Yield:
    """An awaitable that hands control back to the executor once."""

    def __await__(self):
        yield


async def settle(result, coroutine):
    """Await ``coroutine``; put its value or its exception into ``result`` (never raise)."""
    try:
        value = await coroutine
    except Exception as error:  # noqa: B902 - surfaced through the result future
        if not result.done():
            result.set_exception(error)
        return
    if not result.done():
        result.set_result(value)


def spawn(executor, coroutine):
    """Run ``coroutine`` as a task of ``executor``; return a Future of its outcome."""
    result = Future()
    executor.create_task(settle(result, coroutine))
    return result


def first_of(*futures):
    """Return a Future of the first of ``futures`` to be done (the future itself)."""
    result = Future()
    for future in futures:
        if future.done():
            result.set_result(future)
            return result
    for future in futures:
        future.add_done_callback(partial(_first_done, result))
    return result


def _first_done(result, future):
    if not result.done():
        result.set_result(future)


class TimerFutures:
    """
    One-shot timer futures of a node, destroyed together.

    Parameters
    ----------
    node : rclpy.node.Node
        The node the timers are made on (its executor fires them).

    """

    def __init__(self, node):
        self.node = node
        self._timers = {}

    def after(self, seconds):
        """Return a Future done (result None) ``seconds`` wall seconds from now."""
        future = Future()
        self._timers[id(future)] = (future, self.node.create_timer(
            seconds, partial(self._fire, future)))
        return future

    def cancel(self, future):
        """Stop the timer of ``future`` (it stays not done)."""
        entry = self._timers.get(id(future))
        if entry is not None:
            entry[1].cancel()

    def _fire(self, future):
        self.cancel(future)
        if not future.done():
            future.set_result(None)

    def destroy(self):
        """Cancel and destroy every timer made here."""
        for _, timer in self._timers.values():
            timer.cancel()
            self.node.destroy_timer(timer)
        self._timers.clear()
