"""StreamCapture's completeness checks, without DDS: ``complete`` agrees with ``missing``."""

import random

import pytest

from mjopd_ros.interface import names  # noqa: I100
from mjopd_ros.tuner.streams import PER_STEP_STREAMS, StreamCapture

START_NS, SAMPLES, DT_NS = 5 * names.NS_PER_S, 50, 1_000_000


def capture_with(stamps):
    """Return a StreamCapture (no subscriptions) holding ``stamps`` ({stream: set})."""
    capture = StreamCapture.__new__(StreamCapture)
    capture.stamps = {name: set(stamps.get(name, ())) for name in names.STREAMS}
    return capture


def full():
    """Return the stamps of a whole rollout at START_NS."""
    stamps = {name: set(range(START_NS, START_NS + SAMPLES * DT_NS, DT_NS))
              for name in PER_STEP_STREAMS}
    stamps.update({name: {START_NS} for name in ('planned_trajectory', 'executed_trajectory')})
    return stamps


def test_a_whole_rollout_is_complete():
    capture = capture_with(full())
    assert capture.complete(START_NS, SAMPLES, DT_NS)
    assert capture.missing(START_NS, SAMPLES, DT_NS) == {}


@pytest.mark.parametrize('stream', [*PER_STEP_STREAMS, 'planned_trajectory',
                                    'executed_trajectory'])
def test_one_lost_sample_is_missing(stream):
    stamps = full()
    stamps[stream].discard(START_NS + (SAMPLES - 1) * DT_NS if stream in PER_STEP_STREAMS
                           else START_NS)
    capture = capture_with(stamps)
    assert not capture.complete(START_NS, SAMPLES, DT_NS)
    assert capture.missing(START_NS, SAMPLES, DT_NS) == {stream: 1}


def test_samples_of_another_rollout_do_not_count():
    # As many stamps as samples, but one of them belongs to the next rollout.
    stamps = full()
    stamps['joint_states'].discard(START_NS + DT_NS)
    stamps['joint_states'].add(START_NS + SAMPLES * DT_NS)
    capture = capture_with(stamps)
    assert not capture.complete(START_NS, SAMPLES, DT_NS)
    assert capture.missing(START_NS, SAMPLES, DT_NS) == {'joint_states': 1}


def test_complete_agrees_with_missing_on_random_losses():
    generator = random.Random(7)
    for _ in range(300):
        stamps = full()
        for name in generator.sample(sorted(stamps), generator.randint(0, 2)):
            lost = generator.randint(0, min(2, len(stamps[name])))
            for stamp in generator.sample(sorted(stamps[name]), lost):
                stamps[name].discard(stamp)
        capture = capture_with(stamps)
        missing = capture.missing(START_NS, SAMPLES, DT_NS)
        assert capture.complete(START_NS, SAMPLES, DT_NS) == (not missing), missing
