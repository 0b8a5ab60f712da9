"""ros_adapter's planar conversions: a geometry_msgs/Pose and a ROS 6x6 covariance to and from (x, y, yaw) and 3x3."""
import math

from rsb_common.ros_adapter import covariance36, planar_covariance, planar_to_pose, pose_to_planar


def test_pose_round_trip():
    for pose in [(1.5, -6.0, 0.0), (-3.0, 2.0, math.pi / 2), (0.0, 0.0, -2.9)]:
        back = pose_to_planar(planar_to_pose(*pose))
        assert all(math.isclose(a, b, abs_tol=1e-12) for a, b in zip(back, pose, strict=True))


def test_covariance_round_trip_and_layout():
    c3 = [[0.04, 0.01, 0.002], [0.01, 0.05, 0.003], [0.002, 0.003, 0.0009]]
    full = covariance36(c3, unestimated=1e6)
    assert len(full) == 36 and full[0] == 0.04 and full[1] == 0.01 and full[5] == 0.002 and full[35] == 0.0009
    assert full[14] == full[21] == full[28] == 1e6 and full[2] == 0.0
    assert planar_covariance(full) == c3
