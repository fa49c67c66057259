"""Bit-identity: the scenario files that existed before the real-boat loop give the same bits.

``tests/data/golden.json`` holds a SHA-256 digest of every logged column and the metrics of each
run, recorded by ``tests/make_golden.py``. First recorded with usvtrack 0.1.0 (before vessels,
actuators, sensors and the environment became components); re-recorded once, when the loop's sine
and cosine became usvtrack's own (:mod:`usvtrack.trig`, issue #12). That change moved the smooth
laws' columns by at most 1e-10 of each column's scale and those of laws with sign switches (FITSMC,
FTC-FTTCS with the observer, the sign-form observer) by up to 5e-4 in their chattering inputs; the
metrics by at most 4e-9, except the diverging as-printed FITSMC ablation (control effort 1.3 %):
docs/architecture.md, "Sine and cosine". Re-recorded a second time when the laws and the observer
took usvtrack's tanh in place of libm's (:func:`usvtrack.trig.tanh`, issue #12): the smooth laws'
columns moved by at most 4e-11 of each column's scale, the chattering inputs of FTC-FTTCS with the
observer by up to 7e-4; the metrics by at most 2e-9 (docs/architecture.md, "Sine, cosine and tanh").
"""

from __future__ import annotations

import json

import pytest

from make_golden import OUT, cases, record

GOLDEN = json.loads(OUT.read_text())
CASES = cases()


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_bit_identical_to_recorded_run(name):
    expected = GOLDEN[name]
    got = record(CASES[name])
    assert got["rows"] == expected["rows"]
    changed = [c for c, h in expected["columns"].items() if got["columns"].get(c) != h]
    assert not changed, f"columns that changed: {changed}"
    assert {k: got["metrics"][k] for k in expected["metrics"]} == expected["metrics"]
