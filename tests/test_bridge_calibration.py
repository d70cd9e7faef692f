"""Bridge calibration measured on the BUILT FMUs through fmpy.

References: Jin et al. 2016, section 2.3 and Figs. 7-8: fundamental lateral 3.465 Hz, fundamental
vertical 5.205 Hz. Tolerances: vertical +-1 % (the girder mass is calibrated on it),
lateral +-3 % (not calibrated: it follows from the mass, the bearing offset and the piers).
The free vibrations are those of orchestrator/validation/bridge.py (100 kN for 1 ms at the
midspan of span 16; a 1 m/s2, 1 ms uniform lateral ground pulse), 12 s at the paper's 0.1 ms step.
"""
from __future__ import annotations

import re

import pytest
from fmpy import read_model_description

from orchestrator.validation import bridge

pytestmark = pytest.mark.slow  # 12 s free vibrations of the bridge FMU, 120 000 steps each

PAPER_VERTICAL_HZ = 5.205  # Jin et al. 2016, section 2.3, Fig. 8
PAPER_LATERAL_HZ = 3.465   # Jin et al. 2016, section 2.3, Fig. 7


@pytest.fixture(scope="module")
def fmus(built_fmus):
    for name in ("track_bridge", "track_bridge_lowest_mode"):
        assert name in built_fmus, f"{name} not built"
    return built_fmus


@pytest.fixture(scope="module")
def vertical(fmus):
    return bridge.free_vibration(fmus["track_bridge"], "vertical")


@pytest.fixture(scope="module")
def lateral(fmus):
    return bridge.free_vibration(fmus["track_bridge"], "lateral")


def test_span_vertical_bending_is_the_papers(vertical):
    """Largest peak of the midspan vertical free vibration of span 16 (the span's bending):
    5.205 Hz +-1 % (Fig. 8); the FMU's published design.f_span_vertical is what it has (+-0.5 %)."""
    f = bridge.spectral_peak(vertical.signal, bridge.H)
    print(f"\nmidspan vertical free-vibration peak {f:.4f} Hz (paper {PAPER_VERTICAL_HZ})")
    assert f == pytest.approx(PAPER_VERTICAL_HZ, rel=0.01)
    assert vertical.summary["design.f_span_vertical"] == pytest.approx(f, rel=0.005)


def test_lateral_is_the_papers(lateral):
    """Largest peak of the midspan lateral free vibration after a uniform lateral ground pulse, and
    the lowest lateral mode the FMU publishes: 3.465 Hz +-3 % (Fig. 7); design.f_span_lateral is
    what the FMU shows (+-0.5 %)."""
    f = bridge.spectral_peak(lateral.signal, bridge.H)
    lowest = lateral.summary["design.f_first_lateral"]
    print(f"\nmidspan lateral free-vibration peak {f:.4f} Hz, lowest lateral mode {lowest:.4f} Hz "
          f"(paper {PAPER_LATERAL_HZ})")
    assert f == pytest.approx(PAPER_LATERAL_HZ, rel=0.03)
    assert lowest == pytest.approx(PAPER_LATERAL_HZ, rel=0.03)
    assert lateral.summary["design.f_span_lateral"] == pytest.approx(f, rel=0.005)


def test_description_states_the_frequencies_the_fmu_has(vertical, fmus):
    """fmpy info's description names the midspan frequencies and the lowest mode of each kind, with
    the values the FMU publishes (the lowest girder-vertical mode is a member of the 30-span cluster
    below the span bending: the bearing offset couples it with the piers' sway)."""
    text = read_model_description(str(fmus["track_bridge"])).description
    s = vertical.summary
    for key in ("design.f_span_vertical", "design.f_span_lateral", "design.f_first_vertical", "design.f_first_lateral"):
        assert f"{s[key]:.3f} Hz" in text, (key, text)
    assert re.search(r"vertical \(span bending\) 5\.2\d\d Hz", text)
    assert s["design.f_first_vertical"] < s["design.f_span_vertical"]


def test_old_calibration_is_reachable_and_why_it_was_replaced(fmus):
    """designs/jin2016_lowest_mode.toml (the alternative calibration) tunes the LOWEST
    girder-vertical mode to 5.205 Hz (its own target, +-1 %); its span bending, measured on its FMU,
    is more than 2 % above the paper's (5.41 Hz measured after a 100 kN impulse, +4 %)."""
    old = bridge.free_vibration(fmus["track_bridge_lowest_mode"], "vertical")
    f = bridge.spectral_peak(old.signal, bridge.H)
    print(f"\nlowest-mode calibration: lowest girder-vertical {old.summary['design.f_first_vertical']:.4f} Hz, "
          f"midspan peak {f:.4f} Hz")
    assert old.summary["design.f_first_vertical"] == pytest.approx(PAPER_VERTICAL_HZ, rel=0.01)
    assert f > 1.02 * PAPER_VERTICAL_HZ
