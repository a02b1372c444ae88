"""The known excitation on the marker: a zero-mean multisine on its lines, inside the band (docs/design.md §11.8)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from drivermodel.excitation import FREQUENCY_RANGE_HZ, LINES_HZ, MAX_PEAK_MPS, PERIOD_S, Multisine
from sim.validation import InvalidField

SAMPLE_S = 0.05


def one_period(signal: Multisine) -> np.ndarray:
    return signal.value_at(np.arange(0.0, PERIOD_S, SAMPLE_S))


def test_the_excitations_spectrum_has_power_only_on_its_lines_each_in_proportion_to_its_frequency():
    x = one_period(Multisine(0.75, seed=3))
    spectrum = np.abs(np.fft.rfft(x)) * 2 / x.size
    frequencies = np.fft.rfftfreq(x.size, SAMPLE_S)
    on_lines = np.isin(np.round(frequencies, 6), np.round(LINES_HZ, 6))
    assert on_lines.sum() == len(LINES_HZ)
    assert np.max(spectrum[~on_lines]) < 1e-9 * np.max(spectrum)
    amplitudes = spectrum[on_lines]
    np.testing.assert_allclose(amplitudes / amplitudes[0], np.array(LINES_HZ) / LINES_HZ[0], rtol=1e-9)
    low, high = FREQUENCY_RANGE_HZ
    assert all(low <= f <= high for f in frequencies[on_lines])


@settings(max_examples=25, deadline=None)
@given(peak=st.floats(0.05, MAX_PEAK_MPS), seed=st.integers(0, 10_000))
def test_the_excitation_has_zero_mean_and_its_stated_peak_and_the_same_seed_gives_the_same_signal(peak, seed):
    x = one_period(Multisine(peak, seed))
    assert abs(x.mean()) < 1e-9
    assert np.max(np.abs(x)) == pytest.approx(peak, rel=1e-3)
    np.testing.assert_array_equal(x, one_period(Multisine(peak, seed)))


def test_the_excitation_repeats_every_period():
    signal = Multisine(0.5, seed=1)
    t = np.linspace(0.0, 10.0, 41)
    np.testing.assert_allclose(signal.value_at(t), signal.value_at(t + 3 * PERIOD_S), atol=1e-9)


@pytest.mark.parametrize("peak, lines", [(0.0, LINES_HZ), (MAX_PEAK_MPS + 0.01, LINES_HZ), (0.5, (0.01,)),
                                         (0.5, (0.35,)), (0.5, (0.03,)), (0.5, ())])
def test_an_excitation_off_its_grid_or_beyond_the_band_is_refused(peak, lines):
    with pytest.raises(InvalidField):
        Multisine(peak, lines_hz=lines)
