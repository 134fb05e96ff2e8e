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
A node whose rollout ended calls :meth:`InlineServer.release`: the loop returns
at once instead of idling (the next rollout's requests go through the executor).

A server's *rare* subscriptions (a plan, the desired points a recorder asked for)
are taken only when its per-step ones had nothing: a control step then costs no
take of an empty topic.

The servers of the nodes of one context (one process) share one loop: when a
worker's nodes run in one process (``mjopd sim --compose``), the plant's
state and the controller's command go to each other within the loop, without
a thread switch. A node that publishes with :func:`local_publisher` hands its
bytes within the loop straight to the per-step subscriptions of the same loop
when the DDS writer has no other reader (nobody records or echoes the topic),
as rclcpp's intra-process communication does; with any other reader matched,
and outside the loop, they go through DDS.
"""

import collections
import time
import weakref

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

PAUSE = 0.002
"""After a budget ran out, serve nothing inline for this long (s): the executor then
takes the hot messages one by one and, between them, the services and timers that
were waiting (a plant/reset in the middle of a rollout, a parameter change)."""


class _Group:
    """The inline servers of one context (one process) and their shared state."""

    def __init__(self):
        self.servers = []
        self.active = False
        self.released = False
        self.paused_until = 0.0
        self.targets = {}  # topic -> callbacks of the loop's per-step subscriptions on it
        # (callbacks, bytes, publish_raw): published within the loop, delivered in turn.
        self.queue = collections.deque()


_GROUPS = weakref.WeakKeyDictionary()  # context -> _Group (gone with its context)


class InlineServer:
    """
    Wait on a few subscriptions and run their callbacks inline.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the subscriptions.
    subscriptions : list of rclpy.subscription.Subscription
        The per-step subscriptions (message-only callbacks).
    rare : list of rclpy.subscription.Subscription
        Subscriptions served in the same loop, taken only when the per-step ones had
        nothing waiting.
    budget : float
        Longest time (s) spent inline before returning to the executor.
    idle : float
        Return when no message arrives for this long (s).

    """

    def __init__(self, node, subscriptions, *, rare=(), budget=0.05, idle=0.005):
        self._context = node.context
        self._subscriptions = list(subscriptions)
        self._rare = list(rare)
        self._budget = float(budget)
        self._idle_ns = int(idle * 1e9)
        self._group = _GROUPS.setdefault(node.context, _Group())
        self._group.servers.append(self)
        self.enabled = True

    def close(self):
        """Leave the process's loop (call before the subscriptions are destroyed)."""
        self.enabled = False
        if self in self._group.servers:
            self._group.servers.remove(self)

    def release(self):
        """End the process's inline loop once the messages published in it are delivered."""
        self._group.released = True

    def serve(self):
        """Serve messages inline until idle or out of budget (re-entrant calls return)."""
        group = self._group
        if not self.enabled or group.active or time.monotonic() < group.paused_until:
            return
        group.active = True
        group.released = False
        servers = [server for server in group.servers if server.enabled]
        hot = [sub for server in servers for sub in server._subscriptions]
        targets = group.targets = {}
        for sub in hot:
            targets.setdefault(sub.topic_name, []).append(sub.callback)
        try:
            if self._serve(hot, [sub for server in servers for sub in server._rare]):
                group.paused_until = time.monotonic() + PAUSE
        finally:
            group.active = False
            queue = group.queue
            while queue:  # Published in the loop, not delivered yet: through DDS after all.
                _, data, publish_raw = queue.popleft()
                publish_raw(data)

    def _serve(self, hot, rare):
        """Serve ``hot`` and ``rare``; return True if the budget ran out."""
        deadline = time.monotonic() + self._budget
        context = self._context
        group = self._group
        queue = group.queue
        subs = hot + rare
        with context.handle:
            handles = [sub.handle for sub in subs]
            entered = []  # Only the handles entered are exited, whatever is raised.
            try:
                for handle in handles:
                    handle.__enter__()
                    entered.append(handle)
                wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, context.handle)
                pairs = list(zip(subs, handles))
                hot_pairs = pairs[:len(hot)]
                rare_pairs = pairs[len(hot):]
                while context.ok():
                    # Take what is there first: within one process a publish is delivered
                    # at once, so the next message of the loop is usually waiting already.
                    if _deliver(queue) or _take(hot_pairs) or _take(rare_pairs):
                        # The rollout ended: back to the executor now, once what was
                        # published for the loop (the plan's last command) is delivered.
                        if group.released and not queue:
                            return False
                        if time.monotonic() > deadline:
                            return True  # Out of budget: let the executor have a turn.
                        # The control loop, without the checks.
                        while _deliver(queue) or _take(hot_pairs):
                            if group.released and not queue:
                                return False
                            if time.monotonic() > deadline:
                                return True
                        continue
                    wait_set.clear_entities()
                    for handle in handles:
                        wait_set.add_subscription(handle)
                    wait_set.wait(self._idle_ns)
                    if not wait_set.get_ready_entities('subscription'):
                        return False
            finally:
                for handle in reversed(entered):
                    handle.__exit__(None, None, None)


def _take(pairs):
    """Take one message of each subscription that has one, run its callback; True if any."""
    taken_any = False
    for sub, handle in pairs:
        taken = handle.take_message(sub.msg_type, sub.raw)
        if taken is not None:
            taken_any = True
            sub.callback(taken[0])
    return taken_any


def _deliver(queue):
    """Run the callbacks of the first message published within the loop; True if any."""
    if not queue:
        return False
    callbacks, data, _ = queue.popleft()
    for callback in callbacks:
        callback(data)
    return True


def local_publisher(node, publisher):
    """
    Return a function that publishes serialized bytes on ``publisher``, in the process if it can.

    Called within the process's inline loop, while every reader the DDS writer has
    matched is a per-step subscription of that loop (a composed worker that nobody
    else listens to), the bytes are queued for those subscriptions' callbacks, which
    the loop runs next; a message still queued when the loop returns is published
    through DDS then. Otherwise the bytes go through DDS at once, with the call
    :meth:`rclpy.publisher.Publisher.publish` makes for bytes, without its per-message
    type check and handle guard (the nodes are spun by one thread, and destroyed after
    their spin ended).
    """
    group = _GROUPS.setdefault(node.context, _Group())
    topic = publisher.topic_name
    publish_raw = publisher.handle.publish_raw
    matched = publisher.handle.get_subscription_count
    queue = group.queue

    def publish(data):
        if group.active:
            targets = group.targets.get(topic)
            if targets and matched() == len(targets):
                queue.append((targets, data, publish_raw))
                return
        publish_raw(data)
    return publish
