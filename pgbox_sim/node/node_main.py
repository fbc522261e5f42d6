"""The entry-point shell shared by the pgbox_sim nodes: init, the executor, clean shutdown.

Executors (a node may ask for one with an ``executor_kind`` attribute): ``single_threaded``
(rclpy's SingleThreadedExecutor, in Python), ``events`` (rclpy's EventsExecutor, in C++), or
``inline``: no executor thread of its own; the node's realtime loop serves the callbacks while
it waits for each deadline (``node.run_inline(executor)``), one thread for everything.
"""
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

EXECUTORS = ("single_threaded", "events", "inline")


def exit_if_help(argv, usage):
    """Print `usage` and exit 0 where `argv` (the process's arguments, without the program)
    asks for help (``-h`` or ``--help`` before any ``--ros-args``): a node otherwise starts
    and runs with arguments it does not know."""
    argv = list(argv)
    head = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    if "-h" in head or "--help" in head:
        print(usage.strip(), flush=True)
        raise SystemExit(0)


def make_executor(kind):
    """An executor of `kind` (one of :data:`EXECUTORS`; ``inline`` spins a single-threaded one)."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def run_node(make_node, args=None):
    """Create the node with `make_node()` and spin it until Ctrl-C / SIGTERM / shutdown.

    A ``SystemExit`` raised while the node is made (a bad config) is printed as one line and
    ends the process with status 2; a node that sets a ``failure`` text (its realtime loop
    failed) ends it with status 1; any other end is status 0.
    """
    def spin(nodes):
        node, = nodes
        kind = getattr(node, "executor_kind", "single_threaded")
        executor = make_executor(kind)
        executor.add_node(node)
        if kind == "inline" and getattr(node, "run_inline", None) is not None:
            node.run_inline(executor)
        else:
            executor.spin()
    run_nodes(lambda keep: keep(make_node()), spin, args)


def run_nodes(make_nodes, spin, args=None):
    """Create nodes with ``make_nodes(keep)``, which passes each node it makes to ``keep``,
    and run ``spin(nodes)`` (the nodes in the order made) until Ctrl-C / SIGTERM / shutdown;
    then destroy them, the last made first (one made before another's ``SystemExit`` too).
    Exit statuses as :func:`run_node`'s."""
    rclpy.init(args=args)
    nodes = []
    try:
        make_nodes(nodes.append)
        spin(nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # a message taken while the context shuts down (SIGINT in the middle of a take):
        # the end of the run, not an error; anything else is raised again
        if rclpy.ok():
            raise
    except SystemExit as exc:
        print(exc, flush=True)
        raise SystemExit(2) from None
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    if any(getattr(node, "failure", None) for node in nodes):
        raise SystemExit(1)
