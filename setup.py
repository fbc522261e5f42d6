"""ament_python package pgbox_sim: real-time simulation of a six-speed planetary gearbox."""
from glob import glob
from pathlib import Path

from setuptools import Extension, find_packages, setup

PACKAGE = "pgbox_sim"


def config_files():
    """config/ and every folder below it (gearboxes, scenarios per box, params, the bench's
    DDS profile) to share/."""
    files = glob("config/**/*.yaml", recursive=True) + glob("config/**/*.xml", recursive=True)
    folders = sorted({str(Path(p).parent) for p in files})
    return [(f"share/{PACKAGE}/{folder}", sorted(glob(f"{folder}/*.yaml") +
                                                glob(f"{folder}/*.xml")))
            for folder in folders]


# The nominal model step in C (pgbox_sim/model/step_kernel.py). Optional: where it cannot be
# built, the package installs without it and the simulator runs its Python path.
# -ffp-contract=off: no fused multiply-add, whatever CFLAGS or compiler (clang fuses within a
# statement by default): each operation rounds as Python's does, so that the compiled twins
# of the Python paths give the same doubles on any host (test/model/test_step_kernel.py).
# Its parts stand beside their Python twins (pgbox_sim/model/kernel/): the gearbox step and the
# module, the state's outputs, the hydraulics, the thermal network, the road load.
KERNEL_PARTS = ["gearbox_step", "outputs", "hydraulics", "thermal", "vehicle"]
STEP_KERNEL = Extension(f"{PACKAGE}.model._step_kernel",
                        [f"pgbox_sim/model/kernel/{part}.c" for part in KERNEL_PARTS],
                        depends=glob("pgbox_sim/model/kernel/*.h"),
                        extra_compile_args=["-O2", "-std=c99", "-fno-fast-math",
                                            "-ffp-contract=off"],
                        optional=True)

# The example controller's hot loops in C (pgbox_sim/control/kernel/), each beside its Python
# twin, the same flags and for the same reason; optional: the controller falls back to Python.
CONTROL_KERNEL = Extension(f"{PACKAGE}.control._control_kernel",
                           ["pgbox_sim/control/kernel/plates.c"],
                           extra_compile_args=["-O2", "-std=c99", "-fno-fast-math",
                                               "-ffp-contract=off"],
                           optional=True)

# The state's publisher thread in C (pgbox_sim/node/state_publisher.py). Optional as well: the
# node falls back to a Python thread.
STATE_SENDER = Extension(f"{PACKAGE}.node._state_sender", ["pgbox_sim/node/_state_sender.c"],
                         extra_compile_args=["-O2", "-std=gnu99"], extra_link_args=["-pthread"],
                         optional=True)

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    ext_modules=[STEP_KERNEL, CONTROL_KERNEL, STATE_SENDER],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *config_files(),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools", "numpy", "scipy", "pyyaml"],
    zip_safe=True,
    maintainer="pgbox_sim developers",
    maintainer_email="pgbox-sim@example.com",
    description="Real-time ROS 2 simulation of a six-speed planetary automatic gearbox "
                "(Lagrange equations with undetermined multipliers, exact clutch stick-slip).",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "pgbox-sim = pgbox_sim.cli.main:main",
            "gearbox_sim = pgbox_sim.node.gearbox_node:main",
            "shift_controller = pgbox_sim.controller_node.shift_controller_node:main",
            "pgbox-record = pgbox_sim.recording.record:main",
        ],
        # pytest SUITE.yaml: each case of a test-bench suite a test item (docs/testing.md)
        "pytest11": ["pgbox_sim = pgbox_sim.testbench.pytest_plugin"],
    },
)
