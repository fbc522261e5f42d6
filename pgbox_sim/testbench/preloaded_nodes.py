"""The bench's own node processes forked from a server that has imported them already.

A case of the bench starts gearbox_sim and the example controller (or the two composed) as
processes of their own; each imported rclpy, numpy, scipy, the message types and pgbox_sim
anew, about 0.6 s of CPU a case on this project's VM (docs/measured.md), which a suite of
short cases pays again and again. The standard library's fork server
(:mod:`multiprocessing`'s ``forkserver`` start method) imports the node modules once, in a
process of its own started by the bench (before any middleware thread exists, so that a fork
of it is safe), and forks a child of it for each node process: the child has everything
imported and runs the module's ``main()`` as ``python -m MODULE ARGS`` would, with the case's
environment, its output in the case's log, in a session of its own (a signal to its process
group reaches it as it reaches a process the bench started itself).

:func:`start` returns a :class:`ForkedProcess`, whose ``poll``, ``wait``, ``pid`` and
``returncode`` are those of :class:`subprocess.Popen`.
"""
import importlib
import multiprocessing
import os
import subprocess
import sys
import time

#: the modules the server imports, and the only ones :func:`start` runs
MODULES = ("pgbox_sim.controller_node.lockstep_container", "pgbox_sim.node.gearbox_node",
           "pgbox_sim.controller_node.shift_controller_node")

SESSION_TIMEOUT_S = 30.0   # [s] wall: a forked child makes its session in this time
_context = None


def _server():
    global _context
    if _context is None:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(list(MODULES))
        _context = context
    return _context


def runs(args):
    """Whether :func:`start` runs the command line `args` (``[python, -m, MODULE, ...]`` with
    this interpreter and one of :data:`MODULES`)."""
    return len(args) >= 3 and args[0] == sys.executable and args[1] == "-m" \
        and args[2] in MODULES


def _child(module, argv, log_path, env):
    """In the forked child: the session, the log, the environment, then the module's
    ``main()`` (each of :data:`MODULES` runs ``main()`` as ``__main__``) on ``sys.argv``."""
    os.setsid()
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    os.close(null)
    os.environ.clear()
    os.environ.update(env)
    sys.argv = [module, *argv]
    importlib.import_module(module).main()


class ForkedProcess:
    """A node process forked by the server (a :class:`multiprocessing.Process`), seen as a
    :class:`subprocess.Popen`: `args`, `pid`, ``poll()``, ``wait(timeout)``, `returncode`."""

    def __init__(self, process, args):
        self._process, self.args = process, args

    @property
    def pid(self):
        return self._process.pid

    @property
    def returncode(self):
        """The exit status (negative: the signal that ended it), None while it runs."""
        return self._process.exitcode

    def poll(self):
        return self._process.exitcode

    def wait(self, timeout=None):
        self._process.join(timeout)
        if self._process.exitcode is None:
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self._process.exitcode


def start(args, log_path, env):
    """Run the command line `args` (:func:`runs` says which) as a child of the server, its
    output into the file `log_path`, with the environment `env` (a mapping).

    Returns
    -------
    ForkedProcess
    """
    if not runs(args):
        raise ValueError(f"preloaded_nodes.start: {args[:3]} is not one of {MODULES}")
    process = _server().Process(target=_child, args=(args[2], list(args[3:]), str(log_path),
                                                    dict(env)), daemon=True)
    process.start()
    # as Popen(start_new_session=True) does: back once the child leads its own group, so
    # that a signal to the group reaches it from the first moment
    end = time.monotonic() + SESSION_TIMEOUT_S
    while process.exitcode is None and _group(process.pid) != process.pid:
        if time.monotonic() > end:
            process.kill()
            raise OSError(f"{args[2]}: the forked process made no session of its own in "
                          f"{SESSION_TIMEOUT_S:g} s")
        time.sleep(0.0005)
    return ForkedProcess(process, list(args))


def _group(pid):
    try:
        return os.getpgid(pid)
    except ProcessLookupError:   # ended already
        return pid
