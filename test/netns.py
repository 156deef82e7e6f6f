"""Hosts on one machine: network namespaces, for DDS over a link or over UDP alone.

`TwoHosts` makes a ``robot`` and a ``laptop`` namespace (names unique to the
run), joins them with a veth pair (10.201.0.1/24 and .2, multicast routed on
it: DDS discovery needs that), starts processes inside either with
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (allowed only there: the pair leads
nowhere else, nothing leaves the machine), cuts and restores the link, and on
`close` kills what runs inside and deletes both namespaces.

`Loopback` is one namespace with only its loopback (multicast routed on it):
the graph as the robot runs it, SUBNET discovery with Fast DDS's transports as
chosen (``FASTDDS_BUILTIN_TRANSPORTS``), which rmw_fastrtps ignores under
LOCALHOST (it then adds shared memory itself); nothing can leave it.

Needs root, or else an unprivileged user namespace (``unshare -Urnm``; the
namespaces then live inside it, under a private ``/run``). `support` says which
is available, or why neither is.
"""

import contextlib
import os
import secrets
import shutil
import signal
import subprocess
import sys
import time

from rosproc import ros_env

ADDRESSES = {"robot": "10.201.0.1/24", "laptop": "10.201.0.2/24"}


def _ok(cmd):
    try:
        return subprocess.run(cmd, capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def support():
    """Return ``(mode, why)``: mode ``"root"``, ``"userns"`` or None (why: the reason)."""
    if shutil.which("ip") is None:
        return None, "iproute2 ('ip') is not installed"
    if os.geteuid() == 0:
        return "root", ""
    if shutil.which("unshare") and shutil.which("nsenter") and _ok(
            ["unshare", "-Urnm", "--propagation", "private", "sh", "-c",
             "mount -t tmpfs tmpfs /run && ip netns add probe && ip netns del probe"]):
        return "userns", ""
    return None, ("not root, and this kernel refuses an unprivileged user namespace with "
                  "'ip netns' in it (unshare -Urnm); run as root (CI does)")


class _Namespaces:
    """Named network namespaces made for one run; processes started in them (module doc)."""

    HOSTS = ()

    def __init__(self, mode):
        tag = f"{os.getpid() % 100000}{secrets.token_hex(2)}"
        self.names = {host: f"op{tag}{host[0]}" for host in self.HOSTS}
        self.veth = {host: f"v{tag}{host[0]}" for host in self.HOSTS}
        self.procs = []
        self._holder = None
        self._prefix = []
        if mode == "userns":
            # One user + network + mount namespace owns both hosts; every command enters it.
            self._holder = subprocess.Popen(
                ["unshare", "-Urnm", "--propagation", "private", "sh", "-c",
                 "mount -t tmpfs tmpfs /run && echo up && exec sleep 86400"],
                stdout=subprocess.PIPE, text=True, start_new_session=True)
            if self._holder.stdout.readline().strip() != "up":
                raise RuntimeError("the user namespace holder did not start")
            self._prefix = ["nsenter", "-t", str(self._holder.pid), "-U", "-n", "-m",
                            "--preserve-credentials"]  # our uid is root in there
        self._made = []
        try:
            self._setup()
        except BaseException:
            self.close()
            raise

    def ip(self, *args, check=True):
        """Run ``ip ARGS`` where the namespaces live; return the completed process."""
        out = subprocess.run([*self._prefix, "ip", *args], capture_output=True, text=True,
                             timeout=20)
        if check and out.returncode != 0:
            raise RuntimeError(f"ip {' '.join(args)}: {out.stderr.strip()}")
        return out

    def _setup(self):
        for name in self.names.values():
            self.ip("netns", "add", name)
            self._made.append(name)

    def start(self, host, cmd, domain_id, log_path=None, **extra_env):
        """Start ``cmd`` (list) on ``host`` in its own session; SUBNET discovery there."""
        cmd = [str(c) for c in cmd]
        if cmd[0].endswith(".py") or not os.access(cmd[0], os.X_OK):
            cmd = [sys.executable, *cmd]
        env = ros_env(domain_id, **extra_env)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"  # inside the namespaces only
        out = open(log_path, "wb") if log_path else subprocess.DEVNULL  # noqa: SIM115
        # `ip netns exec` (and nsenter) exec the command: the process keeps this PID.
        proc = subprocess.Popen([*self._prefix, "ip", "netns", "exec", self.names[host], *cmd],
                                env=env, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
        self.procs.append(proc)
        return proc

    def close(self):
        """Stop every process started here, then delete the namespaces (and their links)."""
        from rosproc import stop

        for proc in reversed(self.procs):
            stop(proc)
        for name in self._made:
            # Anything still inside (a grandchild that left its group) is ours too.
            pids = self.ip("netns", "pids", name, check=False).stdout.split()
            for pid in pids:
                with contextlib.suppress(ProcessLookupError, ValueError, PermissionError):
                    os.kill(int(pid), signal.SIGKILL)
            if pids:
                time.sleep(0.1)
            self.ip("netns", "del", name, check=False)
        self._made = []
        if self._holder is not None:
            stop(self._holder, sig=signal.SIGTERM)
            self._holder = None


class Loopback(_Namespaces):
    """One namespace, its loopback only (module doc); start processes on ``"host"``."""

    HOSTS = ("host",)

    def _setup(self):
        super()._setup()
        name = self.names["host"]
        self.ip("-n", name, "link", "set", "lo", "up", "multicast", "on")
        # SUBNET discovery multicasts: routed to the loopback, the only way they have.
        self.ip("-n", name, "route", "replace", "224.0.0.0/4", "dev", "lo")


class TwoHosts(_Namespaces):
    """The two namespaces and their link (see module doc)."""

    HOSTS = ("robot", "laptop")

    def _setup(self):
        super()._setup()
        r, lap = self.veth["robot"], self.veth["laptop"]
        self.ip("link", "add", r, "type", "veth", "peer", "name", lap)
        for host, name in self.names.items():
            dev = self.veth[host]
            self.ip("link", "set", dev, "netns", name)
            self.ip("-n", name, "addr", "add", ADDRESSES[host], "dev", dev)
            self.ip("-n", name, "link", "set", "lo", "up")
            self.ip("-n", name, "link", "set", dev, "up", "multicast", "on")
            self._route(host)

    def _route(self, host):
        # Discovery multicasts: without this route they have no way out of the namespace.
        self.ip("-n", self.names[host], "route", "replace", "224.0.0.0/4", "dev",
                self.veth[host])

    def link(self, up):
        """Restore (``up``) or cut the link, on the robot's side of the pair."""
        self.ip("-n", self.names["robot"], "link", "set", self.veth["robot"],
                "up" if up else "down")
        if up:
            self._route("robot")  # a device going down takes its routes with it


@contextlib.contextmanager
def two_hosts(kind=None):
    """Context manager: a `TwoHosts` (or ``kind``), or a loud skip where none can be made."""
    import pytest

    kind = kind or TwoHosts
    mode, why = support()
    if mode is None:
        pytest.skip(f"{kind.__name__.upper()} TEST NOT RUN: network namespaces unavailable: "
                    f"{why}")
    hosts = kind(mode)
    try:
        yield hosts
    finally:
        hosts.close()
