"""The colony simulator's open exchanges (cr_colony.exchange): who relays to whom, which
reports are taken, when a mating's genomes are complete, and what a new mating supersedes.
"""
from cr_colony.exchange import Exchanges
from cr_evolution.genome import TABLE_II


def test_a_mating_completes_with_both_reports_and_relays_only_between_its_partners():
    ex = Exchanges()
    ex.begin(7, 0, 2, {0: 10, 2: 12})
    assert (ex.partner(0), ex.partner(2), ex.partner(1)) == (2, 0, None)
    assert (ex.relay(2, 'ack'), ex.relay(1, 'stray')) == (0, None)
    assert ex.by_robot[0].last_frames == {2: 'ack'}
    assert ex.report(0, 7, 10, 2, True, list(TABLE_II)) == (None, None)
    assert ex.report(0, 7, 10, 2, True, list(TABLE_II)) == ('ignored', None)   # again: once
    why, done = ex.report(2, 7, 12, 0, False, [])                    # refused by robot 2
    assert why is None and done.complete and done.received[2] == (False, None)
    assert list(done.received[0][1]) == list(TABLE_II)
    assert ex.partner(0) is None and not ex.open_exchanges


def test_a_report_of_another_step_agent_partner_or_out_of_range_is_refused():
    ex = Exchanges()
    ex.begin(7, 0, 2, {0: 10, 2: 12})
    bad = list(TABLE_II)
    bad[0] = 1e6
    for args in ((0, 8, 10, 2, True, list(TABLE_II)), (0, 7, 11, 2, True, list(TABLE_II)),
                 (0, 7, 10, 1, True, list(TABLE_II)), (0, 7, 10, 2, True, bad),
                 (0, 7, 10, 2, True, [float('nan')] * len(TABLE_II)),
                 (0, 7, 10, 2, True, [0.1])):
        why, done = ex.report(*args)
        assert why not in (None, 'ignored') and done is None, args
    assert ex.report(1, 7, 10, 2, True, list(TABLE_II)) == ('ignored', None)  # no exchange
    assert ex.by_robot[0].received == {}


def test_a_robot_that_mates_again_abandons_its_open_exchange():
    ex = Exchanges()
    ex.begin(7, 0, 2, {0: 10, 2: 12})
    ex.begin(9, 2, 3, {2: 12, 3: 13})
    assert ex.abandoned == 1 and ex.partner(0) is None and ex.partner(2) == 3
    assert len(ex.open_exchanges) == 1
