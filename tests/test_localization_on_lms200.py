"""Tests of rsb_lead.localization on simulated LMS200 scans (rsb_sim.laser): filter, segment, fit, reject, associate, identify, heading.

Accuracy and rejection rates are measured here over many seeded noisy scans; speed belongs to
scripts/rsbtools/bench_localization.py, not to the tests.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rsb_common.raycast import box_segments, polyline_segments, ray_circle, world_geometry
from rsb_common.scenario import load_scenario
from rsb_lead.localization import (
    NO_DETECTION,
    OCCLUDED,
    RANGE_SIGMA,
    TOO_FEW_BEAMS,
    DetectorParams,
    HeadingEstimator,
    IdentificationError,
    Identifier,
    Localizer,
    associate,
    cast_visible_beams,
    filter_scan,
    moved_detection,
    scan_visibility,
    segment_scan,
)
from rsb_sim.laser import LaserParams, scan

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
FIELD = load_scenario(SCENARIOS / "lane_closure_field_test.yaml")
R = FIELD.robot.radius
LMS = LaserParams(resolution_deg=FIELD.laser.resolution_deg, max_range=FIELD.laser.max_range)
EXACT = LaserParams(resolution_deg=0.5, quantization=0.0, noise_std=0.0)


def fields(laser: LaserParams):
    a = laser.angles()
    return float(a[0]), float(a[-1]), float(a[1] - a[0]), laser.min_range, laser.max_range


def world(features=None, skip_labels=()):
    feats = [f for f in (FIELD.world.features if features is None else features) if f.label not in skip_labels]
    return world_geometry(feats)


def seg_distance(p, segments) -> float:
    if not len(segments):
        return math.inf
    a, b = segments[:, :2], segments[:, 2:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0, 1)
    return float(np.min(np.hypot(*(a + t[:, None] * ab - p).T)))


def crosses(p, q, segments) -> bool:
    a, b = segments[:, :2], segments[:, 2:]

    def side(u, v, w):
        return np.sign((v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0]))

    return bool(np.any((side(a, b, p) != side(a, b, q)) & (side(p, q, a) != side(p, q, b))))


def place(rng, pose, lo, hi, circles, segments, n=1, fixed=(), min_distance=0.8, max_bearing=1.45):
    """n barrels at ranges lo..hi in view of the scanner, clear of the world by 5 cm, not behind a wall."""
    x0, y0, yaw = pose
    out, pts = [], [np.asarray(p, float) for p in fixed]
    while len(out) < n:
        rr, b = rng.uniform(lo, hi), yaw + rng.uniform(-max_bearing, max_bearing)
        p = np.array([x0 + rr * math.cos(b), y0 + rr * math.sin(b)])
        if seg_distance(p, segments) < R + 0.05 or (len(segments) and crosses(np.array([x0, y0]), p, segments)):
            continue
        if len(circles) and np.any(np.hypot(*(circles[:, :2] - p).T) < circles[:, 2] + R + 0.05):
            continue
        if all(math.hypot(*(p - q)) >= min_distance for q in pts):
            pts.append(p)
            out.append(p)
    return np.array(out)


def barrels_scan(pose, laser, xy, circles=(), segments=(), rng=None, radius=R):
    xy = np.asarray(xy, float).reshape(-1, 2)
    all_circles = np.vstack([np.column_stack([xy, np.full(len(xy), radius)]),
                             np.asarray(circles, float).reshape(-1, 3)])
    return scan(pose, laser, all_circles, segments, rng)


# --------------------------------------------------------------------------- fit accuracy


@pytest.mark.parametrize("resolution", [1.0, 0.5, 0.25])
def test_exact_scan_gives_centres_to_under_a_millimetre(resolution):
    laser = LaserParams(resolution_deg=resolution, quantization=0.0, noise_std=0.0)
    pose = FIELD.laser.pose
    circles, segments = world(skip_labels=("worker",))
    rng = np.random.default_rng(11)
    worst, found, missed = 0.0, 0, 0
    for _ in range(30):
        xy = place(rng, pose, 2.0, 15.0, circles, segments, n=5)
        res = Localizer(pose).process(barrels_scan(pose, laser, xy, circles, segments), *fields(laser),
                                      {k: tuple(p) for k, p in enumerate(xy)})
        for k, p in enumerate(xy):
            if k in res.association.matches:
                d = res.detections[res.association.matches[k]]
                worst = max(worst, math.hypot(d.x - p[0], d.y - p[1]))
                found += 1
            else:
                missed += res.association.not_visible[k] == NO_DETECTION     # in view, yet not found
        assert not res.association.unmatched, "a world feature was taken for a barrel"
    assert found >= 100 and missed <= 3, (found, missed)
    assert worst < 1e-3, f"worst centre error {worst * 1e3:.3f} mm"


def test_noisy_scans_rms_within_2_cm_up_to_15_m_with_occluders_and_world_features():
    """Many noisy LMS200 scans of the field-test world (curb, median, worker, parked car) with 3 random occluding barrels."""
    pose = FIELD.laser.pose
    circles, segments = world()
    loc = Localizer(pose)
    table = []
    for range_m in (5.0, 10.0, 15.0):
        rng = np.random.default_rng(int(range_m))
        errors, visible, missed = [], 0, 0
        for _ in range(250):
            target = place(rng, pose, range_m, range_m, circles, segments)[0]
            others = place(rng, pose, 1.0, range_m + 3.0, circles, segments, n=3, fixed=[target])
            xy = np.vstack([target, others])
            res = loc.process(barrels_scan(pose, LMS, xy, circles, segments, rng), *fields(LMS),
                              {k: tuple(p) for k, p in enumerate(xy)})
            unblocked = scan_visibility(res.scan, {0: tuple(target)})[0][1]
            visible += unblocked >= 3
            if 0 in res.association.matches:
                d = res.detections[res.association.matches[0]]
                errors.append(math.hypot(d.x - target[0], d.y - target[1]))
            elif unblocked >= 3:
                missed += 1
        e = np.asarray(errors)
        rms = float(np.sqrt(np.mean(e ** 2)))
        table.append((range_m, len(e), visible, missed, rms))
        assert rms <= 0.02, f"RMS {rms * 1e3:.1f} mm at {range_m} m"
        assert len(e) >= 0.8 * 250
        assert missed <= 0.05 * visible, f"{missed} of {visible} visible barrels not found at {range_m} m"
    print("\nrange m, detected, visible, visible but missed, RMS mm:",
          [(r, n, v, m, round(x * 1e3, 2)) for r, n, v, m, x in table])


def test_detection_sigma_is_consistent_with_the_errors():
    pose = (0.0, 0.0, 0.0)
    rng = np.random.default_rng(5)
    z = []
    for _ in range(300):
        p = place(rng, pose, 4.0, 14.0, np.zeros((0, 3)), np.zeros((0, 4)))[0]
        res = Localizer(pose).detect(barrels_scan(pose, LMS, [p], rng=rng), *fields(LMS))
        if res.detections:          # a barrel is rejected now and then (about 1 % at 10-15 m, see below)
            d = res.detections[0]
            z.append(math.hypot(d.x - p[0], d.y - p[1]) / d.sigma)
    assert len(z) >= 290
    # sigma is the major axis' 1-sigma from RANGE_SIGMA; the 2-D error is at most about 2 sigma in 95 %
    assert np.percentile(z, 95) < 3.0
    assert np.median(z) > 0.2


# --------------------------------------------------------------------------- rejection


def test_walls_curbs_and_a_parked_car_produce_no_detection():
    """Each alone, with noise: a wall at any pose and length, the field test's curb and median, a parked car at any pose."""
    rng = np.random.default_rng(3)
    pose = (0.0, 0.0, 0.0)
    loc = Localizer(pose)
    _, field_segments = world(skip_labels=("worker",))
    scenes = [("field-test lines and car, from its scanner", FIELD.laser.pose, field_segments)]
    for _ in range(150):
        a = rng.uniform(-np.pi, np.pi)
        p0 = rng.uniform([0.5, -15.0], [25.0, 15.0])
        scenes.append(("wall", pose, polyline_segments([p0, p0 + rng.uniform(0.3, 10.0) * np.array([math.cos(a), math.sin(a)])])))
        scenes.append(("car", pose, box_segments(rng.uniform([2.0, -12.0], [25.0, 12.0]), (4.5, 1.8), rng.uniform(-np.pi, np.pi))))
        y = rng.uniform(-6.0, -0.5)
        scenes.append(("curb", pose, polyline_segments([(-2.0, y), (40.0, y)])))
    for k, (what, scanner, segs) in enumerate(scenes):
        laser = LaserParams(resolution_deg=(1.0, 0.5, 0.25)[k % 3])
        for _ in range(3 if k == 0 else 1):
            res = Localizer(scanner).detect(scan(scanner, laser, segments=segs, rng=rng), *fields(laser))
            assert res.detections == [], f"{what} {k} at {laser.resolution_deg} deg: {res.detections}"
    assert len(scenes) == 451 and loc.params.min_beams == 3


def test_clutter_gives_few_spurious_detections_and_only_where_something_is_hidden():
    """Three parked cars and a wall together leave gaps: a 3-beam piece of wall seen through a gap can pass for the
    visible part of a barrel. Measured: how often, and every one is flagged occluded (never a fully visible run)."""
    rng = np.random.default_rng(31)
    pose = (0.0, 0.0, 0.0)
    loc = Localizer(pose)
    spurious = 0
    scans = 600
    for k in range(scans):
        segs = [box_segments(rng.uniform([2.0, -12.0], [25.0, 12.0]), (4.5, 1.8), rng.uniform(-np.pi, np.pi))
                for _ in range(3)]
        a = rng.uniform(-np.pi, np.pi)
        p0 = rng.uniform([1.0, -10.0], [20.0, 10.0])
        segs.append(polyline_segments([p0, p0 + rng.uniform(0.3, 8.0) * np.array([math.cos(a), math.sin(a)])]))
        laser = LaserParams(resolution_deg=(1.0, 0.5, 0.25)[k % 3])
        res = loc.detect(scan(pose, laser, segments=np.vstack(segs), rng=rng), *fields(laser))
        spurious += len(res.detections)
        assert all(d.occluded for d in res.detections), res.detections
    print(f"\nspurious detections in clutter: {spurious} in {scans} scans")
    assert spurious <= 0.02 * scans


def rates(pose, radius, range_m, n, rng, params, laser=LMS):
    """Fraction of n scans in which a lone circle of `radius` at range_m is accepted as a barrel."""
    loc = Localizer(pose, params)
    accepted = 0
    for _ in range(n):
        b = rng.uniform(-1.4, 1.4)
        p = (range_m * math.cos(b), range_m * math.sin(b))
        res = loc.detect(barrels_scan(pose, laser, [p], rng=rng, radius=radius), *fields(laser))
        accepted += len(res.detections) > 0
    return accepted / n


def test_worker_circle_of_0_3_m_is_rejected_and_barrels_are_not():
    """Measured false accept (worker r = 0.3 m taken for a barrel) and false reject (barrel lost) rates by range.

    The worker is rejected by the width test (its beams span more than a 0.25 m circle's angular
    diameter) and by the free-radius test (|r_free - R| > 25 mm and a likelihood ratio above 2.5^2).
    Out to 12 m at 0.5 deg both are decisive; beyond, a barrel gets 3-4 beams and the radius is no
    longer measurable to a few cm, so the likelihood ratio accepts rather than reject barrels on
    weak evidence. Measured with 1000 scans a point: worker accepted 0 / 0 / 0.1 / 1 / 7 % at
    3 / 6 / 10 / 12 / 15 m, barrel rejected <= 0.9 %.
    """
    pose = (0.0, 0.0, 0.0)
    params = DetectorParams()
    rng = np.random.default_rng(7)
    table = {}
    for range_m in (3.0, 6.0, 10.0, 12.0, 15.0):
        fa = rates(pose, 0.3, range_m, 400, rng, params)
        fr = 1.0 - rates(pose, R, range_m, 400, rng, params)
        table[range_m] = (fa, fr)
    print("\nrange m: (worker accepted, barrel rejected):", table)
    for range_m in (3.0, 6.0, 10.0):
        assert table[range_m][0] <= 0.01, table
    assert table[12.0][0] <= 0.05 and table[15.0][0] <= 0.15, table
    for _, fr in table.values():
        assert fr <= 0.03, table


def test_worker_rejected_at_finer_resolution_further_out():
    rng = np.random.default_rng(8)
    fine = LaserParams(resolution_deg=0.25)
    assert rates((0.0, 0.0, 0.0), 0.3, 15.0, 300, rng, DetectorParams(), fine) <= 0.05


def test_too_few_beams_thin_pole_and_worker_in_scenario_are_not_barrels():
    pose = (0.0, 0.0, 0.0)
    params = DetectorParams()
    loc = Localizer(pose, params)
    res = loc.detect(barrels_scan(pose, EXACT, [(5.0, 0.0)], radius=0.05), *fields(EXACT))    # a sign post
    assert res.detections == []
    assert {r.reason for r in res.rejected} <= {"radius", "narrower than a barrel", "too few beams"}
    res = loc.detect(barrels_scan(pose, EXACT, [(31.0, 0.0)]), *fields(EXACT))                # 2 beams at 31 m
    assert res.detections == [] and res.rejected[0].reason == "too few beams"
    with pytest.raises(ValueError, match="min_beams"):
        DetectorParams(min_beams=2)


# --------------------------------------------------------------------------- scan filter


def test_nan_and_inf_ranges_are_filtered_and_counted():
    pose = (1.0, 2.0, 0.3)
    ranges = barrels_scan(pose, EXACT, [(1.0 + 6.0 * math.cos(0.3), 2.0 + 6.0 * math.sin(0.3))])
    n = len(ranges)
    no_return = int(np.isposinf(ranges).sum())
    ranges = ranges.astype(np.float32).astype(float)       # as LaserScan carries them
    ranges[:5] = np.nan
    ranges[5:8] = -np.inf
    ranges[8:10] = 0.05            # finite below range_min
    ranges[10:11] = 40.0           # finite beyond range_max
    fs = filter_scan(ranges, *fields(EXACT), laser_pose=pose)
    assert fs.counts == {"valid": n - 11 - (no_return - 11), "nan": 5, "no_return": no_return - 11,
                         "too_close": 3, "out_of_range": 3}
    assert sum(fs.counts.values()) == n
    assert np.all(np.isfinite(fs.xy)) and fs.xy.shape == (fs.counts["valid"], 2)
    assert np.all(np.isnan(fs.points[~fs.valid]))
    # valid points lie at their range from the scanner
    assert np.allclose(np.hypot(*(fs.xy - pose[:2]).T), ranges[fs.valid])
    res = Localizer(pose).detect(ranges, *fields(EXACT))
    assert len(res.detections) == 1
    assert math.hypot(res.detections[0].x - 1.0 - 6.0 * math.cos(0.3), res.detections[0].y - 2.0 - 6.0 * math.sin(0.3)) < 1e-3
    # a scan of nothing but NaN and inf does not crash
    junk = np.where(np.arange(n) % 2, np.nan, np.inf)
    res = Localizer(pose).detect(junk, *fields(EXACT))
    assert res.detections == [] and res.scan.counts["valid"] == 0


def test_invalid_beams_split_runs():
    pose = (0.0, 0.0, 0.0)
    ranges = barrels_scan(pose, EXACT, [(4.0, 0.0)])
    hit = np.flatnonzero(np.isfinite(ranges))
    ranges[hit[len(hit) // 2]] = np.nan
    seg = segment_scan(filter_scan(ranges, *fields(EXACT)))
    assert len(seg) == 2 and seg.beams.sum() == len(hit) - 1


def test_wrong_length_scan_is_rejected_with_a_clear_message():
    a0, a1, inc, rmin, rmax = fields(EXACT)
    with pytest.raises(ValueError, match=r"scan has 360 ranges but its angle fields give 361 beams"):
        filter_scan(np.ones(360), a0, a1, inc, rmin, rmax)
    with pytest.raises(ValueError, match="not a whole number of increments"):
        filter_scan(np.ones(361), a0, a1 + 0.4 * inc, inc, rmin, rmax)
    with pytest.raises(ValueError, match="angle_increment must not be 0"):
        filter_scan(np.ones(361), a0, a1, 0.0, rmin, rmax)
    with pytest.raises(ValueError, match="range_min < range_max"):
        filter_scan(np.ones(361), a0, a1, inc, 5.0, 1.0)
    with pytest.raises(ValueError, match="one-dimensional"):
        filter_scan(np.ones((19, 19)), a0, a1, inc, rmin, rmax)
    with pytest.raises(ValueError, match="angle_min must be finite"):
        filter_scan(np.ones(361), math.nan, a1, inc, rmin, rmax)


# --------------------------------------------------------------------------- association and visibility


def test_association_with_shuffled_predictions_and_a_gate():
    pose = FIELD.laser.pose
    circles, segments = world(skip_labels=("worker",))
    rng = np.random.default_rng(21)
    truth = place(rng, pose, 2.0, 9.0, circles, segments, n=8, min_distance=1.0)
    res = Localizer(pose).detect(barrels_scan(pose, LMS, truth, circles, segments, rng), *fields(LMS))
    visible = [k for k in range(8) if any(math.hypot(d.x - truth[k][0], d.y - truth[k][1]) < 0.05
                                          for d in res.detections)]
    assert len(visible) >= 5
    ids = rng.permutation(np.arange(100, 108))
    order = rng.permutation(8)
    # predictions 0.2 m off, in shuffled id order; one barrel predicted 2 m away (outside the 0.5 m gate)
    far_id = int(ids[visible[0]])
    predictions = {}
    for k in order:
        off = rng.normal(0.0, 1.0, 2)
        p = truth[k] + 0.2 * off / np.linalg.norm(off)
        predictions[int(ids[k])] = tuple(truth[k] + (2.0, 0.0)) if ids[k] == far_id else tuple(p)
    assoc = associate(res.detections, predictions, gate_m=0.5)
    for k in visible:
        i = int(ids[k])
        if i == far_id:
            assert i in assoc.not_visible and assoc.not_visible[i] == NO_DETECTION
            continue
        d = res.detections[assoc.matches[i]]
        assert math.hypot(d.x - truth[k][0], d.y - truth[k][1]) < 0.05
        assert assoc.distances[i] <= 0.5
    assert len(set(assoc.matches.values())) == len(assoc.matches)
    assert len(assoc.unmatched) == len(res.detections) - len(assoc.matches)


def test_association_is_optimal_not_greedy():
    # greedy nearest-first would give A the detection at 0.0 and leave B without one
    dets = [(0.0, 0.0), (0.6, 0.0)]
    assoc = associate(dets, {1: (0.2, 0.0), 2: (-0.2, 0.0)}, gate_m=0.5)
    assert assoc.matches == {2: 0, 1: 1} and not assoc.not_visible
    assoc = associate([], {1: (0.0, 0.0)}, gate_m=0.5, visibility={1: (2, 2)})
    assert assoc.not_visible == {1: TOO_FEW_BEAMS}
    assoc = associate([], {1: (0.0, 0.0)}, gate_m=0.5, visibility={1: (8, 1)})
    assert assoc.not_visible == {1: OCCLUDED}
    with pytest.raises(ValueError, match="gate_m"):
        associate(dets, {}, gate_m=0.0)


def test_occluded_barrel_is_flagged_not_visible():
    pose = (0.0, 0.0, 0.0)
    rng = np.random.default_rng(4)
    loc = Localizer(pose)
    xy = {1: (4.0, 0.0), 2: (8.0, 0.05), 3: (6.0, 3.0)}        # 2 hides behind 1
    seen = 0
    for _ in range(20):
        res = loc.process(barrels_scan(pose, LMS, list(xy.values()), rng=rng), *fields(LMS), xy)
        assert res.association.not_visible.get(2) == OCCLUDED
        assert 2 not in res.association.matches
        seen += len(res.association.matches)
        for i, p in res.positions().items():
            assert p == pytest.approx(xy[i], abs=0.02)
    assert seen >= 38                                           # 1 and 3 found (a rare false rejection allowed)
    # half hidden: its nearest point behind 1, the rest in view
    half = {1: (4.0, 0.0), 2: (8.0, 0.45)}
    res = loc.process(barrels_scan(pose, LMS, list(half.values()), rng=rng), *fields(LMS), half)
    assert scan_visibility(res.scan, {2: half[2]})[2].unblocked >= 3
    assert res.association.not_visible == {2: OCCLUDED}
    # a wall in front occludes too (evidence from the scan, not from the predictions)
    wall = polyline_segments([(5.0, 2.0), (5.0, 4.0)])
    res = loc.process(barrels_scan(pose, LMS, [xy[3]], segments=wall, rng=rng), *fields(LMS), {3: xy[3]})
    assert res.association.not_visible == {3: OCCLUDED}
    # too far for 3 beams at 1 deg, and an absent barrel
    coarse = LaserParams(resolution_deg=1.0)
    res = loc.process(barrels_scan(pose, coarse, [(20.0, 0.0)], rng=rng), *fields(coarse), {1: (20.0, 0.0)})
    assert res.association.not_visible == {1: TOO_FEW_BEAMS}
    res = loc.process(barrels_scan(pose, LMS, [], rng=rng), *fields(LMS), {1: (6.0, 1.0)})
    assert res.association.not_visible == {1: NO_DETECTION}
    # analytic counts agree
    assert cast_visible_beams(pose, xy[2], [xy[1], xy[3]], R, math.radians(0.5)) == 0
    assert cast_visible_beams(pose, xy[2], [], R, math.radians(0.5)) >= 3


@pytest.mark.parametrize("resolution", [1.0, 0.5, 0.25])
def test_visible_beams_agrees_with_the_simulator_ray_caster(resolution):
    laser = LaserParams(resolution_deg=resolution, quantization=0.0, noise_std=0.0)
    rng = np.random.default_rng(int(resolution * 100))
    for _ in range(40):
        pose = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi))
        xy = place(rng, pose, 0.6, 34.0, np.zeros((0, 3)), np.zeros((0, 4)), n=8, min_distance=0.55,
                   max_bearing=np.pi)
        ranges = barrels_scan(pose, laser, xy)
        angles = laser.angles() + pose[2]
        expected = []
        for k in range(len(xy)):
            t = np.array([ray_circle(pose[0], pose[1], math.cos(a), math.sin(a), xy[k, 0], xy[k, 1], R) for a in angles])
            with np.errstate(invalid="ignore"):
                expected.append(int(np.sum(np.isfinite(t) & (t <= laser.max_range) & (np.abs(ranges - t) < 1e-9))))
        others = np.stack([np.delete(xy, k, axis=0) for k in range(len(xy))])
        counts = cast_visible_beams(pose, xy, others, R, math.radians(resolution), min_range=laser.min_range,
                               max_range=laser.max_range)
        assert counts.tolist() == expected
        assert [cast_visible_beams(pose, xy[k], others[k], R, math.radians(resolution)) for k in range(len(xy))] == expected


def test_visible_beams_vectorized_over_a_grid():
    pose = (0.0, 0.0, 0.0)
    gx, gy = np.meshgrid(np.linspace(0.5, 20, 40), np.linspace(-10, 10, 41))
    grid = np.stack([gx, gy], axis=-1)
    others = [(5.0, 0.0), (10.0, 3.0)]
    counts = cast_visible_beams(pose, grid, others, R, math.radians(0.5), chunk=5000)
    assert counts.shape == (41, 40)
    loop = np.array([[cast_visible_beams(pose, grid[i, j], others, R, math.radians(0.5)) for j in range(40)]
                     for i in range(41)])
    assert np.array_equal(counts, loop)
    assert counts[20, 39] == 0                                  # (20, 0) is behind the barrel at (5, 0)
    with pytest.raises(ValueError, match="rad"):
        cast_visible_beams(pose, (5.0, 0.0), [], R, 0.5)             # degrees by mistake


# --------------------------------------------------------------------------- identification


def test_moved_detection_finds_the_one_that_moved_or_says_why_not():
    before = [(1.0, 1.0), (3.0, 1.0), (5.0, 1.0)]
    after = [(5.004, 0.998), (1.002, 1.001), (3.3, 1.0)]
    assert moved_detection(before, after, 0.2, 0.05) == 2
    with pytest.raises(IdentificationError, match="no detection moved"):
        moved_detection(before, [(1.0, 1.0), (3.01, 1.0), (5.0, 1.0)], 0.2, 0.05)
    with pytest.raises(IdentificationError, match="2 detections moved"):
        moved_detection(before, [(1.0, 1.0), (3.3, 1.0), (5.3, 1.0)], 0.2, 0.05)
    with pytest.raises(IdentificationError, match="moved only 0.100 m"):
        moved_detection(before, [(1.0, 1.0), (3.1, 1.0), (5.0, 1.0)], 0.2, 0.05)
    with pytest.raises(IdentificationError, match="vanished"):
        moved_detection(before, [(1.0, 1.0), (5.0, 1.0)], 0.2, 0.05)
    with pytest.raises(IdentificationError, match="appeared"):
        moved_detection(before, before + [(7.0, 1.0)], 0.2, 0.05)
    with pytest.raises(ValueError, match="max_others_motion_m < min_motion_m"):
        moved_detection(before, after, 0.05, 0.2)


def test_identifier_with_shuffled_barrels_from_simulated_scans():
    """Start without ground truth: each barrel in turn drives 0.3 m; the lead sees only shuffled detections."""
    pose = FIELD.laser.pose
    circles, segments = world(skip_labels=("worker",))
    rng = np.random.default_rng(9)
    res_rad = math.radians(LMS.resolution_deg)

    def all_in_full_view(pts):
        pts = np.asarray(pts)
        others = np.stack([np.delete(pts, k, axis=0) for k in range(len(pts))])
        return np.array_equal(cast_visible_beams(pose, pts, others, R, res_rad), cast_visible_beams(pose, pts, [], R, res_rad))

    while True:
        xy = place(rng, pose, 3.0, 10.0, circles, segments, n=6, min_distance=1.2)
        if all_in_full_view(xy):
            break
    ids = [int(i) for i in rng.choice(np.arange(1, 1000), size=6, replace=False)]
    truth = dict(zip(ids, xy, strict=True))
    loc = Localizer(pose)

    def detections():
        while True:        # a rare false rejection would read as "vanished": the lead would scan again
            res = loc.detect(barrels_scan(pose, LMS, list(truth.values()), circles, segments, rng), *fields(LMS))
            if len(res.detections) == len(truth):
                return [res.detections[k] for k in rng.permutation(len(res.detections))]

    ident = Identifier([int(i) for i in rng.permutation(ids)], detections())
    assert len(ident.unidentified) == len(truth)
    while (k := ident.next_barrel()) is not None:
        while True:        # a 0.3 m move that keeps everyone in full view and 0.8 m apart
            a = rng.uniform(-np.pi, np.pi)
            moved = truth[k] + 0.3 * np.array([math.cos(a), math.sin(a)])
            pts = [moved if i == k else p for i, p in truth.items()]
            if all_in_full_view(pts) and min(math.hypot(*(moved - p)) for i, p in truth.items() if i != k) > 0.8:
                break
        truth[k] = moved
        ident.observe(detections())
    assert ident.done and ident.unidentified == [] and ident.next_barrel() is None
    result = ident.result()
    assert set(result) == set(truth)
    for i, p in result.items():
        assert math.hypot(p[0] - truth[i][0], p[1] - truth[i][1]) < 0.02, (i, p, truth[i])


def test_identifier_keeps_its_state_after_an_ambiguous_scan():
    start = [(1.0, 1.0), (3.0, 1.0), (5.0, 1.0)]
    ident = Identifier([7, 8, 9], start)
    assert ident.next_barrel() == 7
    with pytest.raises(IdentificationError, match="2 detections moved"):
        ident.observe([(1.3, 1.0), (3.0, 1.3), (5.0, 1.0)])           # someone else moved too
    assert ident.next_barrel() == 7
    with pytest.raises(IdentificationError, match="no detection moved"):
        ident.observe(start)                                            # barrel 7 did not answer
    assert ident.observe([(5.0, 1.0), (3.0, 1.0), (1.0, 1.4)]) == 2
    assert ident.next_barrel() == 8
    with pytest.raises(IdentificationError, match="belongs to barrel 7"):
        ident.observe([(5.0, 1.0), (3.0, 1.0), (1.0, 1.8)])             # 7 moved again, not 8
    with pytest.raises(IdentificationError, match="not identified yet"):
        ident.result()
    ident.observe([(5.0, 1.0), (3.0, 0.6), (1.0, 1.4)])
    ident.observe([(5.3, 1.0), (3.0, 0.6), (1.0, 1.4)])
    assert ident.result() == {7: (1.0, 1.4), 8: (3.0, 0.6), 9: (5.3, 1.0)}
    with pytest.raises(ValueError, match="unique"):
        Identifier([1, 1], start)


# --------------------------------------------------------------------------- heading


def moving_barrel(rng, steps=120, v=0.3, dt=0.2, omega=0.15, heading0=0.7, reverse=False):
    """True poses of a barrel on an arc, laser fixes with the LMS200's noise, odometry yaw with an offset and drift."""
    x, y, th = 5.0, 2.0, heading0
    out = []
    drift = 0.0
    for _ in range(steps):
        s = -v * dt if reverse else v * dt
        x += s * math.cos(th + 0.5 * omega * dt)
        y += s * math.sin(th + 0.5 * omega * dt)
        th += omega * dt
        drift += rng.normal(0.0, 0.02 * math.sqrt(abs(s)))          # odometry yaw random walk
        fix = (x + rng.normal(0.0, RANGE_SIGMA), y + rng.normal(0.0, RANGE_SIGMA))
        out.append((fix, th + 1.3 + drift, th))                     # odometry yaw off by 1.3 rad at start
    return out


@pytest.mark.parametrize("reverse", [False, True])
def test_heading_from_fixes_fused_with_odometry(reverse):
    rng = np.random.default_rng(12)
    est = HeadingEstimator()
    errors = []
    for k, (fix, odom_yaw, true_yaw) in enumerate(moving_barrel(rng, reverse=reverse)):
        h = est.update(fix, odom_yaw, reverse=reverse)
        if k == 0:
            assert h is None                      # no travel yet
        if k >= 10:
            errors.append(abs(math.remainder(h - true_yaw, 2 * math.pi)))
    assert max(errors) < math.radians(3.0), math.degrees(max(errors))
    assert float(np.sqrt(np.mean(np.square(errors)))) < math.radians(1.0)


def test_heading_without_odometry_and_while_stopped():
    rng = np.random.default_rng(13)
    est = HeadingEstimator(min_travel_m=0.2)
    errors = []
    for k, (fix, _, true_yaw) in enumerate(moving_barrel(rng, omega=0.0, heading0=-2.0)):
        h = est.update(fix, None)
        if k >= 10:
            errors.append(abs(math.remainder(h - true_yaw, 2 * math.pi)))
    assert max(errors) < math.radians(4.0)
    h, (x, y) = est.heading, fix
    for _ in range(20):                            # standing still: jitter does not turn it
        assert est.update((x + rng.normal(0, 0.005), y + rng.normal(0, 0.005))) == h
    with pytest.raises(ValueError, match="finite"):
        est.update((math.nan, 0.0))


def test_visible_beams_predicts_what_the_detector_finds():
    """The planner's count (require_centre, >= min_beams) against the detector on exact scans of random crowds."""
    rng = np.random.default_rng(17)
    pose = (0.0, 0.0, 0.0)
    loc = Localizer(pose)
    agree = total = 0
    for _ in range(60):
        xy = place(rng, pose, 1.0, 25.0, np.zeros((0, 3)), np.zeros((0, 4)), n=12, min_distance=0.8)
        others = np.stack([np.delete(xy, k, axis=0) for k in range(len(xy))])
        predicted = cast_visible_beams(pose, xy, others, R, math.radians(0.5), require_centre=True) >= 3
        res = loc.process(barrels_scan(pose, EXACT, xy), *fields(EXACT), {k: tuple(p) for k, p in enumerate(xy)})
        found = np.array([k in res.association.matches for k in range(len(xy))])
        agree += int(np.sum(found == predicted))
        total += len(xy)
        assert not np.any(found & ~predicted)          # never found where the planner says invisible
    print(f"\nplanner's visibility agrees with the detector for {agree} of {total} barrels")
    assert agree >= 0.97 * total


def test_a_scan_with_a_negative_increment_gives_the_same_fixes():
    rng = np.random.default_rng(0)
    pose = (1.0, 2.0, 0.4)
    xy = {1: (6.0, 3.0), 2: (9.0, 5.05), 3: (4.0, 6.0), 4: (11.2, 5.6)}
    ranges = barrels_scan(pose, LMS, list(xy.values()), rng=rng)
    a0, a1, inc, rmin, rmax = fields(LMS)
    loc = Localizer(pose)
    fwd = loc.process(ranges, a0, a1, inc, rmin, rmax, xy)
    back = loc.process(ranges[::-1].copy(), a1, a0, -inc, rmin, rmax, xy)
    assert set(fwd.positions()) == set(back.positions()) == {1, 2, 3}
    for i, p in fwd.positions().items():
        assert p == pytest.approx(back.positions()[i], abs=1e-9)
    assert fwd.association.not_visible == back.association.not_visible == {4: OCCLUDED}


def test_heading_reanchor_follows_odometry_without_a_chord():
    est = HeadingEstimator()
    est.update((0.0, 0.0), 0.2)
    assert est.update((0.3, 0.0), 0.2) == pytest.approx(0.0)          # chord along +x
    assert est.reanchor((0.3, 0.0), 0.2 + math.pi / 2) == pytest.approx(math.pi / 2)   # turned in place
    assert est.update((0.3, 0.05), 0.2 + math.pi / 2) == pytest.approx(math.pi / 2)    # below min_travel: held
    h = est.update((0.3, 0.3), 0.2 + math.pi / 2)                     # the next chord starts at the re-anchor
    assert h == pytest.approx(math.pi / 2, abs=1e-9)


def test_a_reversing_chord_is_told_by_the_odometry_not_the_callers_flag():
    """A barrel driving backwards whose chords the caller flags as forward (a correction, or the end of a planned
    motion fused after the execution): with the odometry's position the estimator sees the reverse, and the heading
    holds; without it, the same chords turn it half around (the moving zone's failure of 2026-12-24)."""
    rng = np.random.default_rng(14)
    run = moving_barrel(rng, reverse=True)
    x0, y0 = 5.0, 2.0
    c, s = math.cos(1.3), math.sin(1.3)          # the odometry frame is turned by its yaw offset (1.3 rad)
    told, untold = HeadingEstimator(), HeadingEstimator()
    errors, wrong = [], []
    for k, (fix, odom_yaw, true_yaw) in enumerate(run):
        # the odometry's own position: the fixes' displacement (laser noise included), turned into its frame
        dx, dy = fix[0] - x0, fix[1] - y0
        odom_xy = (c * dx - s * dy, s * dx + c * dy)
        h = told.update(fix, odom_yaw, reverse=False, odom_xy=odom_xy)
        g = untold.update(fix, odom_yaw, reverse=False)
        if k >= 10:
            errors.append(abs(math.remainder(h - true_yaw, 2 * math.pi)))
            wrong.append(abs(math.remainder(g - true_yaw, 2 * math.pi)))
    assert max(errors) < math.radians(5.0), math.degrees(max(errors))     # it holds (the fixes' noise twice)
    assert min(wrong[-20:]) > math.radians(90.0)


def test_a_chord_the_late_odometry_has_not_seen_waits_for_it():
    """A barrel starting off at 56 deg whose odometry of the fixes' instants has not arrived: extrapolated, the
    odometry still stands (it even backs off 5 mm: backlash). That says no direction; the chord is not taken as a
    reverse one (which pulled the heading 37 deg off on a lossy radio, 45 %, 0.3 s), and once the odometry has seen the
    travel the chord from the same anchor counts."""
    head, yaw0 = math.radians(56.0), 1.1                 # map heading; the odometry's yaw of the same instant
    est = HeadingEstimator(heading=head, variance=math.radians(3.0) ** 2)
    est.update((8.0, -3.0), yaw0, odom_xy=(0.0, 0.0))
    u = (math.cos(head), math.sin(head))
    h = est.update((8.0 + 0.12 * u[0], -3.0 + 0.12 * u[1]), yaw0, odom_xy=(-0.005 * math.cos(yaw0), -0.005 * math.sin(yaw0)))
    assert h == pytest.approx(head)                      # no chord taken
    d = 0.2
    h = est.update((8.0 + d * u[0], -3.0 + d * u[1]), yaw0, odom_xy=(d * math.cos(yaw0), d * math.sin(yaw0)))
    assert h == pytest.approx(head, abs=1e-6) and est.variance < math.radians(3.0) ** 2     # a forward chord, taken
