"""The genome, its IR payload and the configuration's refusals."""
import json
import math

from cr_evolution.config import load
from cr_evolution.genome import (check_genome, crossover, decode_genome, encode_genome, HIGH,
                                 LOW, MAX_PAYLOAD_BYTES, mutate, N_GENES, TABLE_II)
import numpy as np
import pytest


def test_payload_round_trip_is_exact():
    genes = LOW + 0.37 * (HIGH - LOW)
    back, reason = decode_genome(encode_genome(genes))
    assert reason == '' and np.array_equal(back, genes)
    assert len(encode_genome(HIGH)) <= MAX_PAYLOAD_BYTES


def _payload(genes, version=1):
    return json.dumps({'v': version, 'genes': genes}).encode()


@pytest.mark.parametrize('payload, reason', [
    (b'x' * (MAX_PAYLOAD_BYTES + 1), 'too_large'),
    (b'{"v": 1, "genes": [', 'not_json'),
    (b'\xff\xfe', 'not_json'),
    (_payload(list(TABLE_II), version=2), 'bad_version'),
    (b'[1, 2]', 'bad_version'),
    (_payload(list(TABLE_II)[:-1]), 'bad_length'),
    (_payload({'alpha': 0.1}), 'bad_length'),
    (_payload(list(TABLE_II[:-1]) + ['0.5']), 'not_finite'),
    (_payload(list(TABLE_II[:-1]) + [True]), 'not_finite'),
    (b'{"v": 1, "genes": [NaN, 0.95, 0.4, 0.05, 100, 0, 0, 0.5]}', 'not_finite'),
    (_payload([0.9] + list(TABLE_II[1:])), 'out_of_range'),
    (_payload(list(TABLE_II[:-1]) + [-0.1]), 'out_of_range'),
])
def test_a_malformed_genome_is_refused_with_its_reason(payload, reason):
    assert decode_genome(payload) == (None, reason)


def test_encoding_refuses_what_decoding_would():
    with pytest.raises(ValueError, match='out_of_range'):
        encode_genome([1.0] * N_GENES)
    assert check_genome([math.inf] * N_GENES) == 'not_finite'


def test_crossover_and_mutation_stay_in_range_and_are_deterministic():
    own, other = LOW.copy(), HIGH.copy()
    child = np.zeros(N_GENES)
    for birth in range(200):
        crossover(own, other, 0.5, 3, 1, 2, birth, child)
        assert set(np.flatnonzero(child == HIGH)) | set(np.flatnonzero(child == LOW)) == \
            set(range(N_GENES))
        again = child.copy()
        mutate(child, 1.0, 0.5, LOW, HIGH, 3, 1, 2, birth)
        mutate(again, 1.0, 0.5, LOW, HIGH, 3, 1, 2, birth)
        assert np.array_equal(child, again)
        assert ((child >= LOW) & (child <= HIGH)).all()
    unchanged = TABLE_II.copy()
    mutate(unchanged, 0.0, 0.5, LOW, HIGH, 3, 1, 2, 0)
    assert np.array_equal(unchanged, TABLE_II)


@pytest.mark.parametrize('setting, message', [
    ('colony.robots=1', 'colony.robots: must be in [2, 200] robots, got 1'),
    ('colony.robots=201', 'colony.robots: must be in [2, 200]'),
    ('colony.drain_per_second=-0.001',
     'colony.drain_per_second: must be in [0.0, 0.1] 1/s, got -0.001'),
    ('colony.drain_per_metre=-1', 'colony.drain_per_metre: must be in [0.0, 1.0]'),
    ('evolution.mutation_rate=1.5', 'evolution.mutation_rate: must be in [0.0, 1.0], got 1.5'),
    ('evolution.crossover_rate=-0.1', 'evolution.crossover_rate: must be in [0.0, 1.0]'),
    ('evolution.selection=lottery', 'evolution.selection: must be one of'),
    ('colony.robot=3', 'unknown configuration key(s): colony.robot'),
])
def test_bad_configuration_gets_one_clear_error(setting, message):
    with pytest.raises(ValueError) as err:
        load(sets=[setting])
    assert message in str(err.value) and '\n' not in str(err.value)


def test_genomes_travel_as_the_handshakes_payload():
    """The IR link's REQUEST carries the sender's genome, its ACKNOWLEDGE the receiver's;
    each side decodes what it received, and a malformed genome is refused on arrival.
    """
    from cr_ir_link.protocol import Handshake
    key = bytes(range(32))
    mine, yours = TABLE_II.copy(), LOW + 0.5 * (HIGH - LOW)
    sender = Handshake(1, 2, 'sender', payload=encode_genome(mine), key=key, epoch=10)
    receiver = Handshake(2, 1, 'receiver', payload=encode_genome(yours), key=key, epoch=20)
    request, _ = sender.on_attempt(0, 0)
    ack, _ = receiver.on_frame(request[0], 0)
    confirm, sent = sender.on_frame(ack[0], 0)
    _, received = receiver.on_frame(confirm[0], 0)
    assert sent[0].success and received[0].success
    assert np.array_equal(decode_genome(sent[0].partner_payload)[0], yours)
    assert np.array_equal(decode_genome(received[0].partner_payload)[0], mine)
    bad = json.dumps({'v': 1, 'genes': [5.0] + list(TABLE_II[1:])}).encode()
    liar = Handshake(2, 1, 'receiver', payload=bad, key=key, epoch=30)
    request, _ = sender.on_attempt(1, 1)
    ack, _ = liar.on_frame(request[0], 1)
    _, sent = sender.on_frame(ack[0], 1)
    assert sent[0].success            # the link worked: the genome is what is refused
    assert decode_genome(sent[0].partner_payload) == (None, 'out_of_range')


def test_any_two_colony_robots_exchange_genomes_and_a_refused_one_is_still_a_mating():
    """The colony's handshake (cr_ir_link.peer): the initiator's genome in its REQUEST, the
    responder's in its ACKNOWLEDGE; the link worked, a genome out of range is what is refused.
    """
    from cr_ir_link.peer import PeerHandshake
    key = bytes(range(32))
    mine, yours = TABLE_II.copy(), LOW + 0.5 * (HIGH - LOW)
    bad = json.dumps({'v': 1, 'genes': [5.0] + list(TABLE_II[1:])}).encode()
    for answer, expected in ((encode_genome(yours), (yours, '')), (bad, (None, 'out_of_range'))):
        three = PeerHandshake(3, (1, 2, 3, 4), payload=encode_genome(mine), key=key, epoch=30)
        one = PeerHandshake(1, (1, 2, 3, 4), payload=answer, key=key, epoch=10)
        request, _ = three.on_attempt(0, 0)
        ack, _ = one.on_frame(request[0], 0)
        confirm, sent = three.on_frame(ack[0], 0)
        _, received = one.on_frame(confirm[0], 0)
        assert sent[0].success and received[0].success
        genome, why = decode_genome(sent[0].partner_payload)
        assert why == expected[1] and (genome is None or np.array_equal(genome, expected[0]))
        assert np.array_equal(decode_genome(received[0].partner_payload)[0], mine)
