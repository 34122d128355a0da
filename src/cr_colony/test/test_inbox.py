"""cr_colony.inbox: events applied in sequence, once each; the step's barrier refuses what is
not its own.
"""
from cr_colony.inbox import Barrier, Inbox


def test_events_are_applied_in_sequence_once_each():
    applied = []
    inbox = Inbox(lambda e: applied.append(e) or True)
    inbox.put(2, 'b')                 # ahead of its turn: waits
    assert applied == [] and not inbox.ready_for(1)
    inbox.put(1, 'a')
    assert applied == ['a', 'b'] and inbox.ready_for(2) and not inbox.ready_for(3)
    inbox.put(1, 'a')                 # the history handed again
    inbox.put(2, 'b')
    assert applied == ['a', 'b'] and inbox.repeated == 2


def test_a_refused_event_leaves_its_number_to_the_real_one():
    applied = []
    inbox = Inbox(lambda e: e != 'forged' and (applied.append(e) or True))
    inbox.put(1, 'forged')
    assert applied == [] and inbox.applied == 0
    inbox.put(2, 'b')
    inbox.put(1, 'a')
    assert applied == ['a', 'b'] and inbox.applied == 2


def test_the_barrier_takes_one_decision_per_live_robot_and_refuses_the_rest():
    barrier = Barrier()
    barrier.begin(7, {0: 10, 2: 12})
    assert barrier.missing == [0, 2] and not barrier.complete
    assert barrier.offer(0, 6, 10, 1, False, 0) == 'stale'
    assert barrier.offer(0, 8, 10, 1, False, 0) == 'future'
    assert barrier.offer(1, 7, 11, 1, False, 0) == 'foreign'
    assert barrier.offer(0, 7, 12, 1, False, 0) == 'wrong_agent'
    assert barrier.offer(0, 7, 10, 9, False, 0) == 'action'
    assert barrier.offer(0, 7, 10, 1, False, 2) == 'behaviour'
    assert barrier.offer(0, 7, 10, 3, True, 1) is None
    assert barrier.offer(0, 7, 10, 5, False, 0) is None      # a repeat: the first stays
    assert barrier.offer(2, 7, 12, 0, False, 0) is None
    assert barrier.complete
    assert barrier.decisions() == [(0, 3, True, 1), (2, 0, False, 0)]


def test_with_drives_a_robot_has_answered_once_its_decision_and_its_wheels_are_in():
    barrier = Barrier(drives=True)
    barrier.begin(7, {0: 10, 2: 12})
    assert barrier.offer(0, 7, 10, 3, True, 1) is None
    assert barrier.offer(2, 7, 12, 0, False, 0) is None
    assert barrier.missing == [0, 2] and not barrier.complete
    assert barrier.drive(0, 6, 0.1, 0.1) == 'stale'
    assert barrier.drive(0, 8, 0.1, 0.1) == 'future'
    assert barrier.drive(1, 7, 0.1, 0.1) == 'foreign'
    assert barrier.drive(0, 7, 0.2, 0.1) is None
    assert barrier.drive(0, 7, 0.0, 0.0) is None           # a repeat: the first stays
    assert barrier.missing == [2] and barrier.answered(0) and not barrier.answered(2)
    assert barrier.drive(2, 7, -0.1, 0.1) is None
    assert barrier.complete and barrier.drives == {0: (0.2, 0.1), 2: (-0.1, 0.1)}
    barrier.begin(8, {0: 10})
    assert barrier.missing == [0] and barrier.drives == {}
