"""Counter-based streams: Philox4x32-10 against Random123's known answers; draws are pure."""
import math

from cr_common import seeding
import numpy as np
import pytest

# Random123 kat_vectors, "philox4x32 10": counter (4 words), key (2 words) -> output (4 words)
KNOWN_ANSWERS = [
    ((0, 0, 0, 0), (0, 0), (0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8)),
    ((0xffffffff,) * 4, (0xffffffff, 0xffffffff),
     (0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd)),
    ((0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344), (0xa4093822, 0x299f31d0),
     (0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1)),
]


@pytest.mark.parametrize('counter,key,expected', KNOWN_ANSWERS)
def test_philox4x32_10_known_answers(counter, key, expected):
    words = [np.uint64(w) for w in counter + key]
    assert tuple(int(x) for x in seeding.philox4x32(*words)) == expected


def test_uniform_is_a_pure_function_of_its_address():
    a = [seeding.uniform(7, 3, seeding.SENDER, seeding.SOFTMAX, i, 0) for i in range(1000)]
    b = [seeding.uniform(7, 3, seeding.SENDER, seeding.SOFTMAX, i, 0)
         for i in reversed(range(1000))]
    assert a == b[::-1]
    assert all(0.0 <= u < 1.0 for u in a)
    assert abs(np.mean(a) - 0.5) < 0.03 and abs(np.var(a) - 1 / 12) < 0.01


@pytest.mark.parametrize('change', ['seed', 'experiment', 'owner', 'purpose', 'i', 'j'])
def test_every_part_of_the_address_selects_another_stream(change):
    base = {'seed': 1, 'experiment': 2, 'owner': 0, 'purpose': seeding.SOFTMAX, 'i': 5, 'j': 0}
    other = dict(base, **{change: base[change] + 1})
    draws = [seeding.uniform(**base), seeding.uniform(**other)]
    assert draws[0] != draws[1]


def test_high_bits_of_the_draw_index_are_used():
    assert seeding.uniform(1, 0, 0, 1, 2 ** 32, 0) != seeding.uniform(1, 0, 0, 1, 0, 0)


def test_normal_draws_have_unit_variance():
    out = seeding.normals(3, 0, seeding.SENDER, seeding.IMAGE_NOISE, 9, np.empty(20000))
    assert abs(out.mean()) < 0.03 and abs(out.std() - 1.0) < 0.03
    assert out[17] == seeding.normal(3, 0, seeding.SENDER, seeding.IMAGE_NOISE, 9, 17)
    assert all(math.isfinite(x) for x in out)


@pytest.mark.parametrize('seed,experiment', [(-1, 0), (0, -1), (0, 2 ** 32), (1.5, 0), (True, 0)])
def test_out_of_range_keys_are_refused(seed, experiment):
    with pytest.raises(ValueError):
        seeding.check_key(seed, experiment)
