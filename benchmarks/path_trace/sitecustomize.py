"""Stamp the sample path's stages in every graph process (``bench_stages.py`` sets this up).

Python imports ``sitecustomize`` at start-up from the path; ``bench_stages.py``
puts this folder first on ``PYTHONPATH`` and names a directory in
``OMNI_POLAR_TRACE_DIR``. Then each process wraps the methods below to record
``(stage, wall time)`` and writes them to ``trace_<pid>.txt`` there at exit.
Wall time (CLOCK_REALTIME) is one clock for all processes on the machine. Each
wrapper costs ~1-3 us; without the variable nothing is wrapped.
"""

import atexit
import os
import time

_DIR = os.environ.get("OMNI_POLAR_TRACE_DIR")
#: (module, class, method, stage, stamp after the call instead of before)
POINTS = (
    ("omni_polar_hw.hardware_node", "HardwareNode", "_cycle_inner", "cycle", False),
    ("omni_polar_hw.backends.sim", "SimBackend", "read_counts", "read", True),
    ("omni_polar_control.nodes.odometry_node", "OdometryNode", "on_wheel_sample",
     "odometry", False),
    ("omni_polar_control.nodes.controller_node", "ControllerNode", "on_pose",
     "pose arrives", False),
    ("omni_polar_control.core.control.supervisor", "Supervisor", "run_cycle",
     "control", False),
    ("omni_polar_control.core.control.supervisor", "Supervisor", "_drive", "law", True),
    ("omni_polar_hw.hardware_node", "HardwareNode", "on_command", "command arrives", False),
)


def _install():
    import importlib

    import rclpy.publisher

    events = []

    def dump():
        with open(os.path.join(_DIR, f"trace_{os.getpid()}.txt"), "w") as f:
            f.writelines(f"{stage}\t{t:.6f}\n" for stage, t in events)

    atexit.register(dump)
    publish = rclpy.publisher.Publisher.publish

    def traced_publish(self, msg):
        out = publish(self, msg)
        events.append(("published " + self.topic_name, time.time()))
        return out

    rclpy.publisher.Publisher.publish = traced_publish
    for module, cls_name, name, stage, after in POINTS:
        cls = getattr(importlib.import_module(module), cls_name, None)
        fn = getattr(cls, name, None)
        if fn is None:
            continue  # another version of the code: that stage is not stamped

        def wrapped(*args, _fn=fn, _stage=stage, _after=after, **kwargs):
            if not _after:
                events.append((_stage, time.time()))
                return _fn(*args, **kwargs)
            out = _fn(*args, **kwargs)
            events.append((_stage, time.time()))
            return out

        setattr(cls, name, wrapped)


if _DIR:
    try:
        _install()
    except ImportError as e:  # not a graph process (no ROS here): run untraced
        print(f"path_trace: not tracing: {e}")
