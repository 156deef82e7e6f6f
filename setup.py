"""Build script of the ament_python package ``omni_polar``.

Executables go to ``lib/omni_polar/`` (setup.cfg) so ``ros2 run omni_polar
<name>`` finds them; the ament index marker and package.xml go to ``share/``.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "omni_polar"

# name -> module:function; every one is a ``ros2 run omni_polar <name>``.
EXECUTABLES = {
    "hardware_node": "omni_polar_hw.hardware_node:main",
    "odometry_node": "omni_polar_control.nodes.odometry_node:main",
    # bringup's hardware process: hardware_node and odometry_node, one executor.
    "hardware_odometry": "omni_polar_control.cli.hardware_process:main",
    "trajectory_node": "omni_polar_control.nodes.trajectory_node:main",
    "controller_node": "omni_polar_control.nodes.controller_node:main",
    "bringup": "omni_polar_control.cli.bringup:main",
    "sim": "omni_polar_control.sim.sim_cli:main",
    "bag_report": "omni_polar_control.cli.report:main",
    "dds_check": "omni_polar_control.cli.dds_check:main",
    "record": "omni_polar_control.cli.recorder:main",
    "identify": "omni_polar_control.cli.identify:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["omni_polar_control*", "omni_polar_hw*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="omni_polar maintainers",
    maintainer_email="maintainers@omni-polar.dev",
    description="Adaptive robust polar-coordinate control of a 3-wheel omni robot",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{k} = {v}" for k, v in EXECUTABLES.items()]},
)
