"""``bringup --sim --teleop``: cmd_vel drives the robot through the law (sim backend).

The robot starts at the demo's pose (x = 0.01 m, theta = 0: body x is odom x) on
the pole's doorstep. Moves are judged on ``odom`` (the product's odometry), the
stop deadline on the stamps of ``odom`` against those of the commands (one
machine, one system clock), never on this listener's arrival times.
"""

import math
import time

import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry

from omni_polar_msgs.msg import ControllerState, PolarReference
from rosproc import Listener, executable, start, stop, wait_for

pytestmark = pytest.mark.graph
DOMAIN = 63
RATE_HZ = 20.0
TIMEOUT_S = 0.5   # trajectory_node cmd_vel_timeout_s (default)
ACCEL = 0.2       # max_linear_accel [m/s^2] (default)


def _stamp(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


class Teleop:
    def __init__(self, tmp_path):
        self.log = tmp_path / "bringup.log"
        self.proc = start([executable("bringup"), "--sim", "--teleop", "--status-period", "0"],
                          DOMAIN, log_path=self.log)
        self.lis = Listener(DOMAIN, {"odom": Odometry, "reference": PolarReference,
                                     "controller_state": ControllerState})
        self.pub = self.lis.node.create_publisher(TwistStamped, "cmd_vel", 10)

    def twist(self, vx=0.0, vy=0.0, wz=0.0):
        msg = TwistStamped()
        msg.header.stamp = self.lis.node.get_clock().now().to_msg()
        msg.header.frame_id = "base_link"
        msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = vx, vy, wz
        self.pub.publish(msg)
        return _stamp(msg.header.stamp)

    def drive(self, seconds, vx=0.0, vy=0.0, wz=0.0):
        """Publish at 20 Hz for ``seconds`` (paced on a deadline); return the last stamp."""
        t0 = time.monotonic()
        last = None
        for i in range(round(seconds * RATE_HZ)):
            time.sleep(max(0.0, t0 + i / RATE_HZ - time.monotonic()))
            last = self.twist(vx, vy, wz)
        time.sleep(max(0.0, t0 + seconds - time.monotonic()))
        return last

    def odom(self):
        return [m for _, m in self.lis.get("odom")]

    def xy(self):
        p = self.odom()[-1].pose.pose.position
        return p.x, p.y

    def close(self):
        self.lis.node.destroy_publisher(self.pub)
        self.lis.close()
        assert stop(self.proc) == 0, self.log.read_text()


@pytest.fixture(scope="module")
def teleop(tmp_path_factory):
    g = Teleop(tmp_path_factory.mktemp("teleop"))
    try:
        # bringup starts the reference once the graph flows; then the controller's soft
        # start (2 s) ends, the robot at rest.
        assert wait_for(lambda: len(g.lis.get("reference")) > 20, 25.0), g.log.read_text()
        n = len(g.lis.get("controller_state"))
        assert wait_for(lambda: any(not m.flags & ControllerState.FLAG_SOFT_START
                                    for _, m in g.lis.get("controller_state")[n:]), 5.0)
        # The listener's odom subscription may match later than the others (discovery
        # order): the moves are judged on odom, so it must flow before the first one.
        assert wait_for(lambda: len(g.lis.get("odom")) > 5, 10.0), g.log.read_text()
        yield g
    finally:
        g.close()


def _moved(g, **twist):
    x0, y0 = g.xy()
    g.drive(2.0, **twist)
    g.twist()  # a zero twist
    time.sleep(1.0)  # 0.5 s to stop, and the law's lag
    x1, y1 = g.xy()
    print(f"moved dx = {x1 - x0:.4f} m, dy = {y1 - y0:.4f} m for {twist}")
    return x1 - x0, y1 - y0


def test_linear_y_then_x_move_the_robot_by_the_commanded_distance(teleop):
    # Sideways first, from r = 0.01 m: tangential to the pole, phi_d' up to ~5 rad/s.
    dx, dy = _moved(teleop, vy=0.1)
    assert dy == pytest.approx(0.2, abs=0.03) and abs(dx) < 0.01, (dx, dy)
    dx, dy = _moved(teleop, vx=0.1)
    assert dx == pytest.approx(0.2, abs=0.03) and abs(dy) < 0.01, (dx, dy)
    refs = [m for _, m in teleop.lis.get("reference")]
    assert all(math.isfinite(v) for m in refs for v in (*m.z_d, *m.z_d_dot, *m.z_d_ddot))


def test_without_commands_the_robot_stops_within_timeout_and_deceleration(teleop):
    t_last = teleop.drive(1.0, vx=0.1)  # then nothing: the publisher stops
    time.sleep(2.0)
    rows = [(_stamp(m.header.stamp), math.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y))
            for m in teleop.odom()]
    after = [(t, v) for t, v in rows if t > t_last]
    assert after and after[-1][0] > t_last + 1.5, "odom did not flow"
    assert max(v for t, v in rows if t_last - 0.5 < t <= t_last) > 0.05  # it was moving
    moving = [t for t, v in after if v >= 0.01]
    rest = moving[-1] if moving else t_last
    print(f"at rest {rest - t_last:.3f} s after the last command")
    # The reference: at most the timeout, then 0.1 / 0.2 = 0.5 s of braking; the robot
    # follows within 0.3 s more (the law's lag and the odometry's).
    assert rest - t_last <= TIMEOUT_S + 0.1 / ACCEL + 0.3, (rest - t_last)


def test_nan_inf_and_huge_commands_are_refused_by_name_without_motion(teleop):
    time.sleep(0.5)
    x0, y0 = teleop.xy()
    n0 = len(teleop.odom())
    # Each 1.2 s apart: the warning is throttled to one a second.
    for twist in ({"vx": math.nan}, {"vy": math.inf}, {"wz": 1e9}):
        teleop.drive(0.4, **twist)
        time.sleep(0.8)
    x1, y1 = teleop.xy()
    assert math.hypot(x1 - x0, y1 - y0) < 0.002, (x1 - x0, y1 - y0)
    speeds = [math.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y)
              for m in teleop.odom()[n0:]]
    assert speeds and max(speeds) < 0.01
    log = teleop.log.read_text()
    for name in ("linear.x = nan", "linear.y = inf", "angular.z = 1e+09"):
        assert name in log, log[-3000:]
    assert log.count("cmd_vel refused") <= 6  # 24 refused: throttled
