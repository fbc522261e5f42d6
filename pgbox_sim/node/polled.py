"""Subscriptions that no executor waits on: their owner takes what is queued, in batches.

Why: rclpy's executor rebuilds its wait set from every entity of the node for each message it
hands on. On this project's VM that costs about 0.45 ms a message with 13 subscriptions
(``python -m cProfile -m pgbox_sim.recording.record``: 17.5 s of 21.6 s in
``_wait_for_ready_callbacks`` for 19 000 states), so a recorder of the 1 kHz state stream used
a whole core and fell behind on a loaded machine. A take from the subscription's handle costs
a few microseconds; the owner decides when to take (each tick, every few milliseconds).

These subscriptions have no QoS event handlers: an executor waiting on the node would be woken
by their events on every take (the middleware signals a subscription's events and its data
alike).
"""
import contextlib

from rclpy.event_handler import SubscriptionEventCallbacks


def polled_subscription(node, msg_type, topic, qos, raw=False, callback=None):
    """A subscription of `node` (in the graph, with its QoS, destroyed with the node) that the
    node's executors do not wait on; take its messages with :func:`take_queued`.

    Parameters
    ----------
    node : rclpy.node.Node
    msg_type : type
        The message class.
    topic : str
    qos : rclpy.qos.QoSProfile
    raw : bool
        Take the serialized bytes instead of a message.
    callback : callable, optional
        Kept as the subscription's callback (rclpy requires one); never called by this module.
    """
    sub = node.create_subscription(
        msg_type, topic, callback or (lambda *_: None), qos, raw=raw,
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
    # detached from the executors: they wait on the node's list of subscriptions only
    node._subscriptions.remove(sub)
    return sub


def take_queued(sub, limit):
    """Take up to `limit` messages queued on `sub`, oldest first.

    Yields
    ------
    (message, info)
        The message (bytes for a raw subscription) and rclpy's message info (a dict with
        ``source_timestamp``, ``received_timestamp`` [ns] and ``publication_sequence_number``).
    """
    handle, msg_type, raw = sub.handle, sub.msg_type, sub.raw
    for _ in range(limit):
        with handle:
            got = handle.take_message(msg_type, raw)
        if got is None:
            return
        yield got


def take_one(sub):
    """The oldest message queued on `sub` as ``(message, info)`` (see :func:`take_queued`),
    or None: one take, without a generator (the per-tick loops call it a dozen times)."""
    handle = sub.handle
    with handle:
        return handle.take_message(sub.msg_type, sub.raw)


def hand_back(node, subs):
    """Give polled subscriptions back to `node`, which then destroys them with itself."""
    node._subscriptions.extend(subs)


def wait_for_messages(subs, context, timeout_s):
    """Block until one of the polled subscriptions `subs` has a message queued, `timeout_s`
    [s] passes or the context shuts down; the wait set holds these subscriptions only (what
    makes it cheap: rclpy's executor builds one from every entity of the node each time)."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    with contextlib.ExitStack() as held:   # every handle kept alive through the wait
        held.enter_context(context.handle)
        handles = [s.handle for s in subs]
        for h in handles:
            held.enter_context(h)
        wait_set = _rclpy.WaitSet(len(handles), 0, 0, 0, 0, 0, context.handle)
        wait_set.clear_entities()
        for h in handles:
            wait_set.add_subscription(h)
        wait_set.wait(int(timeout_s * 1e9))
