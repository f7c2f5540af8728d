"""The block tracker (perception.tracker): a constant-velocity Kalman filter stepped at state ticks,
carrying the block with the gripper while held, gating outliers, taking late detections."""

from __future__ import annotations

import numpy as np
import pytest

from lgr2_ros.perception.tracker import BlockTracker, TrackerConfig
from lgr2_ros.world import workspace as ws

DT = 40_000_000
OPEN = np.array([0.045, 0.045])
HOLD = np.array([ws.BLOCK_HALF, ws.BLOCK_HALF])  # closed on the block
BLOCK = np.array([1.3, 0.7, ws.WORK_Z])
FAR_EE = np.array([1.3, 0.9, 0.6])


def _run(tracker: BlockTracker, n: int, noise: float, every: int = 2, seed: int = 0) -> list[float]:
    """A block at rest, gripper far: a detection every ``every`` ticks; the errors after each tick."""
    rng = np.random.default_rng(seed)
    errors = []
    for i in range(n):
        tracker.tick(i * DT, FAR_EE, OPEN)
        if i % every == 0:
            tracker.measure(i * DT, BLOCK + rng.normal(0, noise, 3))
        errors.append(float(np.linalg.norm(tracker.estimate().position - BLOCK)))
    return errors


def test_a_resting_block_is_estimated_better_than_one_detection_and_its_covariance_says_so() -> None:
    t = BlockTracker()
    assert t.estimate() is None  # nothing before the first detection
    errors = _run(t, 100, noise=0.004)
    est = t.estimate()
    raw_rms = 0.004 * np.sqrt(3)
    assert np.median(errors[50:]) < 0.5 * raw_rms, np.median(errors[50:])
    sd = np.sqrt(np.diag(est.covariance))
    assert np.all(sd < 0.004) and np.all(sd > 1e-4)
    assert np.allclose(est.covariance, est.covariance.T)
    assert est.stamp_ns == 99 * DT and not est.attached
    assert t.counts["accepted"] == 49 and t.counts["initialised"] == 1


def test_it_predicts_at_every_tick_and_forecasts_ahead_with_the_velocity() -> None:
    t = BlockTracker(TrackerConfig(meas_sigma_near=0.001))
    v = np.array([0.2, 0.0, 0.0])  # pushed across the table by the open gripper
    for i in range(40):
        t.tick(i * DT, BLOCK + v * i * 0.04 - [0.03, 0.0, 0.0], OPEN)
        if i % 2 == 0:
            t.measure(i * DT, BLOCK + v * i * 0.04)
    # between detections the estimate moves on (tick 39 has none)
    est = t.estimate()
    np.testing.assert_allclose(est.position, BLOCK + v * 39 * 0.04, atol=0.002)
    np.testing.assert_allclose(est.velocity, v, atol=0.03)
    ahead = t.estimate(lead_s=0.04)  # a free block is not extrapolated: it stops when let go
    assert ahead.stamp_ns == 40 * DT and not ahead.attached
    np.testing.assert_array_equal(ahead.position, est.position)
    assert np.all(np.diag(ahead.covariance) > np.diag(est.covariance))
    assert ahead.age_s == pytest.approx(est.age_s + 0.04)


def test_a_held_block_moves_with_the_gripper_at_its_last_offset_while_hidden() -> None:
    t = BlockTracker()
    ee = BLOCK + np.array([0.0, 0.0, 0.005])
    for i in range(10):  # gripper over the block, fingers closing, block seen
        t.tick(i * DT, ee, OPEN if i < 5 else HOLD)
        t.measure(i * DT, BLOCK)
    assert t.estimate().attached
    offset = t.estimate().position - ee
    for i in range(10, 40):  # lifted and carried, no detection at all
        ee = ee + np.array([0.004, -0.002, 0.006])
        t.tick(i * DT, ee, HOLD)
    est = t.estimate()
    assert est.attached
    np.testing.assert_allclose(est.position, ee + offset, atol=1e-9)
    np.testing.assert_allclose(est.velocity, np.array([0.1, -0.05, 0.15]), atol=1e-9)
    assert est.age_s == pytest.approx(30 * 0.04)
    ahead = t.estimate(lead_s=0.04)  # held: forecast with the gripper's velocity
    np.testing.assert_allclose(ahead.position, ee + offset + est.velocity * 0.04, atol=1e-9)
    t.tick(40 * DT, ee, OPEN)  # released: no longer carried
    assert not t.estimate().attached


def test_fingers_closed_away_from_the_block_do_not_carry_it() -> None:
    t = BlockTracker()
    ee = BLOCK + np.array([0.1, 0.0, 0.1])
    for i in range(5):
        t.tick(i * DT, ee, HOLD)
        t.measure(i * DT, BLOCK)
    for i in range(5, 15):
        ee = ee + 0.01
        t.tick(i * DT, ee, HOLD)
    est = t.estimate()
    assert not est.attached
    np.testing.assert_allclose(est.position, BLOCK, atol=0.002)


def test_an_outlier_is_rejected_and_a_moved_block_is_found_again() -> None:
    cfg = TrackerConfig(reinit_after=3)
    t = BlockTracker(cfg)
    _run(t, 20, noise=0.002, every=1)
    before = t.estimate().position
    t.tick(20 * DT, FAR_EE, OPEN)
    t.measure(20 * DT, BLOCK + np.array([0.08, 0.0, 0.0]))  # a red thing elsewhere, once
    assert t.counts["rejected"] == 1
    np.testing.assert_allclose(t.estimate().position, before, atol=1e-3)
    moved = BLOCK + np.array([0.0, 0.1, 0.0])  # knocked away: the detections agree elsewhere
    for i in range(21, 21 + cfg.reinit_after):
        t.tick(i * DT, FAR_EE, OPEN)
        t.measure(i * DT, moved)
    assert t.counts["initialised"] == 2
    np.testing.assert_allclose(t.estimate().position, moved, atol=1e-9)


def test_a_late_detection_counts_at_its_own_tick_as_if_it_had_come_in_time() -> None:
    rng = np.random.default_rng(3)
    dets = {i: BLOCK + rng.normal(0, 0.003, 3) for i in range(0, 30, 2)}
    on_time, late, early = BlockTracker(), BlockTracker(), BlockTracker()
    assert early.measure(0, dets[0]) == "pending"  # before any tick
    for i in range(30):
        on_time.tick(i * DT, FAR_EE, OPEN)
        if i in dets:
            on_time.measure(i * DT, dets[i])
        late.tick(i * DT, FAR_EE, OPEN)
        if i - 3 in dets:  # processed while three more ticks came
            assert late.measure((i - 3) * DT, dets[i - 3]) == "applied"
        if i + 1 in dets:  # the image is in before the tick's state (it is published first)
            assert early.measure((i + 1) * DT, dets[i + 1]) == "pending"
        early.tick(i * DT, FAR_EE, OPEN)
    late.measure(28 * DT, dets[28])  # the last one, after the last tick
    early.tick(30 * DT, FAR_EE, OPEN)
    on_time.tick(30 * DT, FAR_EE, OPEN)
    late.tick(30 * DT, FAR_EE, OPEN)
    a, b, c = on_time.estimate(), late.estimate(), early.estimate()
    np.testing.assert_allclose(b.position, a.position, atol=1e-12)
    np.testing.assert_allclose(b.covariance, a.covariance, atol=1e-15)
    np.testing.assert_allclose(c.position, a.position, atol=1e-12)
    assert late.counts == on_time.counts


def test_detections_older_than_the_kept_ticks_and_repeated_ticks_are_ignored() -> None:
    t = BlockTracker(TrackerConfig(history=10))
    _run(t, 20, noise=0.002)
    assert t.measure(5 * DT, BLOCK + 0.1) == "too_old"
    assert t.counts["too_old"] == 1
    before = t.estimate()
    t.tick(19 * DT, FAR_EE + 1.0, OPEN)  # a re-sent tick
    assert t.estimate().stamp_ns == before.stamp_ns
    np.testing.assert_array_equal(t.estimate().position, before.position)
    t.reset()
    assert t.estimate() is None and t.counts["accepted"] == 9


def test_a_block_left_unseen_comes_to_rest_on_the_table_not_below_it() -> None:
    t = BlockTracker()
    for i in range(5):  # a falling block, seen for a moment
        t.tick(i * DT, FAR_EE, OPEN)
        t.measure(i * DT, BLOCK + np.array([0.0, 0.0, 0.05 - 0.01 * i]))
    for i in range(5, 60):
        t.tick(i * DT, FAR_EE, OPEN)
    est = t.estimate()
    assert est.position[2] >= ws.WORK_Z
    assert np.linalg.norm(est.velocity) < 0.05


def test_bad_input_and_bad_settings_are_refused_with_the_reason() -> None:
    t = BlockTracker()
    with pytest.raises(ValueError, match="position must be 3 finite numbers"):
        t.measure(0, np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="fingers must be 2 finite numbers"):
        t.tick(0, BLOCK, np.array([0.01]))
    with pytest.raises(ValueError, match="meas_sigma must be > 0"):
        TrackerConfig(meas_sigma=0.0)
    with pytest.raises(ValueError, match="grasp_opening"):
        TrackerConfig(grasp_opening=(0.05, 0.04))
