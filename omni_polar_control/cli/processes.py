"""Child processes of bringup: each in its own process group, stopped by signal then SIGKILL.

Each child is in a session of its own (bringup's safe stop signals each one
in its order), so a signal to bringup's group does not reach it. If bringup
dies without that stop (SIGKILL, a crash), nobody would signal the children:
on Linux each one is therefore started with a parent-death signal
(``prctl(PR_SET_PDEATHSIG, SIGTERM)``, `_die_with_parent`), kept across its
``exec``. SIGTERM is the children's own clean stop: the hardware node writes
0 V on it and releases the device, the recorder closes its bag.

The children run Fast DDS on UDP alone (`child_env`) unless the user chose its
transports: after a process of the graph was stopped for a second or more
(SIGSTOP, a starved core, a debugger), Fast DDS's shared-memory transport
sometimes left that process deaf to one peer for good, where UDP did not
(docs/results.md, stopped-processes-transports).
"""

import ctypes
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
#: Fast DDS's transports for bringup's children when the user has not chosen them.
DDS_TRANSPORTS = "UDPv4"


def child_env(environ=None):
    """Return the environment of bringup's children: ``environ``, Fast DDS on UDP alone.

    ``FASTDDS_BUILTIN_TRANSPORTS`` is set to `DDS_TRANSPORTS` when it is not set
    and the RMW is Fast DDS (``RMW_IMPLEMENTATION`` unset, the default, or
    ``rmw_fastrtps_*``); set it yourself to choose (``DEFAULT`` keeps shared
    memory). Under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps
    configures its own transports, shared memory among them, and the variable
    changes nothing: the controller's own remedy for a deaf input
    (``deaf_stop_s``) is then what heals.

    Parameters
    ----------
    environ : mapping, optional
        The environment to start from (default: this process's).
    """
    env = dict(os.environ if environ is None else environ)
    rmw = env.get("RMW_IMPLEMENTATION", "")
    if "FASTDDS_BUILTIN_TRANSPORTS" not in env and (not rmw or rmw.startswith("rmw_fastrtps")):
        env["FASTDDS_BUILTIN_TRANSPORTS"] = DDS_TRANSPORTS
    return env


def _parent_death_hook():
    """Return a ``preexec_fn`` that sets SIGTERM as the child's parent-death signal.

    None off Linux. The libc function is looked up here, in the parent: the
    child, between fork and exec, only calls it. If the parent died before the
    call took effect (the child was already re-parented), the child exits at once.
    """
    if not sys.platform.startswith("linux"):
        return None
    prctl = ctypes.CDLL(None, use_errno=True).prctl
    parent = os.getpid()

    def _die_with_parent():
        prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != parent:
            os._exit(1)

    return _die_with_parent


def spawn(cmd, log_dir=None, name=None):
    """Start a child in its own process group (signals reach all of it).

    It gets SIGTERM when this thread's process dies (module doc); call it from
    the main thread, since Linux sends the signal when the creating thread ends.
    """
    out = None
    if log_dir is not None:
        out = open(pathlib.Path(log_dir) / f"{name}.log", "wb")  # noqa: SIM115
    return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT if out else None,
                            start_new_session=True, env=child_env(),
                            preexec_fn=_parent_death_hook())


def stop_process(proc, sig=signal.SIGINT, grace=5.0):
    """Signal ``proc``'s group, wait ``grace`` s, then SIGKILL the group."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        deadline = time.monotonic() + grace
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()
    return proc.returncode


def exit_reason(name, code):
    """Return what a child's exit ``code`` means, as ``": ..."`` ("" when nothing known)."""
    from omni_polar_control.cli.recorder import EXIT_DISK_FULL

    if name == "recorder" and code == EXIT_DISK_FULL:
        return ": the bag's disk is full; the bag is closed and readable up to there"
    return ""


def record_command(out_dir, namespace, ros_args):
    """Return the command that records bringup's topics into the bag ``out_dir``.

    ``ros2 bag record -s mcap`` where the ``ros2`` CLI has it (the robot PC),
    else the project's own ``record``; either way the topics of
    `omni_polar_control.cli.recorder.TOPICS`, under ``namespace`` ("" for none).
    Shared by the multi-process and the single-process graph, so both record the same.
    """
    from omni_polar_control.cli.bringup_args import executable
    from omni_polar_control.cli.recorder import TOPICS

    if shutil.which("ros2") and subprocess.run(["ros2", "bag", "-h"], capture_output=True,
                                               check=False).returncode == 0:
        # Full names: the graph's namespace, whatever the recorder resolves relative ones to.
        ns = f"/{namespace}" if namespace else ""
        topics = [t if t.startswith("/") else f"{ns}/{t}" for t in TOPICS]
        return ["ros2", "bag", "record", "-s", "mcap", "-o", str(out_dir), *topics, *ros_args]
    return executable("record") + [str(out_dir), *ros_args]
