"""
Composing :class:`rclpy.task.Future` objects without blocking.

:func:`chain` runs a step when a future is done and routes its exception to a
result future; :func:`retrying` re-sends a request until one answer comes;
:func:`all_of` waits for several futures; awaiting :class:`Yield` hands an executor
task's turn back to the executor once.
"""

from rclpy.task import Future


class Yield:
    """An awaitable that hands control back to the executor once."""

    def __await__(self):
        yield


def chain(future, on_done, result):
    """Call ``on_done(future)`` when done; turn its exception into ``result``'s."""
    def callback(done):
        if result.done():
            return
        try:
            on_done(done)
        except Exception as error:  # noqa: B902 - surfaced through the result future
            if not result.done():
                result.set_exception(error)
    future.add_done_callback(callback)


def retrying(node, make, period, timers):
    """
    Return a Future of the first answer to ``make()``, called again every ``period`` s.

    ``make`` returns a Future (one service request). The repeat timer is
    appended to ``timers`` (the caller destroys them) and cancelled once a
    request is answered; later answers are ignored.
    """
    result = Future()

    def attempt():
        if result.done():
            return
        future = make()

        def done(finished):
            if result.done():
                return
            error = finished.exception()
            if error is not None:
                result.set_exception(error)
            else:
                result.set_result(finished.result())
        future.add_done_callback(done)

    timer = node.create_timer(period, attempt)
    timers.append(timer)
    result.add_done_callback(lambda _: timer.cancel())
    attempt()
    return result


def all_of(futures):
    """Return a Future of the list of results of ``futures`` (first exception wins)."""
    result = Future()
    if not futures:
        result.set_result([])
        return result
    results = [None] * len(futures)
    remaining = [len(futures)]

    def make(index):
        def done(future):
            results[index] = future.result()
            remaining[0] -= 1
            if remaining[0] == 0:
                result.set_result(results)
        return done
    for index, future in enumerate(futures):
        chain(future, make(index), result)
    return result
