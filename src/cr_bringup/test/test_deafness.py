"""cr_bringup.deafness: a reader that hears none of the repeats of a stalled step is named."""
from cr_bringup.deafness import DeafWatch
import pytest

READERS = {'/cr1/vision': 'images', '/cr2/vision': 'images'}


def sim(repeats, steps=40, trials=5, open_=1):
    return {'step_open': str(open_), 'step_retransmits': str(repeats), 'steps': str(steps),
            'trials': str(trials)}


def vision(a, b):
    return {'/cr1/vision': {'images': str(a)}, '/cr2/vision': {'images': str(b)}}


def test_a_reader_that_hears_no_repeat_while_the_other_hears_them_is_deaf_once():
    watch = DeafWatch(READERS, repeats=3)
    assert watch.update(sim(1), vision(100, 90)) == []
    assert watch.update(sim(3), vision(102, 90)) == []        # not yet 3 repeats since
    assert watch.update(sim(4), vision(103, 90)) == ['/cr2/vision']
    assert watch.update(sim(6), vision(105, 90)) == []        # named once per stall


def test_nobody_deaf_while_both_hear_or_neither_does():
    both = DeafWatch(READERS, repeats=2)
    both.update(sim(1), vision(10, 10))
    assert both.update(sim(5), vision(14, 14)) == []
    neither = DeafWatch(READERS, repeats=2)     # the simulator's side: no reader to blame
    neither.update(sim(1), vision(10, 10))
    assert neither.update(sim(5), vision(10, 10)) == []


def test_a_new_step_or_a_closed_one_starts_the_count_again():
    watch = DeafWatch(READERS, repeats=2)
    watch.update(sim(1), vision(10, 10))
    assert watch.update(sim(1, steps=41), vision(12, 10)) == []   # the next step: a new stall
    assert watch.update(sim(0, open_=0), vision(12, 10)) == []
    assert watch.stall is None
    watch.update(sim(1, steps=50), vision(20, 20))
    assert watch.update(sim(3, steps=50), vision(22, 20)) == ['/cr2/vision']


def test_a_restarted_reader_whose_count_fell_has_heard():
    watch = DeafWatch(READERS, repeats=2)
    watch.update(sim(1), vision(10, 300))
    assert watch.update(sim(3), vision(12, 2)) == []      # its new process counts from 0


def test_reports_that_are_missing_or_not_numbers_count_as_zero():
    watch = DeafWatch(READERS, repeats=1)
    watch.update(sim(1), {'/cr1/vision': {'images': 'x'}})
    assert watch.update(sim(2), {'/cr1/vision': {'images': '3'}}) == ['/cr2/vision']
    with pytest.raises(ValueError):
        DeafWatch(READERS, repeats=0)
