"""Commands taken by the thread that uses them: at the start of each tick the loop takes what
has been queued for it since the last one, in the order received, and only then steps.

The subscriptions are the node's own (in the graph, with their QoS, destroyed with the node),
but no executor waits on them. Why, measured on this project's VM (docs/measured.md): a Python
executor thread that wakes for each command spends about as long in its wait set, take and
callback as a whole tick, holding the interpreter the loop then waits for; under a 20 kHz
flood of commands it held it most of the time and the loop's lateness grew 25-fold. Taken by
the loop, a command costs its take and its check, no wake-up, and it reaches the next tick for
certain (the command-to-state latency is the wait for that tick).

Per tick and topic at most ``max_per_tick`` messages are taken (the command queue's depth);
what a flood sends beyond that is dropped by the middleware's keep-last queue and counted
from the gaps in the sequence numbers (:class:`~pgbox_sim.node.commands.CommandTally`). Only
topics with a matched publisher are polled, the set refreshed every ``refresh_s`` of wall time
(an empty take costs microseconds); a publisher that has just matched has its first commands
taken after at most that long. Messages are taken raw and read by a
:class:`~pgbox_sim.node.command_wire.CdrReader` (a third of the cost of rclpy's conversion).

The subscriptions are :mod:`~pgbox_sim.node.polled` ones, without QoS event handlers (an
executor waiting on one was woken by every take, which kept the node's executor thread looping
at the tick rate). What rclpy's default handler would say (a publisher whose QoS does not
match) :meth:`CommandIntake.unmatched` finds from the graph instead: a publisher of the topic
that the subscription has not matched.
"""
import time

from rclpy.serialization import deserialize_message

from .command_wire import CdrReader
from .commands import CommandError
from .polled import hand_back, polled_subscription, take_one, wait_for_messages

REFRESH_S = 0.01   # [s] between refreshes of the topics that have publishers (realtime mode)
NO_INFO = {}   # the message info of a message handed over in the process (none)


def _handle(entry, data, info):
    """The bytes `data` of a subscription's `entry` read, checked and handed to its handler
    (a message that holds no whole one to its `malformed`, or raised)."""
    sub, handler, reader, malformed = entry
    try:
        msg = reader.read(data)
    except CommandError as exc:
        if malformed is None:
            raise
        malformed(exc, info)
        return
    handler(msg if msg is not None else deserialize_message(data, sub.msg_type), info)


class CommandIntake:
    """Subscriptions of `node` taken by :meth:`take`, not by an executor.

    Parameters
    ----------
    node : rclpy.node.Node
    max_per_tick : int
        Messages taken per topic and call of :meth:`take`, at most.
    refresh_s : float
        Wall time [s] between refreshes of which topics have a matched publisher; 0: every
        call polls every topic (lockstep and sim_time, where a tick is rare and exact).
    """

    def __init__(self, node, max_per_tick, refresh_s=REFRESH_S):
        self._node = node
        self.max_per_tick, self.refresh_s = max_per_tick, refresh_s
        self._subs = []        # (subscription, handler, reader, malformed)
        self._by_topic = {}    # the topic as given to subscribe -> its entry
        self._polled = []      # those with a matched publisher at the last refresh
        self._refreshed = -float("inf")

    def subscribe(self, msg_type, topic, handler, qos, malformed=None):
        """A subscription whose messages go to ``handler(msg, info)`` when :meth:`take` runs
        (``info``: rclpy's message info, with ``publication_sequence_number``); bytes that
        hold no whole message go to ``malformed(error, info)`` with the
        :class:`~pgbox_sim.node.commands.CommandError` (default: it is raised)."""
        sub = polled_subscription(self._node, msg_type, topic, qos, raw=True, callback=handler)
        entry = (sub, handler, CdrReader(msg_type), malformed)
        self._subs.append(entry)
        self._by_topic[topic] = entry
        self._refreshed = -float("inf")
        return sub

    def take(self):
        """Take what is queued on each polled topic (oldest first, at most `max_per_tick`
        each) and hand it to the handlers; returns the number of messages taken."""
        if self.refresh_s > 0.0:
            now = time.monotonic()
            if now - self._refreshed >= self.refresh_s:
                self._polled = [e for e in self._subs if e[0].get_publisher_count() > 0]
                self._refreshed = now
            polled = self._polled
        else:   # every topic: an empty take costs about what asking for its publishers does
            polled = self._subs
        n = 0
        for entry in polled:
            sub = entry[0]
            for _ in range(self.max_per_tick):
                got = take_one(sub)
                if got is None:
                    break
                n += 1
                _handle(entry, *got)
        return n

    def hand(self, topic, data):
        """A message of `topic` (as given to :meth:`subscribe`) handed over by a node of
        this process, not through the middleware (its bytes, or a message): read and handled
        as a taken one (with no sequence number)."""
        entry = self._by_topic[topic]
        if isinstance(data, (bytes, bytearray)):
            _handle(entry, data, NO_INFO)
        else:
            entry[1](data, NO_INFO)

    def wait(self, timeout_s):
        """Block until a message is queued on one of the subscriptions (or `timeout_s` [s]
        passes): a wait set of these subscriptions only."""
        if self._subs:
            wait_for_messages([e[0] for e in self._subs], self._node.context, timeout_s)

    def unmatched(self):
        """Topics with publishers in the graph that the subscription has not matched (their QoS
        is incompatible, or discovery is still under way): ``{topic: count}``."""
        out = {}
        for sub, *_ in self._subs:
            seen = self._node.count_publishers(sub.topic_name)
            matched = sub.get_publisher_count()
            if seen > matched:
                out[sub.topic_name] = seen - matched
        return out

    def destroy(self):
        """Hand the subscriptions back to the node, which destroys them with itself."""
        hand_back(self._node, [e[0] for e in self._subs])
        self._subs, self._polled, self._by_topic = [], [], {}
