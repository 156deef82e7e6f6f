"""Real-time options of a process on the robot PC, free of ROS: off by default.

Parameters of every node on the critical path (hardware, odometry,
controller; ``bringup --single-process`` applies the hardware node's to its
one process):

- ``realtime_priority`` (0 = off, 1-99): SCHED_FIFO at that priority
  through ``os.sched_setscheduler``. A FIFO thread runs before every normal
  one, so the sample chain is not queued behind other work; a FIFO loop that
  never sleeps would starve the machine, which these nodes do not do (they
  block in the executor's wait).
- ``cpu_affinity`` ("" = off, e.g. "1" or "0,1"): the CPUs the process may
  run on (``os.sched_setaffinity``), to keep it off a core that serves
  interrupts or other loads.
- ``lock_memory`` (false): ``mlockall(MCL_CURRENT | MCL_FUTURE)`` through
  ctypes, so no page of the process is swapped out under the loop. Python
  still allocates as it runs; locking keeps those pages resident too.

- ``cpu_dma_latency_us`` (-1 = off, 0-10000): a PM QoS request through
  ``/dev/cpu_dma_latency``, held while the process runs: no CPU sleeps in
  an idle state it takes longer than that to wake from. Every sample wakes a
  process on another core, and a core in a deep idle state (or a virtual
  CPU halted by its hypervisor) wakes late: on a 2-core VM at 100 Hz, 0
  took the graph's read->write p50 from 3.2-3.5 ms to 2.1-3.0 ms. The
  request is system-wide, so one process of the graph is enough.

A fifth row, ``executor`` ("events", default, or "single_threaded"), picks
the executor of the node's loop (`omni_polar_control.nodes.ros_shutdown.make_executor`).

Each of the four is applied once at start, before the loop; the first three
to every thread the process has then (the executor's and the DDS
middleware's; threads started later inherit it), the PM QoS request for as
long as the process lives; a refusal raises
`RealtimeError` naming the parameter and what to change (``ulimit -r``,
``ulimit -l``, ``CAP_SYS_NICE``, ``CAP_IPC_LOCK``): a robot that asked for a
real-time loop must not silently run without one.
"""

import ctypes
import ctypes.util
import errno
import os
import struct
import threading

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.params.param_table import Param

#: The executor of a node's loop: also a row of the nodes off the critical path.
EXECUTOR = Param("executor", "events", "events: rclpy's EventsExecutor (about 0.3 ms less "
                 "CPU per message); single_threaded: the SingleThreadedExecutor", "-",
                 read_only=True, choices=("events", "single_threaded"))
#: The rows each node on the critical path appends to its parameter table.
REALTIME = (
    Param("realtime_priority", 0, "SCHED_FIFO priority of the process; 0 = normal scheduling "
          "(needs ulimit -r or CAP_SYS_NICE)", "-", 0, 99, True),
    Param("cpu_affinity", "", "CPUs the process may run on, e.g. '1' or '0,1'; '' = any",
          "-", read_only=True),
    Param("lock_memory", False, "mlockall: keep every page of the process in RAM "
          "(needs ulimit -l or CAP_IPC_LOCK)", "-", read_only=True),
    Param("cpu_dma_latency_us", -1, "PM QoS: CPUs wake from idle within this while the "
          "process runs (/dev/cpu_dma_latency; 0 = no deep idle states); -1 = off (needs "
          "write access to /dev/cpu_dma_latency)", "us", -1, 10000, True),
    EXECUTOR,
)
#: The rows `apply` acts on (``executor`` is the node's main loop's choice).
NAMES = ("realtime_priority", "cpu_affinity", "lock_memory", "cpu_dma_latency_us")
#: The kernel's PM QoS device for the CPUs' wake-up latency.
PM_QOS_DEVICE = "/dev/cpu_dma_latency"
_held = []  # the open PM QoS requests: closing the file would withdraw one

_MCL_CURRENT, _MCL_FUTURE = 1, 2


class RealtimeError(ParameterError):
    """A real-time option was refused by the operating system.

    Parameters
    ----------
    name : str
        The parameter, e.g. ``"realtime_priority"``.
    value : object
        Its value.
    reason : str
        What the system said and what to change.
    """

    def __init__(self, name, value, reason):
        super().__init__(name, value, reason)
        self.args = (f"{name}={value!r} {reason}",)

    def __str__(self):
        return self.args[0]


def parse_cpus(text):
    """Return the CPU set of a ``cpu_affinity`` value ("" = None: no change).

    Raises
    ------
    ParameterError
        Not a comma list of CPU numbers and ``a-b`` ranges.
    """
    text = str(text).strip()
    if not text:
        return None
    cpus = set()
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            cpus.update(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise ParameterError("cpu_affinity", text, "must be CPU numbers like '1' or '0,2-3'") \
            from None
    if not cpus or min(cpus) < 0:
        raise ParameterError("cpu_affinity", text, "must name CPUs >= 0")
    return cpus


def apply(values):
    """Apply the options in ``values`` (``{name: value}``, missing = off) to this process.

    Returns
    -------
    list of str
        What was applied, for the node's log ("" parts left out).

    Raises
    ------
    RealtimeError
        The system refused one; the message names the parameter, the value
        and the limit to raise.
    """
    done = []
    cpus = parse_cpus(values.get("cpu_affinity", ""))
    if cpus is not None:
        try:
            for tid in _threads():
                os.sched_setaffinity(tid, cpus)
        except OSError as e:
            raise RealtimeError("cpu_affinity", values["cpu_affinity"],
                                f"was refused ({e.strerror}): name CPUs this machine has "
                                f"({sorted(os.sched_getaffinity(0))} allowed now)") from None
        done.append(f"cpu_affinity {sorted(cpus)}")
    if values.get("lock_memory", False):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
            err = ctypes.get_errno()
            raise RealtimeError("lock_memory", True,
                                f"was refused ({os.strerror(err)}): raise the locked-memory "
                                "limit (ulimit -l unlimited, or memlock in "
                                "/etc/security/limits.conf) or grant CAP_IPC_LOCK")
        done.append("memory locked")
    wake = int(values.get("cpu_dma_latency_us", -1))
    if wake >= 0:
        hold_wake_latency(wake)
        done.append(f"cpu_dma_latency {wake} us")
    prio = int(values.get("realtime_priority", 0))
    if prio:
        try:
            for tid in _threads():
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(prio))
        except OSError as e:
            why = "operation not permitted" if e.errno == errno.EPERM else e.strerror
            raise RealtimeError("realtime_priority", prio,
                                f"was refused ({why}): SCHED_FIFO needs a real-time "
                                f"priority limit of at least {prio} (ulimit -r {prio}, or "
                                "rtprio in /etc/security/limits.conf) or CAP_SYS_NICE") \
                from None
        done.append(f"SCHED_FIFO priority {prio}")
    return done


def hold_wake_latency(microseconds, device=None):
    """Ask the kernel to keep the CPUs' wake-up latency under ``microseconds`` [us].

    The request holds while this process keeps the device open (until it
    exits). Raises `RealtimeError` (``cpu_dma_latency_us``) when the device
    cannot be written.
    """
    device = device or PM_QOS_DEVICE
    try:
        fd = os.open(device, os.O_WRONLY)
        try:
            os.write(fd, struct.pack("i", int(microseconds)))
        except OSError:
            os.close(fd)
            raise
    except OSError as e:
        raise RealtimeError("cpu_dma_latency_us", microseconds,
                            f"was refused ({device}: {e.strerror}): run as root, or give "
                            "the robot's user write access to it (a udev rule)") from None
    _held.append(fd)


def _threads():
    """Return the thread ids of this process (Linux: /proc/self/task), the caller's first."""
    own = threading.get_native_id()
    try:
        tids = sorted(int(n) for n in os.listdir("/proc/self/task"))
    except OSError:
        return [0]
    return [own] + [t for t in tids if t != own]
