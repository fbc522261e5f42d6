"""The import paths of the release before the package was laid out in rooms (``pgbox_sim.tools``,
``pgbox_sim.ros``), kept working for one release: ``import pgbox_sim.tools.suite_run`` gives the
module at its new place (the same module object) with a DeprecationWarning naming that place,
and ``python -m pgbox_sim.tools.cli`` runs it. The benchmarks left the package for
``benchmarks/`` at the repository's root: their old names raise an ImportError that gives the
new command. docs/moved.md has the whole table.
"""
import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import types
import warnings

#: old module (below pgbox_sim) -> its place now (below pgbox_sim)
MOVED = {
    'ros._state_sender': 'node._state_sender',
    'ros.bag': 'recording.bag',
    'ros.bag_repair': 'recording.bag_repair',
    'ros.bag_rows': 'recording.bag_rows',
    'ros.bag_types': 'recording.bag_types',
    'ros.command_intake': 'node.command_intake',
    'ros.command_wire': 'node.command_wire',
    'ros.commands': 'node.commands',
    'ros.cpu_latency': 'node.cpu_latency',
    'ros.fault_services': 'node.fault_services',
    'ros.gearbox_node': 'node.gearbox_node',
    'ros.gearbox_params': 'node.gearbox_params',
    'ros.lockstep_container': 'controller_node.lockstep_container',
    'ros.lockstep_inputs': 'node.lockstep_inputs',
    'ros.lockstep_replies': 'node.lockstep_replies',
    'ros.loop_timing': 'node.loop_timing',
    'ros.loop_trace': 'node.loop_trace',
    'ros.node_main': 'node.node_main',
    'ros.polled': 'node.polled',
    'ros.qos': 'node.qos',
    'ros.realtime_loop': 'node.realtime_loop',
    'ros.record': 'recording.record',
    'ros.service_replies': 'node.service_replies',
    'ros.shift_controller_node': 'controller_node.shift_controller_node',
    'ros.stamps': 'node.stamps',
    'ros.state_message': 'node.state_message',
    'ros.state_publisher': 'node.state_publisher',
    'ros.state_wire': 'node.state_wire',
    'ros.step_stop': 'node.step_stop',
    'tools.bdf': 'analysis.bdf',
    'tools.bench': 'analysis.step_bench',
    'tools.case_record': 'testbench.case_record',
    'tools.cli': 'cli.main',
    'tools.demo': 'cli.demo',
    'tools.gearbox_info': 'analysis.gearbox_info',
    'tools.plotting': 'analysis.plotting',
    'tools.preloaded_nodes': 'testbench.preloaded_nodes',
    'tools.pytest_plugin': 'testbench.pytest_plugin',
    'tools.scoring': 'analysis.scoring',
    'tools.suite_file': 'testbench.suite_file',
    'tools.suite_offline': 'testbench.suite_offline',
    'tools.suite_replay': 'testbench.suite_replay',
    'tools.suite_reports': 'testbench.suite_reports',
    'tools.suite_ros': 'testbench.suite_ros',
    'tools.suite_run': 'testbench.suite_run',
    'tools.sweep_case': 'sweeps.sweep_case',
    'tools.sweep_file': 'sweeps.sweep_file',
    'tools.sweep_report': 'sweeps.sweep_report',
    'tools.sweep_run': 'sweeps.sweep_run',
    'tools.verdicts': 'testbench.verdicts',
}

#: old module (below pgbox_sim) -> the benchmark module now (run from the repository's root)
BENCHMARKS = {
    'tools.bench_boxes': 'benchmarks.model.bench_boxes',
    'tools.bench_controller_node': 'benchmarks.node.bench_controller_node',
    'tools.bench_faults': 'benchmarks.node.bench_faults',
    'tools.bench_feel': 'benchmarks.testbench.bench_feel',
    'tools.bench_lockstep': 'benchmarks.testbench.bench_lockstep',
    'tools.bench_node': 'benchmarks.node.bench_node',
    'tools.bench_offline': 'benchmarks.model.bench_offline',
    'tools.bench_read_run': 'benchmarks.bags.bench_read_run',
    'tools.bench_resend': 'benchmarks.node.bench_resend',
    'tools.bench_state_queue': 'benchmarks.node.bench_state_queue',
    'tools.bench_suite': 'benchmarks.testbench.bench_suite',
    'tools.bench_sweep': 'benchmarks.sweeps.bench_sweep',
    'tools.bench_thermal': 'benchmarks.model.bench_thermal',
    'tools.bench_tick': 'benchmarks.node.bench_tick',
    'tools.flood': 'benchmarks.node.flood',
    'tools.proc_stats': 'benchmarks.proc_stats',
}

OLD_PACKAGES = ("pgbox_sim.tools", "pgbox_sim.ros")


class _Alias(importlib.abc.Loader):
    """Loads an old name as the module at its new place."""

    def __init__(self, target):
        self.target = target

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        name = module.__name__
        if name in OLD_PACKAGES:
            module.__path__ = []   # a package of aliases only
            return
        warnings.warn(f"{name} moved to {self.target}; the old name goes in the next release "
                      f"(docs/moved.md)", DeprecationWarning, stacklevel=2)
        # the import system hands back what sys.modules holds under the name after this
        sys.modules[name] = importlib.import_module(self.target)

    def get_code(self, fullname):   # python -m pgbox_sim.tools.X
        spec = importlib.util.find_spec(self.target)
        return spec.loader.get_code(self.target)


class MovedFinder(importlib.abc.MetaPathFinder):
    """Finds the old names of :data:`MOVED` (and says where the benchmarks went)."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname in OLD_PACKAGES:
            return importlib.machinery.ModuleSpec(fullname, _Alias(None), is_package=True)
        if not fullname.startswith(OLD_PACKAGES):
            return None
        short = fullname[len("pgbox_sim."):]
        if short in MOVED:
            return importlib.machinery.ModuleSpec(fullname, _Alias("pgbox_sim." + MOVED[short]))
        if short in BENCHMARKS:
            raise ImportError(f"{fullname} moved out of the package: from the repository's root, "
                              f"python -m {BENCHMARKS[short]} (docs/moved.md)", name=fullname)
        return None


def install():
    """Put the finder on ``sys.meta_path`` once."""
    if not any(isinstance(f, MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(MovedFinder())
