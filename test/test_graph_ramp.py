"""trajectory_node with ``start_ramp_s``: the published reference starts from rest."""

import pytest
from std_srvs.srv import Trigger

from omni_polar_msgs.msg import PolarReference
from rosproc import Listener, executable, start, stop, wait_for

pytestmark = pytest.mark.graph


def test_published_reference_starts_from_rest_and_reaches_its_rate(tmp_path):
    # A circle r = 0.2 tracked at phi_d' = 0.5 rad/s with a 1 s ramp: phi_d' published
    # rises from 0 (tau' = w(0) = 0) to 0.5 after 1 s of reference time, never above.
    log = tmp_path / "trajectory.log"
    proc = start([executable("trajectory_node"), "--ros-args", "-p", "scenario:=''",
                  "-p", "curve:='0.2'", "-p", "phi_rate:=0.5", "-p", "start_ramp_s:=1.0",
                  "-p", "autostart:=false"], 93, log_path=log)
    lis = Listener(93, {"reference": PolarReference})
    clients = {n: lis.node.create_client(Trigger, f"/trajectory_node/{n}")
               for n in ("start", "restart")}

    def trigger(name):
        assert clients[name].wait_for_service(timeout_sec=20.0), log.read_text()
        future = clients[name].call_async(Trigger.Request())
        assert wait_for(future.done, 10.0) and future.result().success

    try:
        # Start, and once messages flow (the link is up) restart: the ramp starts again
        # at reference time 0 and this listener sees all of it.
        trigger("start")
        assert wait_for(lambda: len(lis.get("reference")) > 5, 20.0), log.read_text()
        trigger("restart")

        def after_restart():
            refs = [m for _, m in lis.get("reference")]
            drops = [i for i in range(1, len(refs))
                     if refs[i].reference_time < refs[i - 1].reference_time]
            return refs[drops[-1]:] if drops else []

        assert wait_for(lambda: any(m.reference_time > 1.6 for m in after_restart()), 20.0)
        refs = after_restart()
        ramp = [m for m in refs if m.reference_time <= 0.95]
        late = [m for m in refs if m.reference_time > 1.5]
        assert len(ramp) > 50  # 100 Hz over the ramp
        assert all(0.0 <= m.z_d_dot[1] < 0.5 for m in ramp)
        assert min(m.z_d_dot[1] for m in ramp) < 0.01  # from rest
        rates = [m.z_d_dot[1] for m in ramp]
        assert rates == sorted(rates)  # rising all the way
        assert late and all(m.z_d_dot[1] == pytest.approx(0.5) for m in late)
    finally:
        for c in clients.values():
            lis.node.destroy_client(c)
        lis.close()
        assert stop(proc) == 0
