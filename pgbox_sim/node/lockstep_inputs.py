"""What a lockstep client has sent to gearbox_sim, counted per topic, and the ``~/step`` request
that has the node take it before the first tick (``awaited_topics``, ``awaited_counts``).

A message published before a ``~/step`` call may arrive after it (DDS orders no topic against
a service; a sample lost and resent comes a heartbeat later): named in the request, it is in
force from the call's first tick for certain (docs/node.md, clock modes).
"""


class SentInputs:
    """Messages published on gearbox_sim's command topics, counted since this client began."""

    def __init__(self):
        self.counts = {}   # relative topic name -> messages published on it

    def publish(self, publisher, msg, awaited=True):
        """Publish `msg` on `publisher`; counted (`awaited`) unless it goes to another node
        (a gear request is the controller's)."""
        publisher.publish(msg)
        if awaited:
            topic = publisher.topic_name.rsplit("/", 1)[-1]
            self.counts[topic] = self.counts.get(topic, 0) + 1

    def step_request(self, ticks):
        """A ``pgbox_msgs/Step`` request for `ticks` that awaits everything counted."""
        from pgbox_msgs.srv import Step
        return Step.Request(ticks=int(ticks), awaited_topics=list(self.counts),
                            awaited_counts=list(self.counts.values()))
