"""The benchmark's yardsticks (benchmarks/hand_loops.py): the variants that read their numbers from
an array argument give the same bits as those with the numbers compiled in (docs/architecture.md,
performance note 16). That the hand loops compute usvtrack's trajectory and metrics is checked by
``bench_closed_loop.py`` itself each time it runs (``check_same``)."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))

import bench_closed_loop as bench  # noqa: E402
import hand_loops  # noqa: E402

ETA0 = (0.5, -0.3, 0.2)


@pytest.mark.parametrize("hand, literal, valued", [
    (bench.hand_pd, hand_loops.pd_line_full, hand_loops.pd_line_full_valued),
    pytest.param(bench.hand_ptc, hand_loops.ptc_line_tv1_full, hand_loops.ptc_line_tv1_full_valued,
                 marks=pytest.mark.slow)], ids=["pd", "ptc"])   # PTC: two compiles of 20 s
def test_numbers_as_arguments_give_the_same_bits(hand, literal, valued):
    a, b = hand(ETA0, 3000, literal), hand(ETA0, 3000, valued)
    assert np.isfinite(a[:6]).all()
    np.testing.assert_array_equal(a, b)
    other = hand_loops.NUMBERS_ARRAY.copy()
    other[hand_loops.Numbers._fields.index("M11")] *= 2.0     # a heavier hull: the valued loop reads it
    assert not np.array_equal(hand(ETA0, 3000, valued, other)[:6], b[:6])
    np.testing.assert_array_equal(hand(ETA0, 3000, literal, other), a)   # the literal one does not


def test_the_numbers_array_is_the_named_tuple_in_order():
    assert hand_loops.NUMBERS_ARRAY.tolist() == list(hand_loops.NUMBERS)
    assert hand_loops.NUMBERS.I11 * hand_loops.NUMBERS.M11 == pytest.approx(1.0)
    m = np.array([[hand_loops.M22, hand_loops.M23], [hand_loops.M23, hand_loops.M33]])
    c = hand_loops.NUMBERS
    inv = np.array([[c.I22, c.I23], [c.I23, c.I33]])
    np.testing.assert_allclose(m @ inv, np.eye(2), atol=1e-14)


@pytest.mark.slow   # two compiles of about 45 s
@pytest.mark.parametrize("lanes, scalar", [
    (hand_loops.ptc_line_tv1_lanes, hand_loops.ptc_line_tv1),
    (hand_loops.ptc_line_tv1_lanes_full, hand_loops.ptc_line_tv1_full)], ids=["lean", "full"])
def test_ptc_lanes_give_each_run_the_scalar_loops_bits(lanes, scalar):
    """The hand lock-step PTC-FTTCS + PTC-SMO lanes (the ceiling of the 2.5x batch target) compute
    every run as the scalar hand loop does, bit for bit, the metrics included."""
    S0 = np.zeros((hand_loops.LANES, 12))
    S0[:, :3] = np.random.default_rng(5).uniform(-2.0, 2.0, (hand_loops.LANES, 3))
    out = lanes(S0, bench.DT, 2000)
    ref = np.array([scalar(s, bench.DT, 2000) for s in S0])
    assert out.shape == ref.shape == (hand_loops.LANES, ref.shape[1])
    assert np.isfinite(out[:, :12]).all() and len(set(out[:, 0])) == hand_loops.LANES
    np.testing.assert_array_equal(out.view(np.int64), ref.view(np.int64))


def test_the_pd_hand_loop_computes_usvtracks_trajectory_and_every_metric():
    """The yardstick does the simulator's work: the same final state and every metric the
    simulator accumulates (``check_same``: relative 1e-9, settling times within 1.5 steps),
    and the check fails when the hand loop computes another closed loop."""
    pd, _ = bench.scenarios(1.0)
    sc = pd.updated({"initial.eta": list(ETA0)})
    bench.check_same(sc, bench.hand_pd, ETA0, 60_000, 6)
    other = hand_loops.NUMBERS_ARRAY.copy()
    other[hand_loops.Numbers._fields.index("KP1")] *= 1.01
    stiffer = lambda eta0, n: bench.hand_pd(eta0, n, hand_loops.pd_line_full_valued, other)  # noqa: E731
    with pytest.raises(SystemExit, match="disagree"):
        bench.check_same(sc, stiffer, ETA0, 60_000, 6)
