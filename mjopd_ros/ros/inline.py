"""
Serve a node's per-step subscriptions inline, bypassing the executor for a moment.

rclpy's executor rebuilds a wait set over every entity of the node (parameter
services included) and dispatches through a coroutine for each message, which
costs several times the DDS hop itself. In lock-step mode the next message of
the control loop is known to come within microseconds, so after publishing,
a node calls :meth:`InlineServer.serve`: it waits on just its hot
subscriptions, takes each message and calls the subscription's own callback,
until nothing arrives for ``idle`` seconds or ``budget`` seconds have passed.
Then it returns to the executor, which handles services, parameters and
timers as usual (so a gain set during a rollout applies within ``budget``).
"""

import time

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy


class InlineServer:
    """
    Wait on a few subscriptions and run their callbacks inline.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the subscriptions.
    subscriptions : list of rclpy.subscription.Subscription
        The per-step subscriptions (non-raw, message-only callbacks).
    budget : float
        Longest time (s) spent inline before returning to the executor.
    idle : float
        Return when no message arrives for this long (s).

    """

    def __init__(self, node, subscriptions, *, budget=0.05, idle=0.005):
        self._context = node.context
        self._subscriptions = list(subscriptions)
        self._budget = float(budget)
        self._idle_ns = int(idle * 1e9)
        self._active = False
        self.enabled = True

    def serve(self):
        """Serve messages inline until idle or out of budget (re-entrant calls return)."""
        if self._active or not self.enabled:
            return
        self._active = True
        try:
            self._serve()
        finally:
            self._active = False

    def _serve(self):
        subs = self._subscriptions
        deadline = time.monotonic() + self._budget
        context = self._context
        with context.handle:
            handles = [sub.handle for sub in subs]
            entered = []  # Only the handles entered are exited, whatever is raised.
            try:
                for handle in handles:
                    handle.__enter__()
                    entered.append(handle)
                wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, context.handle)
                while context.ok():
                    wait_set.clear_entities()
                    for handle in handles:
                        wait_set.add_subscription(handle)
                    wait_set.wait(self._idle_ns)
                    ready = wait_set.get_ready_entities('subscription')
                    if not ready:
                        return
                    for sub, handle in zip(subs, handles):
                        if handle.pointer in ready:
                            taken = handle.take_message(sub.msg_type, sub.raw)
                            if taken is not None:
                                sub.callback(taken[0])
                    if time.monotonic() > deadline:
                        return
            finally:
                for handle in reversed(entered):
                    handle.__exit__(None, None, None)
