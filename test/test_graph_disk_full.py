"""A full disk: the recorder stops, says why, and leaves a bag that reads.

The recorder runs in a mount namespace of its own (``unshare -m``) on a
small tmpfs, beside a ``bringup --sim`` graph outside it: only the bag's disk
is small, DDS (the network and /dev/shm) is the machine's. With 2 MiB on the
tmpfs and ``--min-free-mb 1.5`` it must stop after about half a MiB of
messages with `EXIT_DISK_FULL`, an ERROR on ``/diagnostics`` naming the disk,
and a closed bag (``metadata.yaml``) that ``bag_report``'s reader opens, its
last reading within a check period (0.5 s) plus a stall of the stop.
The tmpfs goes with the namespace, so the bag is copied out inside it.
"""

import shlex
import shutil
import subprocess

import pytest

from rosproc import Listener, executable, ros_env, start, stop, wait_for

pytestmark = pytest.mark.graph
DOMAIN = 181


def _can_mount():
    if shutil.which("unshare") is None:
        return False
    cmd = "d=$(mktemp -d) && mount -t tmpfs -o size=1m tmpfs $d && umount $d && rmdir $d"
    run = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", cmd],
                         capture_output=True, timeout=10, check=False)
    return run.returncode == 0


@pytest.mark.skipif(not _can_mount(), reason="needs mount namespaces (root, unshare -m)")
def test_a_full_disk_stops_the_recorder_with_a_readable_bag(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray

    from omni_polar_control.cli.recorder import EXIT_DISK_FULL
    from omni_polar_control.cli.report import read_bag

    mnt, out = tmp_path / "small_disk", tmp_path / "copied"
    mnt.mkdir()
    record = shlex.quote(str(executable("record")))
    script = (f"mount -t tmpfs -o size=2m tmpfs {mnt} && "
              f"{record} {mnt}/bag --min-free-mb 1.5; rc=$?; "
              f"cp -r {mnt}/bag {out}; exit $rc")
    listener = Listener(DOMAIN, {"/diagnostics": DiagnosticArray})
    graph = start([executable("bringup"), "--sim", "--status-period", "0", "--duration", "60"],
                  DOMAIN, log_path=tmp_path / "bringup.log")
    try:
        rec = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script],
                             env=ros_env(DOMAIN), capture_output=True, text=True, timeout=60,
                             check=False)
        assert rec.returncode == EXIT_DISK_FULL, rec.stdout + rec.stderr
        assert "recording stopped" in rec.stderr and "readable" in rec.stderr, rec.stderr

        def disk_error():
            return any(s.level == s.ERROR and s.name == "bag_recorder: disk"
                       for _, m in listener.get("/diagnostics") for s in m.status)

        assert wait_for(disk_error, 5.0), "no ERROR from the recorder on /diagnostics"
        assert (out / "metadata.yaml").is_file()
        states = read_bag(out)["wheel_states"]
        assert len(states) > 100, len(states)  # it recorded before it stopped
        t = [s for s, _ in states]
        # Nothing missing in the middle: best-effort readings at 100 Hz, no hole over 0.5 s.
        assert max(b - a for a, b in zip(t, t[1:])) < 0.5
        assert graph.poll() is None  # the graph itself went on (its safety is its own)
    finally:
        listener.close()
        stop(graph)
