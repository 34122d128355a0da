"""The trial procedure: attempts, the IR check at the decision poses, records, truncation."""
import math
from typing import NamedTuple

import numpy as np
import pytest

from cr_learner.agent import Agent
from cr_learner.config import LearnerConfig
from cr_common.seeding import RECEIVER_STREAM, SENDER_STREAM, WORLD_STREAM, make_rng
from cr_sim.mating_task import (MatingTask, TaskConfig, face_bin, is_sending_attempt,
                                run_trials)
from cr_common.observation import Feature, VisualState

FACING = ((1.0, 1.25, 0.0), (1.5, 1.25, math.pi))          # 0.5 m apart, face to face
SIDEWAYS = ((1.0, 1.25, 0.0), (1.5, 1.25, math.pi / 2))    # receiver turned 90 deg


class D(NamedTuple):
    action: int
    attempt: bool = False
    learning: bool = True
    searching: bool = False
    reward: float = 0.0


def task(**kw):
    return MatingTask(7, TaskConfig(**kw))


def test_facing_robots_see_faces_and_the_attempt_mates():
    t = task()
    t.set_poses(FACING)
    s, r = t.observe()
    assert s.feature == Feature.FACE and r.feature == Feature.FACE
    assert abs(s.angle - 0.5) < 0.02 and abs(r.angle - 0.5) < 0.02
    assert is_sending_attempt(0, s)
    before = t.poses
    out = t.apply((D(0, attempt=True), D(3)))
    assert out.attempt and out.ir_forward and out.ir_backward and out.mated
    assert out.trial_over and not out.truncated
    np.testing.assert_array_equal(t.poses, before)   # a mating ends the trial: no motion
    rec = out.record
    assert rec.mated and not rec.truncated and rec.steps == 1
    assert rec.reward == (1.0, 1.0) and rec.actions == (1, 1)
    assert rec.learning_time == pytest.approx((0.2, 0.2))
    assert rec.face_visits.sum() == 1 and rec.face_visits[2].sum() == 1   # centre angle bin


def test_out_of_cone_attempt_does_not_mate_and_the_world_moves():
    t = task()
    t.set_poses(SIDEWAYS)
    t.observe()
    out = t.apply((D(0, attempt=True), D(3)))     # receiver drives straight ahead
    assert out.attempt and not out.mated and not out.trial_over
    assert out.ir_forward is False or out.ir_backward is False
    assert t.poses[1, 1] == pytest.approx(1.25 + 0.03)   # 150 mm/s x 0.2 s along +y


def test_ir_is_checked_at_the_decision_poses_before_the_world_moves():
    # Face to face but the receiver backs away this very step: the mating still counts,
    # because the link is checked where both decisions were made.
    t = task()
    t.set_poses(FACING)
    t.observe()
    assert t.apply((D(0, attempt=True), D(7))).mated


def test_no_attempt_no_ir_check():
    t = task()
    t.set_poses(FACING)
    t.observe()
    out = t.apply((D(0, attempt=False), D(0)))
    assert not out.attempt and out.ir_forward is None and not out.mated


def test_apply_needs_observe():
    t = task()
    with pytest.raises(RuntimeError):
        t.apply((D(0), D(0)))
    t.observe()
    t.apply((D(0), D(0)))
    with pytest.raises(RuntimeError):
        t.apply((D(0), D(0)))


def test_truncation_is_recorded():
    t = task(max_steps_per_trial=3)
    t.set_poses(SIDEWAYS)
    outs = []
    for _ in range(3):
        t.observe()
        outs.append(t.apply((D(0), D(0, learning=False, searching=True, reward=-1.0))))
    assert [o.trial_over for o in outs] == [False, False, True]
    rec = outs[-1].record
    assert rec.truncated and not rec.mated and rec.steps == 3
    assert rec.reward == (0.0, -3.0) and rec.losses == (0, 3)
    assert rec.learning_steps == (3, 0) and rec.search_steps == (0, 3)


def test_cumulative_learning_time_accumulates_over_trials():
    t = task(max_steps_per_trial=2)
    t.set_poses(SIDEWAYS)
    recs = []
    for _ in range(2):
        for _ in range(2):
            t.observe()
            o = t.apply((D(0), D(0)))
        recs.append(o.record)
        t.begin_trial(SIDEWAYS)
    assert [r.trial for r in recs] == [0, 1]
    assert recs[1].cumulative_learning_time[0] == pytest.approx(0.8)


def test_analytic_observe_draws_nothing_from_the_world_stream():
    t = task()
    state = t.rng.bit_generator.state
    t.observe()
    assert t.rng.bit_generator.state == state


def test_placement_uses_the_world_stream():
    t = MatingTask(11)
    rng = make_rng(11, WORLD_STREAM)
    from cr_sim.world import World, WorldConfig
    w = World(WorldConfig())
    w.reset(rng)
    np.testing.assert_array_equal(t.poses, w.poses)


def test_face_bins():
    assert face_bin(VisualState(Feature.LED, 0.5, 0.5)) is None
    assert face_bin(VisualState(Feature.FACE, 0.0, 1.0)) == (0, 4)
    assert face_bin(VisualState(Feature.FACE, 0.45, 0.2)) == (2, 1)
    # angle edge pi/10 = normalized 0.6: upper edge of the centre bin goes to the next bin
    assert face_bin(VisualState(Feature.FACE, 0.6 + 1e-9, 0.0)) == (3, 0)


def test_sending_rule_matches_the_paper():
    assert is_sending_attempt(0, VisualState(Feature.FACE, 0.25, 0.5))
    assert is_sending_attempt(0, VisualState(Feature.FACE, 0.75, 0.5))
    assert not is_sending_attempt(0, VisualState(Feature.FACE, 0.2, 0.5))
    assert not is_sending_attempt(0, VisualState(Feature.LED, 0.5, 0.5))
    assert not is_sending_attempt(1, VisualState(Feature.FACE, 0.5, 0.5))


def _agents(seed, macros=True):
    cfg = LearnerConfig(use_macros=macros)
    return (Agent(cfg, seed, SENDER_STREAM),
            Agent(LearnerConfig(use_macros=macros, role='receiver'), seed, RECEIVER_STREAM))


def test_run_trials_with_real_agents_is_consistent():
    t = MatingTask(3, TaskConfig(max_steps_per_trial=2000))
    agents = _agents(3)
    recs = run_trials(t, agents, 4)
    assert [r.trial for r in recs] == [0, 1, 2, 3]
    assert all(r.mated != r.truncated for r in recs)
    assert sum(r.learning_steps[0] for r in recs) == agents[0].n_learning_steps
    assert sum(r.learning_steps[1] for r in recs) == agents[1].n_learning_steps
    assert sum(r.steps for r in recs) == agents[0].n_steps == agents[1].n_steps
    cum = [r.cumulative_learning_time[0] for r in recs]
    assert cum == sorted(cum)
    assert cum[-1] == pytest.approx(0.2 * agents[0].n_learning_steps)
    for r in recs:
        assert r.reward[0] == (1.0 if r.mated else 0.0) - r.losses[0]
        assert r.face_visits.sum() <= r.learning_steps[0]


def test_run_trials_is_deterministic():
    def run():
        return [(r.steps, r.reward, r.actions, r.face_visits.tolist())
                for r in run_trials(MatingTask(5), _agents(5, macros=False), 3)]
    assert run() == run()


def test_camera_and_world_must_agree():
    from cr_sim.camera import CameraConfig
    from cr_sim.world import WorldConfig
    with pytest.raises(ValueError):
        MatingTask(0, TaskConfig(world=WorldConfig(arena_size=3.0), camera=CameraConfig()))


def test_bad_task_config():
    with pytest.raises(ValueError):
        TaskConfig(vision='magic')
    with pytest.raises(ValueError):
        TaskConfig(max_steps_per_trial=0)


def test_node_api_gives_the_same_trial_as_observe_apply():
    """A simulator node renders images, gets decisions and IR outcomes from elsewhere."""
    from cr_sim.mating_task import RECEIVER, SENDER
    ta = MatingTask(2, TaskConfig(vision='rendered'))
    tb = MatingTask(2, TaskConfig(vision='rendered'))
    aa, ab = _agents(2), _agents(2)
    from cr_learner.actions import wheel_velocities
    from cr_vision.blobs import extract_blobs
    from cr_vision.visual_state import state_from_blobs
    for a in aa + ab:
        a.begin_trial()
    for _ in range(150):
        sa = ta.observe()
        da = (aa[0].step(sa[0]), aa[1].step(sa[1]))
        oa = ta.apply(da)
        imgs = tb.render_images()
        sb = tuple(state_from_blobs(extract_blobs(im), tb.vision.a0[i])
                   for i, im in enumerate(imgs))
        assert sb == sa
        db = (ab[0].step(sb[0]), ab[1].step(sb[1]))
        ir = None
        if db[0].attempt:
            f = tb.transmit(SENDER, RECEIVER)
            ir = (f, tb.transmit(RECEIVER, SENDER) if f else None)
        ob = tb.apply(db, wheels=[wheel_velocities(d.action) for d in db], ir=ir)
        assert (oa.mated, oa.truncated) == (ob.mated, ob.truncated)
        np.testing.assert_array_equal(ta.poses, tb.poses)
        if oa.trial_over:
            assert oa.record.reward == ob.record.reward
            break
    t = MatingTask(0)
    t.set_poses(FACING)
    assert t.in_cone(0, 1) and t.transmit(0, 1) and t.transmit(1, 0)
    t.count(0, D(3, reward=-1.0))
    assert t.advance_world(((0.0, 0.0), (0.0, 0.0))) is False
    rec = t.finish_trial(mated=False, truncated=True)
    assert rec.truncated and rec.losses == (1, 0) and rec.steps == 1
