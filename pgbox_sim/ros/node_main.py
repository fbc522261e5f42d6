"""The entry-point shell shared by the pgbox_sim nodes: init, spin, clean shutdown."""
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor


def run_node(make_node, args=None):
    """Create the node with `make_node()` and spin it until Ctrl-C / SIGTERM / shutdown.

    A ``SystemExit`` raised while the node is made (a bad config) is printed as one line and
    ends the process with status 2; any other end is status 0.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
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
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
