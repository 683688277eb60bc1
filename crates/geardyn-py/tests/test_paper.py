"""The paper's Table 3 from Python, against the library's golden copy."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import geardyn
from conftest import ROOT

GOLDEN = ROOT / "crates" / "geardyn" / "tests" / "golden"


def golden(name):
    with open(GOLDEN / name, newline="") as f:
        rows = list(csv.reader(f))
    return [[float(x) for x in r] for r in rows[1:]]


@pytest.fixture(scope="module")
def fast():
    return geardyn.reproduce_paper(fast=True, threads=2)


def test_the_paper_values():
    p = geardyn.paper_table_3()
    assert p.n_rows == 8 and list(p["sim"]) == list(range(1, 9))
    assert p["amp_y_p_m"][0] == pytest.approx(1.456e-6, rel=1e-12)
    assert p["freq_x_g_rad_s"][7] == 251.3


def test_fast_table_3_equals_the_golden_copy(fast):
    """The golden tables, written with 6 decimals in um and 2 in rad/s, as tests/paper.rs checks them."""
    t = fast.table
    assert list(t["sim"]) == list(range(1, 9))
    for name, amp, freq in (
        ("table3_fast.csv", "amp", "freq"),
        ("table3_paper_bins_fast.csv", "paper_bin_amp", "paper_bin_freq"),
    ):
        for i, row in enumerate(golden(name)):
            assert int(row[0]) == i + 1
            for c, ch in enumerate(geardyn.PAPER_CHANNELS):
                a = t[f"{amp}_{ch}_m"][i] * 1e6
                assert abs(a - row[1 + c]) < 2e-6 + 1e-6 * row[1 + c], (name, i + 1, ch, a, row[1 + c])
                assert abs(t[f"{freq}_{ch}_rad_s"][i] - row[5 + c]) < 0.01, (name, i + 1, ch)
    assert np.all(t["steps"] == 1_249_900)


def test_paper_result_parts(fast):
    assert fast.paper.columns == ("sim",) + tuple(f"amp_{c}_m" for c in geardyn.PAPER_CHANNELS) + tuple(
        f"freq_{c}_rad_s" for c in geardyn.PAPER_CHANNELS
    )
    assert fast.natural_frequencies_rad_s.shape == (8, 6)
    np.testing.assert_allclose(fast.rotation_frequencies_rad_s[:, 0], 628.32)
    assert set(fast.spectra) == {4}
    s = fast.spectra[4]["y_p"]
    assert s.resolution_rad_s == pytest.approx(2 * np.pi / 0.125)
    assert s.highest_peak().amplitude == fast.table["amp_y_p_m"][3]
    # The pinion unbalance raises x_p at the pinion's rotation (sims 2, 4, 6, 8), as in the paper.
    e = fast.effects
    assert e["geardyn"]["amp_x_p_m"]["main"]["pinion unbalance"] > 0
    assert e["paper"]["amp_x_p_m"]["main"]["pinion unbalance"] == pytest.approx(
        np.mean([0.260, 0.259, 0.525, 0.525]) * 1e-6 - np.mean([0.001, 0.001, 0.003, 0.003]) * 1e-6, rel=1e-12
    )
    md = fast.markdown()
    assert md.count("\n") == 10 and "| 1 | " in md


def test_results_do_not_depend_on_threads(fast):
    one = geardyn.reproduce_paper(fast=True, threads=1, keep_spectra=())
    for k in fast.table.columns:
        if k != "wall_time_s":
            np.testing.assert_array_equal(one.table[k], fast.table[k], err_msg=k)
    assert one.spectra == {}
