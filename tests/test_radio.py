"""The radio (range, latency, loss, fallback) and the fields of view.

The channel's statistics are checked against their closed forms over many ticks:
the loss rate within a binomial (independent loss) or Markov-chain (bursts)
confidence bound, the mean burst length within the bound of its geometric law.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from robosquad.engine import radio
from robosquad.engine.rng import seed_key
from robosquad.reference import radio as ref_radio
from robosquad.reference import rng as ref_rng

Z = 4.5  # two-sided bound: a correct model fails one check in ~150 000


def _run(seed, edge, ticks, loss):
    key = np.array(seed_key(seed), dtype=np.uint64)
    tg, tb, lb = radio.channel_parameters(loss)
    return radio.channel_run(key, edge, ticks, tg, tb, lb, np.zeros(ticks, dtype=np.bool_))


def _bursts(lost):
    """Lengths of the runs of consecutive losses."""
    x = np.concatenate([[0], lost.astype(np.int8), [0]])
    d = np.diff(x)
    return np.flatnonzero(d == -1) - np.flatnonzero(d == 1)


@pytest.mark.parametrize("p", [0.05, 0.3, 0.9])
def test_independent_loss_rate(p):
    n = 200_000
    lost = _run(7, 3, n, p)
    k = int(lost.sum())
    assert stats.binomtest(k, n, p).pvalue > 1e-5, (k / n, p)
    # independent: the mean run of losses is that of a geometric law, 1 / (1 - p)
    b = _bursts(lost)
    sd = math.sqrt(p) / (1 - p)  # of one run length
    assert abs(b.mean() - 1 / (1 - p)) < Z * sd / math.sqrt(len(b))


@pytest.mark.parametrize(("gb", "bg", "lb"), [(0.02, 0.2, 1.0), (0.1, 0.5, 1.0),
                                              (0.05, 0.1, 0.6)])
def test_burst_loss_rate_and_burst_length(gb, bg, lb):
    n = 400_000
    lost = _run(11, 0, n, {"p_good_to_bad": gb, "p_bad_to_good": bg, "loss_in_bad": lb})
    pi_bad = gb / (gb + bg)  # the chain's stationary share of bad ticks
    rate = lb * pi_bad
    # the variance of the bad-tick share of a two-state chain: pi (1 - pi) (1 + l) / (1 - l)
    # with l = 1 - gb - bg its second eigenvalue, over n ticks; plus the binomial part
    # of losing a bad tick's message with probability lb
    lam = 1.0 - gb - bg
    var = (lb * lb * pi_bad * (1 - pi_bad) * (1 + lam) / (1 - lam)
           + pi_bad * lb * (1 - lb)) / n
    assert abs(lost.mean() - rate) < Z * math.sqrt(var), (lost.mean(), rate)
    if lb == 1.0:
        # every bad tick loses its message: a burst is a stay in the bad state, a
        # geometric number of ticks with mean 1 / p_bad_to_good
        b = _bursts(lost)
        sd = math.sqrt(1 - bg) / bg
        assert abs(b.mean() - 1 / bg) < Z * sd / math.sqrt(len(b)), (b.mean(), 1 / bg)


def test_no_loss_draws_nothing_and_loses_nothing():
    assert not _run(1, 0, 1000, 0.0).any()
    assert _run(1, 0, 1000, 1.0).all()
    burst = {"p_good_to_bad": 1.0, "p_bad_to_good": 1.0, "loss_in_bad": 1.0}
    # good -> bad at once, then back: every other tick is lost
    assert (_run(1, 0, 100, burst) == (np.arange(100) % 2 == 0)).all()


@pytest.mark.parametrize("loss", [0.25, {"p_good_to_bad": 0.1, "p_bad_to_good": 0.3,
                                         "loss_in_bad": 0.8}])
def test_engine_channel_is_the_reference_channel(loss):
    ch = ref_radio.Channel.of(loss)
    for seed, edge in [(0, 0), (5, 7), (123456789, 2**20)]:
        got = _run(seed, edge, 3000, loss)
        key = ref_rng.key_of(seed)
        bad = False
        want = []
        for t in range(3000):
            bad, lost = ch.step(bad, key, t, edge)
            want.append(lost)
        assert (got == np.array(want)).all()


def test_channels_of_links_and_seeds_differ():
    a = _run(3, 0, 5000, 0.5)
    assert (a != _run(3, 1, 5000, 0.5)).any()
    assert (a != _run(4, 0, 5000, 0.5)).any()
    assert (a == _run(3, 0, 5000, 0.5)).all()


# ------------------------------------------------------------------ field of view
@pytest.mark.parametrize("fov", [1.0, 90.0, 120.0, 359.0])
def test_field_of_view_edges(fov):
    half = math.radians(fov) / 2.0
    for side in (1.0, -1.0):
        edge = side * half
        assert radio.in_view(edge, half) and ref_radio.in_view(edge, fov)
        out = side * math.nextafter(half, math.inf)
        assert not radio.in_view(out, half) and not ref_radio.in_view(out, fov)
        inside = side * math.nextafter(half, 0.0)
        assert radio.in_view(inside, half) and ref_radio.in_view(inside, fov)
    assert not radio.in_view(math.pi, half)
    assert radio.in_view(0.0, half)


def test_all_round_sees_everything():
    half = math.radians(360.0) / 2.0
    for b in (-math.pi, -3.0, 0.0, 3.0, math.pi):
        assert radio.in_view(b, half) and ref_radio.in_view(b, 360.0)
