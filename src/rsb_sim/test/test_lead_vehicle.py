"""The lead vehicle (issue 13): trapezoidal station-to-station drive, laser mount, seeded localization error."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rsb_sim.lead_vehicle import LeadVehicle, LeadVehicleParams, PoseNoiseParams, PoseSource, profile_time

P = LeadVehicleParams()                  # 2 m/s, 0.5 m/s^2: max speed is reached beyond 8 m


def analytic(t, start, goal, vmax=P.max_speed, amax=P.max_accel):
    """Rest-to-rest trapezoid written out independently of the module: (x, speed) at t."""
    d, sign = abs(goal - start), math.copysign(1.0, goal - start)
    vp = min(vmax, math.sqrt(amax * d))
    ramp = vp / amax
    total = d / vp + ramp
    if t <= ramp:
        s, v = 0.5 * amax * t * t, amax * t
    elif t <= total - ramp:
        s, v = 0.5 * vp * ramp + vp * (t - ramp), vp
    elif t < total:
        s, v = d - 0.5 * amax * (total - t) ** 2, amax * (total - t)
    else:
        s, v = d, 0.0
    return start + sign * s, sign * v


def drive(vehicle, dt, seconds):
    xs = [vehicle.true_pose[0]]
    for _ in range(int(round(seconds / dt))):
        vehicle.step(dt)
        xs.append(vehicle.true_pose[0])
    return np.array(xs)


def test_profile_time_trapezoid_and_triangle():
    assert profile_time(20.0, 2.0, 0.5) == pytest.approx(20.0 / 2.0 + 2.0 / 0.5)     # cruise 6 s, two 4 s ramps
    assert profile_time(8.0, 2.0, 0.5) == pytest.approx(8.0)                          # just reaches 2 m/s
    assert profile_time(2.0, 2.0, 0.5) == pytest.approx(2.0 * math.sqrt(2.0 / 0.5))   # triangle, peak 1 m/s
    assert profile_time(0.0, 2.0, 0.5) == 0.0


@pytest.mark.parametrize("goal", [50.0, 2.0, -30.0, -1.5])       # long (reaches max speed) and short, both ways
def test_move_reaches_the_goal_exactly_at_profile_time(goal):
    duration = profile_time(abs(goal), P.max_speed, P.max_accel)
    car = LeadVehicle(P, (0.0, -3.0, 0.0))
    assert car.arrived and car.drive_to(goal) == pytest.approx(duration) and not car.arrived
    assert car.time_remaining == pytest.approx(duration) and car.goal == goal
    car.step(duration - 1e-6)
    assert not car.arrived and abs(car.true_pose[0] - goal) < 1e-9 and abs(car.speed) > 0
    car.step(1e-6)
    assert car.arrived and car.true_pose == (goal, -3.0, 0.0) and car.speed == 0.0 and car.goal is None
    car.step(1.0)                                                  # at rest it stays put
    assert car.true_pose == (goal, -3.0, 0.0)


def test_short_move_is_a_triangle_below_max_speed():
    car = LeadVehicle(P, (0.0, 0.0, 0.0))
    car.drive_to(2.0)
    speeds = []
    while not car.arrived:
        car.step(0.001)
        speeds.append(car.speed)
    assert max(speeds) == pytest.approx(math.sqrt(P.max_accel * 2.0), abs=1e-3)
    assert max(speeds) < P.max_speed
    assert len(speeds) == math.ceil(profile_time(2.0, P.max_speed, P.max_accel) / 0.001 - 1e-9)


@pytest.mark.parametrize("goal", [40.0, 3.0, -25.0])
def test_speed_and_acceleration_never_exceed_the_limits(goal):
    dt = 0.001
    car = LeadVehicle(P, (10.0, 0.0, 0.0))
    duration = car.drive_to(10.0 + goal)
    x = drive(car, dt, duration + 0.5)
    v = np.diff(x) / dt
    a = np.diff(v) / dt
    assert np.abs(v).max() <= P.max_speed + 1e-9
    assert np.abs(a).max() <= P.max_accel + 1e-5
    assert np.abs(v).max() == pytest.approx(min(P.max_speed, math.sqrt(P.max_accel * abs(goal))), rel=1e-3)
    assert x[-1] == 10.0 + goal


def test_pose_is_independent_of_the_step_size():
    """Many small steps, and irregular ones, land on the analytic profile to 1e-9 m."""
    fine = LeadVehicle(P, (5.0, 0.0, 0.0))
    fine.drive_to(105.0)                                            # 54 s
    dt = 0.001
    for n in range(1, 60001):
        fine.step(dt)
        if n % 1000 == 0:
            x, v = analytic(n * dt, 5.0, 105.0)
            assert abs(fine.true_pose[0] - x) < 1e-9 and abs(fine.speed - v) < 1e-9
    rough = LeadVehicle(P, (5.0, 0.0, 0.0))
    rough.drive_to(105.0)
    rng = np.random.default_rng(1)
    t = 0.0
    for dt in rng.uniform(0.0, 0.2, 600):
        rough.step(float(dt))
        t += float(dt)
        assert abs(rough.true_pose[0] - analytic(t, 5.0, 105.0)[0]) < 1e-9
    assert fine.true_pose == (105.0, 0.0, 0.0)


def test_heading_pi_drives_forwards_towards_minus_x_and_reverses_towards_plus_x():
    car = LeadVehicle(P, (100.0, 2.0, math.pi))
    car.drive_to(80.0)
    car.step(1.0)
    assert car.speed == pytest.approx(P.max_accel) and car.true_pose[0] < 100.0
    car.step(60.0)
    car.drive_to(90.0)
    car.step(1.0)
    assert car.speed == pytest.approx(-P.max_accel) and car.true_pose[1:] == (2.0, math.pi)


def test_stop_brakes_at_max_accel_and_drops_the_goal():
    car = LeadVehicle(P, (0.0, 0.0, 0.0))
    car.drive_to(100.0)
    car.step(10.0)                                                  # cruising at 2 m/s, at x = 16 m
    assert car.stop() == pytest.approx(P.max_speed / P.max_accel)
    assert car.goal == pytest.approx(16.0 + P.max_speed ** 2 / (2 * P.max_accel))
    car.step(2.0)
    assert car.speed == pytest.approx(1.0)
    car.step(2.0)
    assert car.arrived and car.true_pose[0] == pytest.approx(20.0) and car.stop() == 0.0


def test_drive_to_while_moving_is_refused():
    car = LeadVehicle(P, (0.0, 0.0, 0.0))
    car.drive_to(10.0)
    car.step(1.0)
    with pytest.raises(RuntimeError, match="while moving"):
        car.drive_to(20.0)


def test_laser_pose_composes_the_mount_with_the_true_pose():
    mounted = LeadVehicleParams(laser_mount=(1.0, 0.5, math.pi / 2))
    assert LeadVehicle(mounted, (10.0, -3.0, 0.0)).laser_pose == pytest.approx((11.0, -2.5, math.pi / 2))
    assert LeadVehicle(mounted, (10.0, -3.0, math.pi)).laser_pose == pytest.approx((9.0, -3.5, -math.pi / 2))
    # the default mount sits at the vehicle's origin and looks left across the road (+y when driving +x)
    assert LeadVehicle(P, (4.0, -3.0, 0.0)).laser_pose == pytest.approx((4.0, -3.0, math.pi / 2))
    car = LeadVehicle(mounted, (0.0, -3.0, 0.0))
    car.drive_to(20.0)
    car.step(100.0)
    assert car.laser_pose == pytest.approx((21.0, -2.5, math.pi / 2))


@pytest.mark.parametrize("kwargs, field", [
    ({"max_speed": 0.0}, "max_speed"), ({"max_speed": math.inf}, "max_speed"), ({"max_accel": -0.5}, "max_accel"),
    ({"max_accel": float("nan")}, "max_accel"), ({"laser_mount": (0.0, 0.0)}, "laser_mount"),
    ({"laser_mount": (0.0, math.nan, 0.0)}, "laser_mount"), ({"laser_mount": 1.0}, "laser_mount"),
])
def test_bad_vehicle_params_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"LeadVehicleParams: {field} must"):
        LeadVehicleParams(**kwargs)


def test_bad_vehicle_inputs_name_the_input():
    with pytest.raises(ValueError, match="pose0 yaw must lie along the shoulder line"):
        LeadVehicle(P, (0.0, 0.0, 0.3))
    with pytest.raises(ValueError, match="pose0 must be finite"):
        LeadVehicle(P, (math.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="pose0 must be"):
        LeadVehicle(P, (0.0, 0.0))
    car = LeadVehicle(P, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="x_goal must be"):
        car.drive_to(math.inf)
    with pytest.raises(ValueError, match="dt must be"):
        car.step(-0.1)
    for args, name in (((-1.0, 2.0, 0.5), "distance"), ((1.0, 0.0, 0.5), "max_speed"), ((1.0, 2.0, -1), "max_accel")):
        with pytest.raises(ValueError, match=f"{name} must be"):
            profile_time(*args)


# -- localization error ----------------------------------------------------------------------

N = PoseNoiseParams()


def track(source, xs, y=-3.0, yaw=0.0):
    return np.array([source.measure((x, y, yaw)) for x in xs])


def test_same_seed_same_sequence_different_seed_different():
    xs = np.linspace(0.0, 50.0, 30)
    a, b, c = (track(PoseSource(N, s), xs) for s in (7, 7, 8))
    assert np.array_equal(a, b) and not np.allclose(a, c)
    d = track(PoseSource(N, np.random.default_rng(7)), xs)         # a Generator seeded alike: the same sequence
    assert np.array_equal(a, d)


def test_white_part_has_the_configured_mean_and_std():
    """At rest the drift stays zero: measure - true is the white part."""
    source = PoseSource(N, 3)
    err = track(source, np.full(20000, 12.0), y=-3.0, yaw=math.pi) - (12.0, -3.0, 0.0)
    err[:, 2] = np.angle(np.exp(1j * (err[:, 2] - math.pi)))        # yaw error, wrapped
    sigma = np.array([N.gnss_sigma, N.gnss_sigma, N.yaw_sigma])
    assert np.all(np.abs(err.mean(axis=0)) < 0.1 * sigma)
    assert err.std(axis=0) == pytest.approx(sigma, rel=0.1)
    assert source.drift == (0.0, 0.0, 0.0)
    assert np.array_equal(source.covariance, np.diag(sigma ** 2))


def test_scale_error_gives_along_track_drift_proportional_to_distance():
    source = PoseSource(PoseNoiseParams(gnss_sigma=0.0, yaw_sigma=0.0, heading_walk=0.0), 11)
    assert source.scale_error != 0.0
    err = track(source, np.linspace(0.0, 200.0, 41)) - np.column_stack([np.linspace(0.0, 200.0, 41), np.full(41, -3.0),
                                                                        np.zeros(41)])
    assert err[:, 0] == pytest.approx(source.scale_error * np.linspace(0.0, 200.0, 41), abs=1e-12)
    assert np.all(err[:, 1:] == 0.0)
    back = source.measure((0.0, -3.0, 0.0))                         # driving back cancels a scale error
    assert back[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("calls", [1, 10])
def test_drift_grows_with_distance_as_covariance_at_says(calls):
    """Over many seeds, measure - true after d metres matches covariance_at(d), however often measure is called."""
    seeds, distances = 2000, (25.0, 100.0)
    errs, drifts = {d: [] for d in distances}, {d: [] for d in distances}
    for seed in range(seeds):
        source = PoseSource(N, seed + 1000 * calls)
        source.measure((0.0, -3.0, 0.0))
        start = 0.0
        for d in distances:
            for x in np.linspace(start, d, calls + 1)[1:]:
                reported = source.measure((x, -3.0, 0.0))
            start = d
            errs[d].append(np.subtract(reported, (d, -3.0, 0.0)))
            drifts[d].append(source.drift)
    for d in distances:
        cov = np.cov(np.array(errs[d]).T)
        expect = source.covariance_at(d)
        assert np.sqrt(np.diag(cov)) == pytest.approx(np.sqrt(np.diag(expect)), rel=0.1)
        corr = cov[1, 2] / math.sqrt(cov[1, 1] * cov[2, 2])
        assert corr == pytest.approx(expect[1, 2] / math.sqrt(expect[1, 1] * expect[2, 2]), abs=0.1)
    # the drift alone: along-track std ~ d, cross-track ~ d^1.5, heading bias ~ d^0.5 (4x the distance here)
    growth = np.std(drifts[100.0], axis=0) / np.std(drifts[25.0], axis=0)
    assert growth == pytest.approx([4.0, 8.0, 2.0], rel=0.1)
    # the figures of the module docstring: about 1 m along and 0.58 m across after 100 m (drift only)
    drift = source.covariance_at(100.0) - source.covariance
    assert math.sqrt(drift[0, 0]) == pytest.approx(1.0) and math.sqrt(drift[1, 1]) == pytest.approx(0.577, abs=1e-3)


def test_covariance_at_rotates_with_the_heading():
    source = PoseSource(N, 0)
    east, north = source.covariance_at(50.0, 0.0), source.covariance_at(50.0, math.pi / 2)
    assert north[0, 0] == pytest.approx(east[1, 1]) and north[1, 1] == pytest.approx(east[0, 0])
    assert north[0, 2] == pytest.approx(-east[1, 2]) and np.allclose(source.covariance_at(0.0), source.covariance)


@pytest.mark.parametrize("kwargs, field", [
    ({"gnss_sigma": -0.1}, "gnss_sigma"), ({"yaw_sigma": math.nan}, "yaw_sigma"),
    ({"scale_error_sigma": math.inf}, "scale_error_sigma"), ({"heading_walk": -1e-3}, "heading_walk"),
])
def test_bad_noise_params_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"PoseNoiseParams: {field} must"):
        PoseNoiseParams(**kwargs)


def test_bad_pose_source_inputs_name_the_input():
    for seed in (None, -1, 1.5, True):
        with pytest.raises(ValueError, match="seed must be"):
            PoseSource(N, seed)
    source = PoseSource(N, 0)
    with pytest.raises(ValueError, match="true_pose must be finite"):
        source.measure((math.inf, 0.0, 0.0))
    with pytest.raises(ValueError, match="true_pose must be"):
        source.measure((0.0, 0.0))
    with pytest.raises(ValueError, match="distance must be"):
        source.covariance_at(-1.0)


def test_params_come_from_the_scenarios_lead_block():
    """One config: the vehicle's and the pose source's defaults are the scenario's (rsb_common LeadSpec), and a
    scenario's values carry over."""
    from rsb_common.scenario import LeadSpec, PoseNoiseSpec
    from rsb_sim.lead_vehicle import LeadVehicleParams, PoseNoiseParams
    assert LeadVehicleParams.from_spec(LeadSpec(0.0, 0.0)) == LeadVehicleParams()
    assert PoseNoiseParams.from_spec(PoseNoiseSpec()) == PoseNoiseParams()
    spec = LeadSpec(5.0, -4.0, max_speed=1.2, max_accel=0.3, laser_mount=(0.5, 0.1, 1.0),
                    pose_noise=PoseNoiseSpec(gnss_sigma=0.02, yaw_sigma=0.001, scale_error_sigma=0.0, heading_walk=0.0))
    v = LeadVehicleParams.from_spec(spec)
    assert (v.max_speed, v.max_accel, v.laser_mount) == (1.2, 0.3, (0.5, 0.1, 1.0))
    n = PoseNoiseParams.from_spec(spec.pose_noise)
    assert (n.gnss_sigma, n.yaw_sigma, n.scale_error_sigma, n.heading_walk) == (0.02, 0.001, 0.0, 0.0)


@pytest.mark.parametrize("goal", [3.0, 40.0, -25.0])
def test_the_vehicle_follows_the_shared_profile(goal):
    """From rest, the simulated vehicle drives rsb_common.lead_motion's profile, which the station plan times."""
    from rsb_common.lead_motion import profile_position
    v = LeadVehicle(P, (10.0, -5.0, 0.0))
    v.drive_to(10.0 + goal)
    for k in range(1, 2001):
        v.step(0.01)
        expect = 10.0 + math.copysign(profile_position(0.01 * k, abs(goal), P.max_speed, P.max_accel), goal)
        assert v.true_pose[0] == pytest.approx(expect, abs=1e-9)


def test_retarget_moves_the_goal_on_from_the_current_speed():
    """A lead that drives through (rsb_lead.drive_through) moves its goal on while it drives: from its speed it
    accelerates again, cruises, and brakes to rest at the new goal, within its limits; a goal nearer than braking
    now would stop it is refused by name."""
    v = LeadVehicle(P, (0.0, 0.0, 0.0))
    v.drive_to(10.0)
    drive(v, 0.05, 6.0)                       # on the ramp down towards 10 m
    x0, s0 = v.true_pose[0], v.speed
    assert 0.0 < s0 < P.max_speed
    with pytest.raises(ValueError, match="stops at the earliest"):
        v.retarget(x0 + 0.5 * s0 * s0 / P.max_accel - 0.1)
    took = v.retarget(40.0)
    xs = drive(v, 0.05, took + 1.0)
    sp = np.diff(xs) / 0.05
    assert v.arrived and v.true_pose[0] == pytest.approx(40.0)
    assert sp.max() <= P.max_speed + 1e-9 and sp.min() >= -1e-9
    assert np.abs(np.diff(sp) / 0.05).max() <= P.max_accel * 1.01 + 1e-9
    at_rest = LeadVehicle(P, (0.0, 0.0, 0.0))
    assert at_rest.retarget(10.0) == pytest.approx(profile_time(10.0, P.max_speed, P.max_accel))


def test_the_bases_twist_has_its_scale_error_and_noise_and_leaves_the_pose_sequence_alone():
    params = PoseNoiseParams(gnss_sigma=0.02, speed_sigma=0.02, speed_scale_sigma=0.01, yaw_rate_sigma=0.001)
    a, b = PoseSource(params, 5), PoseSource(params, 5)
    poses_a = [a.measure((float(k), 0.0, 0.0)) for k in range(50)]
    twists = []
    for k in range(50):
        twists.append(b.measure_twist(2.0, 0.0))
        assert b.measure((float(k), 0.0, 0.0)) == poses_a[k]
    tw = np.array([b.measure_twist(2.0, 0.0) for _ in range(4000)])
    assert tw[:, 0].mean() == pytest.approx(2.0 * (1.0 + b.speed_scale_error), abs=0.003)
    assert tw[:, 0].std() == pytest.approx(0.02, rel=0.1) and tw[:, 1].std() == pytest.approx(0.001, rel=0.1)
    assert b.twist_variances == pytest.approx((0.02 ** 2, 0.001 ** 2))
    with pytest.raises(ValueError, match="true_speed"):
        b.measure_twist(math.nan)
