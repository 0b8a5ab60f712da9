"""ROS-free simulator modules: ray casting of the simulated LMS200, the barrel dynamics, the root locus."""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from rsb_common.raycast import box_segments, ray_circle, ray_segment
from rsb_sim import root_locus
from rsb_sim.dynamics import BarrelPlant, OdometryErrors, PlantParams, h_bridge_current
from rsb_sim.laser import LaserParams, scan

EXACT = LaserParams(resolution_deg=0.5, quantization=0.0, noise_std=0.0, max_range=32.0)


def beam(params, angle_deg):
    return int(round((angle_deg + 90.0) / params.resolution_deg))


def test_lms200_beam_counts():
    assert [LaserParams(resolution_deg=r).beams for r in (1.0, 0.5, 0.25)] == [181, 361, 721]


def test_circle_head_on_and_tangent():
    assert ray_circle(0.0, 0.0, 1.0, 0.0, 5.0, 0.0, 0.25) == pytest.approx(4.75)   # centre distance - radius
    assert ray_circle(0.0, 0.0, 1.0, 0.0, 3.0, 0.25, 0.25) == pytest.approx(3.0)   # tangent ray grazes at x = 3
    assert math.isinf(ray_circle(0.0, 0.0, 0.0, 1.0, 5.0, 0.0, 0.25))              # the +y ray misses
    assert math.isinf(ray_circle(0.0, 0.0, -1.0, 0.0, 5.0, 0.0, 0.25))             # circle behind the ray
    assert ray_circle(5.0, 0.0, 1.0, 0.0, 5.0, 0.0, 0.25) == pytest.approx(0.25)   # from inside: the far side


def test_nearer_barrel_occludes_farther():
    r = scan((0.0, 0.0, 0.0), EXACT, circles=[(4.0, 0.0, 0.25), (8.0, 0.0, 0.25)])
    assert r[beam(EXACT, 0)] == pytest.approx(3.75)
    # at 4 m a 0.25 m barrel subtends +-3.6 deg; the far one's beams within that are all blocked
    for a in np.arange(-3.5, 3.6, 0.5):
        assert r[beam(EXACT, a)] < 4.0


def test_no_return_is_inf_per_rep117_and_beyond_max_range():
    r = scan((0.0, 0.0, 0.0), EXACT, circles=[(40.0, 0.0, 0.25)])
    assert np.isinf(r).all() and (r > 0).all()


def test_segments_walls_and_boxes():
    assert ray_segment(0, 0, 1.0, 0.0, 2.0, -1.0, 2.0, 1.0) == pytest.approx(2.0)
    assert math.isinf(ray_segment(0, 0, 1.0, 0.0, 2.0, 0.5, 2.0, 1.0))
    assert math.isinf(ray_segment(0, 0, 1.0, 0.0, 0.0, 1.0, 5.0, 1.0))             # parallel
    r = scan((0.0, 0.0, 0.0), EXACT, segments=box_segments((10.0, 0.0), (4.0, 2.0)))
    assert r[beam(EXACT, 0)] == pytest.approx(8.0)


def test_laser_and_plant_loops_are_compiled():
    """numba is installed and used: the compiled loops are what make the simulator fast (rsb bench sim)."""
    from rsb_sim import dynamics, laser
    assert dynamics.JIT and hasattr(laser.cast, "signatures") and hasattr(dynamics._advance, "signatures")


def test_quantization_and_seeded_noise_are_deterministic():
    p = LaserParams(quantization=0.01, noise_std=0.005)
    a = scan((0, 0, 0), p, circles=[(5.0, 0.0, 0.25)], rng=np.random.default_rng(3))
    b = scan((0, 0, 0), p, circles=[(5.0, 0.0, 0.25)], rng=np.random.default_rng(3))
    hit = np.isfinite(a)
    assert np.array_equal(a, b) and hit.any()
    assert np.allclose(a[hit] * 100, np.round(a[hit] * 100))
    assert abs(a[beam(p, 0)] - 4.75) < 0.03


def test_scenario_world_features_appear_in_the_scan():
    from rsb_common.raycast import world_geometry
    from rsb_common.scenario import load_scenario
    sc = load_scenario(Path(__file__).resolve().parents[3] / "scenarios" / "lane_closure_field_test.yaml")
    circles, segments = world_geometry(sc.world.features)
    kinds = {f.kind for f in sc.world.features}
    assert kinds >= {"line", "circle", "box"} and len(circles) >= 1 and len(segments) >= 5
    lx, ly, lyaw = sc.laser.pose
    r = scan(sc.laser.pose, EXACT, circles, segments)
    # every feature returns on the beam aimed at it, at its exact distance (nothing else in between here)
    for f in sc.world.features:
        if f.kind == "circle":
            cx, cy = f.center
            a = math.degrees(math.atan2(cy - ly, cx - lx) - lyaw)
            expect = math.hypot(cx - lx, cy - ly) - f.radius
            if -90 <= a <= 90:
                assert min(r[beam(EXACT, round(a * 2) / 2 + d)] for d in (-0.5, 0, 0.5)) == pytest.approx(expect, abs=0.05)
    assert np.isfinite(r).sum() > 100          # the road lines fill most of the field of view


def test_laser_yaw_rotates_the_scan():
    r = scan((0.0, 0.0, math.pi / 2), EXACT, circles=[(0.0, 5.0, 0.25)])
    assert r[beam(EXACT, 0)] == pytest.approx(4.75)



P = PlantParams()


def run(plant, seconds, dt=0.001, control=None):
    for _ in range(int(round(seconds / dt))):
        if control:
            control(plant)
        plant.step(dt)
    return plant


def test_straight_line_with_equal_commands_reaches_analytic_speed():
    plant = run(BarrelPlant([(0.0, 0.0, 0.0), (1.0, 1.0, math.pi / 2)]), 0.0)
    plant.set_command(0, 5, 5)
    plant.set_command(1, 5, 5)
    run(plant, 2.0)
    # steady state of eq. 4-31: beta C_H cmd - c omega - tau_c = 0 (no back-EMF limit at cmd 5)
    omega = (P.torque_constant * P.amps_per_step * 5 - P.coulomb) / P.viscous
    assert plant.wheel_rate[0] == pytest.approx([omega, omega], rel=1e-6)
    assert not plant.saturated.any()
    assert plant.pose[0, 1] == pytest.approx(0.0, abs=1e-12) and plant.pose[0, 2] == pytest.approx(0.0, abs=1e-12)
    assert plant.pose[1, 0] == pytest.approx(1.0, abs=1e-12) and plant.pose[1, 1] > 1.0 + 0.9 * omega * 0.1
    assert plant.pose[0, 0] == pytest.approx(plant.pose[1, 1] - 1.0, rel=1e-9)


def test_turn_in_place_with_opposite_commands():
    plant = BarrelPlant([(2.0, 3.0, 0.0)])
    plant.set_command(0, -6, 6)
    run(plant, 1.0)
    assert plant.pose[0, :2] == pytest.approx((2.0, 3.0), abs=1e-12)
    assert plant.wheel_angle[0, 0] == pytest.approx(-plant.wheel_angle[0, 1])
    yaw = 2 * P.wheel_radius * plant.wheel_angle[0, 1] / P.track_width
    assert plant.pose[0, 2] == pytest.approx(math.atan2(math.sin(yaw), math.cos(yaw)))


def test_one_wheel_step_response_matches_linearized_model():
    """P control at 1 kHz on a small step of the left wheel, without Coulomb friction: the plant
    follows eq. 4-42 (theta_L / theta_dL) and the cross-coupling of eq. 4-43 (theta_R / theta_dL),
    the latter with the sign of the thesis's state equations (4 J - m D^2, see rsb_sim.root_locus)."""
    p = PlantParams(coulomb=0.0)
    kp, step = 20.0, 0.2
    plant = BarrelPlant([(0, 0, 0)], p)
    times, left, right = [], [], []

    def control(pl):
        pl.command[0] = kp * (np.array([step, 0.0]) - pl.wheel_angle[0])   # continuous, unsaturated
        times.append(len(times) * 0.001)
        left.append(pl.wheel_angle[0, 0])
        right.append(pl.wheel_angle[0, 1])

    run(plant, 1.0, control=control)
    den = root_locus.characteristic_polynomial(kp, p)
    m, r, D, J, c = p.mass, p.wheel_radius, p.track_width, p.yaw_inertia, p.viscous
    kc = kp * p.amps_per_step * p.torque_constant
    num_l = [kc * r**2 * D**2 * m + 4 * kc * J * r**2, 4 * kc * c * D**2, 4 * kc**2 * D**2]
    num_r = [kc * r**2 * (4 * J - m * D**2), 0.0, 0.0]
    t = np.array(times)
    _, yl, _ = signal.lsim((num_l, den), np.full_like(t, step), t)
    _, yr, _ = signal.lsim((num_r, den), np.full_like(t, step), t)
    assert np.max(np.abs(np.array(left) - yl)) < 0.01 * step
    assert np.max(np.abs(np.array(right) - yr)) < 0.01 * step
    assert left[-1] == pytest.approx(step, rel=0.01)


def test_full_command_at_speed_is_limited_by_back_emf():
    plant = BarrelPlant([(0, 0, 0)])
    plant.set_command(0, 15, 15)
    run(plant, 2.0)
    w = plant.wheel_rate[0, 0]
    limit = (P.vcc - P.torque_constant * w) / P.winding_resistance
    assert plant.saturated[0].all()
    assert plant.current[0] == pytest.approx([limit, limit])
    assert limit < 15 * P.amps_per_step
    # steady state: beta (Vcc - beta w)/R = c w + tau_c
    b, R = P.torque_constant, P.winding_resistance
    expect = (b * P.vcc / R - P.coulomb) / (b * b / R + P.viscous)
    assert w == pytest.approx(expect, rel=1e-6)
    assert P.wheel_radius * w == pytest.approx(0.54, abs=0.02)     # top speed about 0.54 m/s


def test_h_bridge_current_law():
    def i(cmd, omega):
        return h_bridge_current(cmd, omega, P.amps_per_step, P.vcc, P.torque_constant, P.winding_resistance)
    assert i(3, 0.0) == pytest.approx(3 * P.amps_per_step) and i(-3, 0.0) == pytest.approx(-3 * P.amps_per_step)
    # At speed the back-EMF leaves (Vcc - beta omega)/R for driving on ...
    assert i(15, 5.0) == pytest.approx((P.vcc - P.torque_constant * 5.0) / P.winding_resistance)
    # ... while driving against the motion (braking) the back-EMF adds to the available current.
    assert i(-15, 5.0) == pytest.approx(-15 * P.amps_per_step)
    assert i(15, 20.0) == 0.0                      # beyond the no-load speed nothing flows


def test_coulomb_friction_sticks_without_chatter():
    p = PlantParams(coulomb=2.0)                   # beta C_H = 1.37 N m per step
    plant = BarrelPlant([(0, 0, 0)], p)
    plant.set_command(0, 1, -1)                    # 1.37 N m < 2 N m: no motion at all
    run(plant, 0.5)
    assert plant.wheel_rate[0].tolist() == [0.0, 0.0] and plant.pose[0].tolist() == [0.0, 0.0, 0.0]
    plant.set_command(0, 8, 8)
    run(plant, 0.5)
    assert (plant.wheel_rate[0] > 1.0).all()
    plant.set_command(0, 0, 0)                     # coast down: comes to rest and stays there
    run(plant, 1.0)
    assert plant.wheel_rate[0].tolist() == [0.0, 0.0]
    x = plant.pose[0, 0]
    run(plant, 0.5)
    assert plant.pose[0, 0] == x


def test_backlash_offsets_the_encoder_on_torque_reversal():
    """Per wheel: the encoder (motor side) reads +-b/2 off the wheel on the side of the last torque."""
    p = PlantParams(backlash_left=0.02, backlash_right=0.06)
    plant = BarrelPlant([(0, 0, 0)], p)
    plant.set_command(0, 4, 4)
    run(plant, 0.2)
    assert plant.encoder_angle()[0] == pytest.approx(plant.wheel_angle[0] + [0.01, 0.03])
    plant.set_command(0, -4, 4)
    run(plant, 0.001)
    assert plant.encoder_angle()[0] == pytest.approx(plant.wheel_angle[0] + [-0.01, 0.03])


def test_odometry_errors_are_seeded_and_physical():
    def drive(errors):
        plant = BarrelPlant([(0, 0, 0)], P, errors)
        plant.set_command(0, 6, 6)
        return run(plant, 3.0).pose[0].copy()

    ideal = drive(OdometryErrors())
    assert ideal[1] == pytest.approx(0.0, abs=1e-12)
    curved = drive(OdometryErrors(radius_mismatch=0.01))      # left wheel larger: curves right
    assert curved[2] < 0 and curved[1] < 0
    a = drive(OdometryErrors(slip_per_metre=0.01, seed=4))
    b = drive(OdometryErrors(slip_per_metre=0.01, seed=4))
    c = drive(OdometryErrors(slip_per_metre=0.01, seed=5))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_common_friction_spread_scales_both_wheels_alike_and_keeps_the_other_draws():
    base = OdometryErrors(creep_std=0.03, vcc_std=0.2, seed=9)
    off = BarrelPlant([(0, 0, 0)] * 50, P, base)
    on = BarrelPlant([(0, 0, 0)] * 50, P, replace(base, coulomb_common_std=0.2))
    assert np.allclose(off.coulomb, P.coulomb)                    # no per-wheel spread, none common
    factor = on.coulomb / P.coulomb
    assert np.allclose(factor[:, 0], factor[:, 1]) and 0.1 < factor[:, 0].std() < 0.3
    assert np.array_equal(on.creep, off.creep) and np.array_equal(on.supply, off.supply)


def test_encoder_counts_quantize():
    plant = BarrelPlant([(0, 0, 0)], PlantParams(counts_per_revolution=2000))
    plant.wheel_angle[0] = (2 * math.pi * 1.00049, -2 * math.pi * 0.0001)
    assert plant.encoder_counts()[0].tolist() == [2000, -1]


def test_h_bridge_clips_commands_to_its_range():
    plant = BarrelPlant([(0, 0, 0)])
    plant.set_command(0, 100, -40)
    assert plant.command[0].tolist() == [15, -15]


# -- root locus (thesis Fig. 4-15) ----------------------------------------------------------

def test_configured_plant_reproduces_thesis_root_locus_within_5_percent():
    lm = root_locus.landmarks(P)
    fast = sorted(z.real for z in lm["kp0_poles"])[:2]
    slow = sorted(z.real for z in lm["kp0_poles"])[2:]
    assert fast == pytest.approx([-46.8, -41.7], rel=0.05)
    assert slow == pytest.approx([0.0, 0.0], abs=0.5)          # "two near the origin"
    (b1, b2) = lm["breakaways"]
    assert (b1["kp"], b1["s"]) == pytest.approx((17.6, -21.0), rel=0.05)
    assert (b2["kp"], b2["s"]) == pytest.approx((19.6, -23.5), rel=0.05)
    # thesis: at Kp = 17.6 the other pair sits at -31.2 and -15.8
    real = sorted(z.real for z in root_locus.poles(17.6, P) if abs(z.imag) < 1e-9)
    assert real == pytest.approx([-31.2, -15.8], rel=0.05)


def test_identification_recovers_the_configured_parameters():
    start = PlantParams(viscous=1.0, yaw_inertia=1.0, torque_constant=3.0)
    fit = root_locus.identify(start)
    assert fit.viscous == pytest.approx(P.viscous, rel=0.01)
    assert fit.yaw_inertia == pytest.approx(P.yaw_inertia, rel=0.01)
    assert fit.torque_constant == pytest.approx(P.torque_constant, rel=0.01)


def test_sampled_pid_loop_literal_form_is_unstable_per_cycle_form_is_not():
    """The thesis's gains at 0.05 s on the identified plant: Kd de/dt (per second) puts the sampled loop's
    poles outside the unit circle; the per-cycle form is stable (pid.py)."""
    lit = root_locus.sampled_poles(P, 20.0, 0.8, 5.0, 0.05, "per_second")
    cyc = root_locus.sampled_poles(P, 20.0, 0.8, 5.0, 0.05, "per_cycle")
    assert lit["translation"]["max_abs_z"] > 1.0 and lit["rotation"]["max_abs_z"] >= 0.9999
    assert cyc["translation"]["max_abs_z"] < 0.97 and cyc["rotation"]["max_abs_z"] < 0.97
    # a 10x shorter period makes the literal form stable: the instability is the sampling
    assert root_locus.sampled_poles(P, 20.0, 0.8, 5.0, 0.005, "per_second")["translation"]["max_abs_z"] < 1.0
