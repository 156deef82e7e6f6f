"""trajectory_node with ``start_ramp_s``: the reference starts, and resumes, from rest."""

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
               for n in ("start", "restart", "pause")}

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

        # Pause (the robot holds z_d at rest), then resume: the reference leaves the
        # held z_d from rest again, over another ramp.
        trigger("pause")
        assert wait_for(lambda: any(m.kind == PolarReference.KIND_REGULATION
                                    for m in after_restart()), 10.0)
        held = [m for m in after_restart() if m.kind == PolarReference.KIND_REGULATION][-1]
        trigger("start")

        def resumed():
            refs = after_restart()
            last_held = max(i for i, m in enumerate(refs)
                            if m.kind == PolarReference.KIND_REGULATION)
            return refs[last_held + 1:]

        t_held = held.reference_time
        assert wait_for(lambda: any(m.reference_time > t_held + 1.6 for m in resumed()), 20.0)
        refs = resumed()
        ramp = [m for m in refs if m.reference_time <= t_held + 0.95]
        assert len(ramp) > 50
        # The first tick after the resume adds one period (10 ms): phi_d' = 0.5 w(0.01) and
        # phi_d has moved by 0.5 * tau(0.01) (both ~1e-5): continuous with the held value.
        assert ramp[0].z_d_dot[1] < 0.01
        assert ramp[0].z_d[1] == pytest.approx(held.z_d[1], abs=1e-3)
        rates = [m.z_d_dot[1] for m in ramp]
        assert rates == sorted(rates) and all(0.0 <= v < 0.5 for v in rates)
        assert all(m.z_d_dot[1] == pytest.approx(0.5)
                   for m in refs if m.reference_time > t_held + 1.5)
    finally:
        for c in clients.values():
            lis.node.destroy_client(c)
        lis.close()
        assert stop(proc) == 0
