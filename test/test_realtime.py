"""The real-time options: parsed, and refused with a clear error naming the parameter.

The refusal path runs in a child that cannot have them: real-time priority and
locked-memory limits set to 0, and, when the tests run as root, CAP_SYS_NICE
and CAP_IPC_LOCK dropped from its capability sets by ``setpriv`` before it
starts. The child checks that they are gone before it tries anything, so no
test ever switches SCHED_FIFO on.
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.nodes import realtime

REPO = pathlib.Path(__file__).resolve().parents[1]

CHILD = r"""
import json, os, resource, sys
resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
resource.setrlimit(resource.RLIMIT_MEMLOCK, (0, 0))
eff = int(next(l for l in open("/proc/self/status") if l.startswith("CapEff")).split()[1], 16)
if eff >> 23 & 1 or eff >> 14 & 1:  # CAP_SYS_NICE, CAP_IPC_LOCK
    sys.exit(3)  # could be granted: do not try
from omni_polar_control.nodes import realtime
out = {}
for name, value in (("realtime_priority", 10), ("lock_memory", True)):
    try:
        out[name] = "applied: " + ", ".join(realtime.apply({name: value}))
    except realtime.RealtimeError as e:
        out[name] = str(e)
out["policy_is_normal"] = os.sched_getscheduler(0) == os.SCHED_OTHER
print(json.dumps(out))
"""


def run_without_privileges():
    cmd = [sys.executable, "-c", CHILD]
    if os.geteuid() == 0:
        setpriv = shutil.which("setpriv")
        assert setpriv, "running as root: setpriv (util-linux) is needed to drop the caps"
        cmd = [setpriv, "--bounding-set=-sys_nice,-ipc_lock",
               "--inh-caps=-sys_nice,-ipc_lock", *cmd]
    env = {**os.environ, "PYTHONPATH": f"{REPO}:{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env)


def test_refusals_name_the_parameter_and_what_to_change():
    out = run_without_privileges()
    assert out.returncode == 0, (out.returncode, out.stdout, out.stderr)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    prio = res["realtime_priority"]
    assert prio.startswith("realtime_priority=10 was refused"), prio
    assert "ulimit -r 10" in prio and "CAP_SYS_NICE" in prio
    lock = res["lock_memory"]
    assert lock.startswith("lock_memory=True was refused"), lock
    assert "ulimit -l" in lock and "CAP_IPC_LOCK" in lock
    assert res["policy_is_normal"]


def test_cpu_affinity_parses_and_a_missing_cpu_is_refused():
    assert realtime.parse_cpus("") is None
    assert realtime.parse_cpus("1") == {1}
    assert realtime.parse_cpus("0, 2-4") == {0, 2, 3, 4}
    with pytest.raises(ParameterError, match="cpu_affinity"):
        realtime.parse_cpus("one")
    # A CPU this machine does not have: refused before anything changes.
    with pytest.raises(realtime.RealtimeError, match=r"cpu_affinity='4096' was refused"):
        realtime.apply({"cpu_affinity": "4096"})
    assert realtime.apply({}) == []  # all off by default: nothing done


def test_the_hardware_node_offers_the_options_off_by_default():
    from omni_polar_hw.node_config import DEFAULTS, build

    assert {n: DEFAULTS[n] for n in realtime.NAMES} == {
        "realtime_priority": 0, "cpu_affinity": "", "lock_memory": False,
        "cpu_dma_latency_us": -1}
    assert build({"realtime_priority": 20}).realtime["realtime_priority"] == 20
    with pytest.raises(ParameterError, match="realtime_priority"):
        build({"realtime_priority": 100})


def test_the_wake_latency_request_is_written_and_held(tmp_path, monkeypatch):
    # A plain file stands in for /dev/cpu_dma_latency: the kernel reads one native int32.
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    monkeypatch.setattr(realtime, "PM_QOS_DEVICE", str(device))
    held = len(realtime._held)
    assert realtime.apply({"cpu_dma_latency_us": 0}) == ["cpu_dma_latency 0 us"]
    assert device.read_bytes() == (0).to_bytes(4, sys.byteorder)
    assert len(realtime._held) == held + 1  # kept open: closing it would withdraw the request
    os.close(realtime._held.pop())
    assert realtime.apply({"cpu_dma_latency_us": -1}) == []  # off: nothing opened


def test_a_refused_wake_latency_request_names_the_parameter(tmp_path):
    with pytest.raises(realtime.RealtimeError,
                       match=r"cpu_dma_latency_us=0 was refused .*No such file.*udev"):
        realtime.hold_wake_latency(0, device=str(tmp_path / "missing" / "cpu_dma_latency"))
