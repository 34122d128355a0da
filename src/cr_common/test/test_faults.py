"""The message-fault core (cr_common.faults): specifications and the seeded fate of messages."""
import pytest

from cr_common.faults import FaultSpec, faults_text, parse_faults, parse_spec

TOPICS = ['/clock', '/cr1/wheels/cmd', '/cr2/wheels/cmd']


def test_a_spec_reads_back_its_text():
    spec = parse_spec('drop=0.05, delay=0.01,jitter=0.02,duplicate=0.1')
    assert spec == FaultSpec(drop=0.05, delay=0.01, jitter=0.02, duplicate=0.1)
    assert parse_spec(spec.text()) == spec
    assert not parse_spec('').active and parse_spec('drop=0.2').active


@pytest.mark.parametrize('text', ['drop=1.5', 'drop=-0.1', 'lose=0.1', 'drop', 'drop=x',
                                  'delay=100', 'duplicate=nan'])
def test_a_bad_spec_is_refused(text):
    with pytest.raises(ValueError):
        parse_spec(text)


def test_faults_on_every_topic_or_one():
    every = parse_faults(['drop=0.05'], TOPICS)
    assert set(every) == set(TOPICS) and all(s.drop == 0.05 for s in every.values())
    one = parse_faults(['drop=0.05', '/cr1/wheels/cmd:drop=0.2,delay=0.01'], TOPICS)
    assert one['/cr1/wheels/cmd'] == FaultSpec(drop=0.2, delay=0.01)
    assert one['/clock'] == FaultSpec(drop=0.05)
    assert parse_faults(['/clock:drop=0.5'], TOPICS) == {'/clock': FaultSpec(drop=0.5)}
    assert parse_faults([], TOPICS) == {}
    assert parse_faults(faults_text(one), TOPICS) == one
    with pytest.raises(ValueError, match='not a faultable topic'):
        parse_faults(['/cr3/wheels/cmd:drop=0.1'], TOPICS)


def test_the_fate_of_a_message_is_a_function_of_seed_topic_and_index():
    spec = FaultSpec(drop=0.2, duplicate=0.1, delay=0.01, jitter=0.02)
    fates = [spec.deliveries(7, 3, n) for n in range(5000)]
    assert fates == [spec.deliveries(7, 3, n) for n in range(5000)]
    assert fates != [spec.deliveries(8, 3, n) for n in range(5000)]
    assert fates != [spec.deliveries(7, 4, n) for n in range(5000)]
    dropped = sum(not f for f in fates) / len(fates)
    duplicated = sum(len(f) == 2 for f in fates) / sum(bool(f) for f in fates)
    assert 0.17 < dropped < 0.23 and 0.07 < duplicated < 0.13
    delays = [d for f in fates for d in f]
    assert min(delays) >= 0.01 and max(delays) <= 0.03
    assert FaultSpec().deliveries(7, 3, 0) == [0.0]
