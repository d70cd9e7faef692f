"""Profiles of the contact unit: built from their exact definitions, checked against the
sample points of the contact reference notes (LMA: points of the public 0.1 mm table; rails:
the published segment end points) within 0.01 mm, C1 continuity where the definition is
tangent, and rejection of bad names and malformed files with the name or file and line."""
from __future__ import annotations

import numpy as np
import pytest

from subsystems.contact import profiles as P

TOL = 0.01  # mm


def distance_to_curve(profile: P.Profile, y: float, z: float) -> float:
    """Shortest distance (mm) from (y, z) to the densely sampled profile curve."""
    yy, zz, _, _ = profile.dense(0.001)
    return float(np.min(np.hypot(yy - y, zz - z)))


# LMA: points of the public coordinate table (contact reference notes, "Sample points").
LMA_SAMPLES = [(-54, 28.0), (-40, 17.423243), (-30, 3.8260335), (-10, 0.45605727), (0, 0),
               (10, -0.2701267), (30, -0.7701267), (45, -1.7701267), (60, -2.7701267), (65, -7.7701267)]
# Rails (z down from the crown): published segment ends. 60N: R8 ends at y = 35.39, z = 14.20;
# UIC60: R80 ends at (25.99, 2.25), R13 at (36.00, 14.26).
RAIL_SAMPLES = {"60N": [(0.0, 0.0), (35.39, 14.20), (-35.39, 14.20)],
                "UIC60": [(0.0, 0.0), (25.99, 2.25), (36.00, 14.26), (-25.99, 2.25)]}


@pytest.mark.parametrize("y, z", LMA_SAMPLES)
def test_lma_passes_through_table_points(y, z):
    prof = P.lma()
    assert abs(prof.evaluate(y)[0][0] - z) < TOL
    assert distance_to_curve(prof, y, z) < TOL


@pytest.mark.parametrize("name", ["60N", "UIC60"])
def test_rails_pass_through_published_points(name):
    prof = P.rail_profile(name)
    for y, z in RAIL_SAMPLES[name]:
        assert distance_to_curve(prof, y, z) < TOL, (name, y, z)


def test_s1002_definition_values():
    """EN 13715 S1002: F(0) = 0 at the rolling circle, flange height 28 mm (section G top at
    S = -55), flange back at S = -70 where section H gives 9.519259302."""
    prof = P.s1002()
    z, _, _ = prof.evaluate([0.0, -55.0, -70.0, 60.0])
    assert z[0] == pytest.approx(0.0, abs=1e-12)
    assert z[1] == pytest.approx(28.0, abs=1e-9)
    assert z[2] == pytest.approx(9.519259302, abs=1e-9)
    assert z[3] == pytest.approx(1.364323640 - 0.066666667 * 60.0, abs=1e-9)


def test_chn60_is_labelled_approximation_with_its_head_width():
    """CHN60's arc centres are not public: the built profile says it is an approximation and
    meets its construction constraint, the published head width 73 mm (here at 16 mm depth)."""
    prof = P.chn60_approximation()
    assert prof.approximate and "APPROXIMATION" in prof.source
    yy = np.linspace(0, prof.y_range[1], 200001)
    z, _, _ = prof.evaluate(yy)
    assert 2 * np.interp(16.0, z, yy) == pytest.approx(73.0, abs=1e-3)
    assert not P.rail_60n().approximate and not P.rail_uic60().approximate


@pytest.mark.parametrize("factory", [P.lma, P.s1002, P.rail_60n, P.rail_uic60, P.chn60_approximation])
def test_profiles_continuous_with_continuous_slope(factory):
    """At every junction the two neighbouring formulas agree in value (C0); in slope too (C1)
    except at the kinks of the definition (LMA: 1:40 -> 1:15 at 30, 1:15 -> 1:1 at 60). The
    tolerance 1e-3 covers the rounding of the published centres (3 decimals)."""
    prof = factory()
    for y in prof.junctions:
        zl, sl = prof.evaluate_one_sided(y, -1)
        zr, sr = prof.evaluate_one_sided(y, +1)
        assert abs(zl - zr) < 1e-3, (prof.name, y, zl - zr)
        if any(abs(y - k) < 1e-9 for k in prof.kinks):
            assert abs(sl - sr) > 1e-2  # a genuine kink of the definition
        else:
            assert abs(sl - sr) < 1e-3, (prof.name, y, sl - sr)


def test_lma_flange_and_tread_geometry():
    """LMA: flange height 28 mm (seed's hmax), 70 deg flank, flange zone starts at the 45 deg
    point of the R14 root arc (y = -24.898 - 14 sin 45 deg = -34.80)."""
    prof = P.lma()
    y, z, dz, _ = prof.dense()
    assert z.max() == pytest.approx(28.0, abs=1e-6)
    flank = prof.evaluate(-39.0)[1][0]
    assert np.degrees(np.arctan(-flank)) == pytest.approx(70.0, abs=0.01)
    assert P.flange_zone_limit(prof) == pytest.approx(-24.898 - 14 * np.sin(np.pi / 4), abs=0.02)


# -- bad input -----------------------------------------------------------------------------------
def test_unknown_profile_name_is_rejected_with_its_name():
    with pytest.raises(P.ProfileError, match="'LM9'.*LMA, S1002"):
        P.wheel_profile("LM9")
    with pytest.raises(P.ProfileError, match="'UIC54'.*CHN60, 60N, UIC60"):
        P.rail_profile("UIC54")


def _write(tmp_path, text):
    path = tmp_path / "worn_wheel.txt"
    path.write_text(text)
    return path


GOOD = "\n".join(f"{y:.1f} {0.01 * y * y:.4f}" for y in np.arange(-60.0, 61.0, 5.0))


@pytest.mark.parametrize("text, pattern", [
    ("# y z\n-60 1\n-50 x2\n", r"worn_wheel.txt, line 3: not a number"),
    ("-60 1\n-50 2 3\n", r"worn_wheel.txt, line 2: expected two numbers"),
    ("-60 1\n-50 2\n-55 2\n", r"worn_wheel.txt, line 3: y = -55.0 does not increase"),
    ("-60 1\n-50 nan\n", r"worn_wheel.txt, line 2: non-finite"),
    ("-60 1\n-50 2\n", r"worn_wheel.txt: a profile needs at least 10 points"),
])
def test_malformed_profile_file_names_file_and_line(tmp_path, text, pattern):
    with pytest.raises(P.ProfileError, match=pattern):
        P.wheel_profile(str(_write(tmp_path, text)))


def test_missing_profile_file_is_named(tmp_path):
    with pytest.raises(P.ProfileError, match="nowhere.txt: cannot read"):
        P.rail_profile(str(tmp_path / "nowhere.txt"))


def test_user_profile_file_loads(tmp_path):
    prof = P.wheel_profile(str(_write(tmp_path, "# measured\n" + GOOD)))
    assert prof.kind == "wheel" and prof.name == "worn_wheel"
    z, dz, _ = prof.evaluate([10.0, 0.0])
    assert z[0] == pytest.approx(1.0, abs=1e-3) and dz[1] == pytest.approx(0.0, abs=1e-3)


def test_profile_choice_from_parameter_file(tmp_path):
    """[profiles] of a contact parameter file: built-in names, or files relative to it."""
    from subsystems.common.params import ParameterError
    from subsystems.contact.parameters import DEFAULT_FILE, load_profile_choice

    default = load_profile_choice()
    assert (default.wheel, default.rail) == ("LMA", "CHN60")  # the paper's pairing (LM -> LMA)
    _write(tmp_path, GOOD)
    toml = tmp_path / "contact.toml"
    toml.write_text(DEFAULT_FILE.read_text().replace('wheel = "LMA"', 'wheel = "worn_wheel.txt"'))
    choice = load_profile_choice(toml)
    assert choice.wheel == str(tmp_path / "worn_wheel.txt") and choice.rail == "CHN60"
    assert P.wheel_profile(choice.wheel).name == "worn_wheel"
    toml.write_text(DEFAULT_FILE.read_text().replace('rail = "CHN60"', 'rail = "CHN60"\ntyre = "x"'))
    with pytest.raises(ParameterError, match="unknown key.*tyre"):
        load_profile_choice(toml)
