"""bag_report's pairing: the reference is taken at the pose's stamp (report.py)."""

from types import SimpleNamespace

import numpy as np
import pytest

from omni_polar_control.cli.report import reference_at


def test_reference_is_carried_to_the_pose_stamp_with_its_derivatives():
    # z_d = (1, 2, 3) at t = 10 s moving at (0.1, 0.5, -1) with (2, 0, 4) of acceleration;
    # 20 ms before (a pose read before the reference ticked): z_d - 0.02 z_d' + 0.0002 z_d''.
    msg = SimpleNamespace(z_d=[1.0, 2.0, 3.0], z_d_dot=[0.1, 0.5, -1.0], z_d_ddot=[2.0, 0.0, 4.0])
    z_d, z_d_dot = reference_at(msg, 10.0, 9.98)
    np.testing.assert_allclose(z_d, [1.0 - 0.002 + 0.0004, 2.0 - 0.01, 3.0 + 0.02 + 0.0008],
                               atol=1e-12)
    np.testing.assert_allclose(z_d_dot, [0.1 - 0.04, 0.5, -1.0 - 0.08], atol=1e-12)
    z_d, z_d_dot = reference_at(msg, 10.0, 10.0)  # same stamp: the message as it is
    assert list(z_d) == [1.0, 2.0, 3.0] and list(z_d_dot) == pytest.approx([0.1, 0.5, -1.0])
