"""Track irregularity generator and measured-file loader (subsystems/track_bridge/irregularity.py).

The checks: "The synthetic generator reproduces its target spectrum: the PSD estimated from a
long sample (Welch) lies within +-20 % of the target over the band, and its RMS matches the
integral of the spectrum within 5 %." Plus determinism, the component <-> rail algebra, and the
measured-file format with its errors. Pure numpy/scipy, fast (a few seconds in all).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, signal

from subsystems.track_bridge import irregularity as irr
from subsystems.track_bridge.irregularity import (COMPONENTS, SPECTRA, IrregularityError, Profile,
                                                  from_components, load_measured, synthesize,
                                                  target_psd)

LENGTH = 40_000.0          # m: 160 001 samples per component at dx = 0.25 m
DX = 0.25
BAND = (1.0, 120.0)        # default wavelength band (m)
SEED = 2024
ALL_SPECTRA = sorted(SPECTRA)


@pytest.fixture(scope="module")
def long_samples():
    """One 40 km sample of every spectrum, cached for the module (about 0.5 s in all)."""
    return {name: synthesize(name, LENGTH, SEED, *BAND, dx=DX) for name in ALL_SPECTRA}


def _untapered(profile: Profile, length: float, wavelength_max: float) -> dict[str, np.ndarray]:
    """The components with the two tapered ends cut off."""
    cut = int(math.ceil(irr.taper_length(length, wavelength_max) / profile.dx)) + 1
    return {k: v[cut:-cut] for k, v in profile.components().items()}


def _band_variance(spectrum: str, component: str, lmin: float, lmax: float) -> float:
    """integral of S dOmega over [2 pi/lmax, 2 pi/lmin] (m^2), by adaptive quadrature in log Omega."""
    lo, hi = math.log(2 * math.pi / lmax), math.log(2 * math.pi / lmin)
    value, _ = integrate.quad(lambda u: float(target_psd(spectrum, component, math.exp(u))) * math.exp(u),
                              lo, hi, limit=200, epsrel=1e-8)
    return value


def _octave_band_errors(y: np.ndarray, dx: float, spectrum: str, component: str,
                        lmin: float, lmax: float) -> list[tuple[float, float]]:
    """(band centre rad/m, relative error) of the Welch PSD, averaged in octave bands, against the
    target averaged on the same bins. Welch: Hann, segments of the power of two >= 8 lmax/dx
    samples (>= 8 longest wavelengths: 1024 m for 120 m at 0.25 m), 50 % overlap, no detrending;
    one-sided m^2/(cycle/m) converted to m^2/(rad/m) by 1/(2 pi) at Omega = 2 pi f.
    The octaves run from 1.25 x the lowest band frequency to the highest / 1.25: the edge bins
    are left out because the Hann window smears the spectrum's cut-off into them."""
    nperseg = 1 << math.ceil(math.log2(8 * lmax / dx))
    f, p = signal.welch(y, fs=1.0 / dx, window="hann", nperseg=nperseg, detrend=False)
    w, s = 2 * math.pi * f, p / (2 * math.pi)
    w_lo, w_hi = 2 * math.pi / lmax * 1.25, 2 * math.pi / lmin / 1.25
    edges = w_lo * 2.0 ** np.arange(0, 1 + math.floor(math.log2(w_hi / w_lo)))
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        m = (w >= a) & (w < b)
        assert m.sum() >= 10, "an octave holds too few Welch bins to be a reliable estimate"
        out.append((math.sqrt(a * b), float(np.mean(s[m]) / np.mean(target_psd(spectrum, component, w[m])) - 1)))
    return out


# --------------------------------------------------------------------------------------------------
# the generator reproduces its spectrum
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("spectrum", ALL_SPECTRA)
def test_welch_psd_within_20_percent_of_target(long_samples, spectrum):
    """Check 1 (PSD): Welch estimate of a 40 km sample within +-20 % of target_psd in
    every octave band of 1-120 m, each of the four components. Reference: the spectrum's own
    formula and coefficients (SPECTRA[spectrum].reference). Octave averaging: one realisation of
    a random-phase process gives a per-bin Welch estimate scattered by ~10-15 % (77 segments);
    averaging the bins of an octave brings the scatter to a few % while keeping the comparison
    local in wavelength (6 octaves over the band)."""
    comps = _untapered(long_samples[spectrum], LENGTH, BAND[1])
    for component in COMPONENTS:
        for centre, err in _octave_band_errors(comps[component], DX, spectrum, component, *BAND):
            assert abs(err) < 0.20, (f"{spectrum} {component}: Welch PSD off by {err:+.1%} in the "
                                     f"octave around {centre:.3f} rad/m")


@pytest.mark.parametrize("spectrum", ALL_SPECTRA)
def test_rms_matches_integral_of_spectrum(long_samples, spectrum):
    """Check 1 (RMS): RMS of a 40 km sample (tapered ends cut off) equals
    sqrt(integral of S dOmega over 2 pi/120 .. 2 pi/1 rad/m) within 5 %, each component.
    Reference: the spectrum's own formula (quadrature of target_psd)."""
    comps = _untapered(long_samples[spectrum], LENGTH, BAND[1])
    for component in COMPONENTS:
        rms = float(np.sqrt(np.mean(comps[component] ** 2)))
        expected = math.sqrt(_band_variance(spectrum, component, *BAND))
        assert rms == pytest.approx(expected, rel=0.05), f"{spectrum} {component}"


@pytest.mark.parametrize("spectrum,lmin,lmax,dx", [("german_low", 2.0, 50.0, 0.5),
                                                    ("fra5", 1.5, 200.0, 0.25),
                                                    ("china_hsr", 2.0, 200.0, 0.5)])
def test_other_band_and_step(spectrum, lmin, lmax, dx):
    """The band and the step are honoured: another band and dx, 30 km, RMS within 5 % of the band
    integral and octave-band PSD within 20 %. Reference: target_psd."""
    length = 30_000.0
    p = synthesize(spectrum, length, 5, lmin, lmax, dx=dx)
    assert p.dx == dx and p.n == int(length / dx) + 1
    comps = _untapered(p, length, lmax)
    for component in COMPONENTS:
        y = comps[component]
        assert float(np.sqrt(np.mean(y ** 2))) == pytest.approx(
            math.sqrt(_band_variance(spectrum, component, lmin, lmax)), rel=0.05)
        for centre, err in _octave_band_errors(y, dx, spectrum, component, lmin, lmax):
            assert abs(err) < 0.20, f"{spectrum} {component} at {centre:.3f} rad/m: {err:+.1%}"


def test_band_limits_hold():
    """No power outside the band: the periodogram of a sample above 2 pi/wavelength_min (beyond the
    window's leakage) is below 1e-6 of the in-band level. Reference: the generator's definition."""
    p = synthesize("german_low", 20_000.0, 1, 4.0, 60.0, dx=0.25)
    y = _untapered(p, 20_000.0, 60.0)["vertical"]
    f, s = signal.welch(y, fs=4.0, nperseg=4096)
    w = 2 * math.pi * f
    inside = s[(w > 2 * math.pi / 60 * 1.3) & (w < 2 * math.pi / 4 / 1.3)].mean()
    above = s[w > 2 * math.pi / 4 * 1.3].max()
    assert above < 1e-6 * inside


# --------------------------------------------------------------------------------------------------
# the spectra's formulas and unit conversions
# --------------------------------------------------------------------------------------------------

def test_german_formulas_and_cross_level_conversion():
    """German spectra as in Zhai (2020) ch. 3 / Claus & Schiehlen (1998): S_v = A_v Wc^2/((W^2+Wr^2)
    (W^2+Wc^2)); the source's cross-level (A_v/b^2)..., an angle PSD in rad^2/(rad/m), times (2b)^2
    = 1.5^2 m^2 gives the height difference in m^2/(rad/m); gauge A_g Wc^2 W^2/(...(W^2+Ws^2))."""
    w = np.array([0.1, 1.0, 3.0])
    wc, wr, ws, b = 0.8246, 0.0206, 0.4380, 0.75
    for name, av, aa, ag in [("german_low", 4.032e-7, 2.119e-7, 5.32e-8),
                             ("german_high", 1.080e-6, 6.125e-7, 1.032e-7)]:
        base = wc ** 2 / ((w ** 2 + wr ** 2) * (w ** 2 + wc ** 2))
        high = base * w ** 2 / (w ** 2 + ws ** 2)
        np.testing.assert_allclose(target_psd(name, "vertical", w), av * base, rtol=1e-14)
        np.testing.assert_allclose(target_psd(name, "alignment", w), aa * base, rtol=1e-14)
        np.testing.assert_allclose(target_psd(name, "cross_level", w), (2 * b) ** 2 * av / b ** 2 * high,
                                   rtol=1e-14)
        np.testing.assert_allclose(target_psd(name, "gauge", w), ag * high, rtol=1e-14)


def test_fra_formulas_and_cm2_conversion():
    """FRA classes as in Hamid & Yang (1983) / Zhai (2020) ch. 3: S_v = k A_v Wc^2/(W^2(W^2+Wc^2)),
    k = 0.25, Wc = 0.8245 rad/m, A in cm^2.rad/m in the source -> x 1e-4 in m^2.rad/m (class 1
    A_v = 1.2107 cm^2.rad/m = 1.2107e-4 m^2.rad/m, as in Lei & Noda 2002); cross-level = gauge =
    4 k A_v Wc^2/((W^2+Wc^2)(W^2+Ws^2))."""
    w = np.array([0.1, 1.0])
    wc = 0.8245
    av, aa, ws = 1.2107e-4, 3.3634e-4, 0.6046
    shape = wc ** 2 / (w ** 2 * (w ** 2 + wc ** 2))
    np.testing.assert_allclose(target_psd("fra1", "vertical", w), 0.25 * av * shape, rtol=1e-14)
    np.testing.assert_allclose(target_psd("fra1", "alignment", w), 0.25 * aa * shape, rtol=1e-14)
    cl = av * wc ** 2 / ((w ** 2 + wc ** 2) * (w ** 2 + ws ** 2))
    np.testing.assert_allclose(target_psd("fra1", "cross_level", w), cl, rtol=1e-14)
    np.testing.assert_allclose(target_psd("fra1", "gauge", w), cl, rtol=1e-14)
    # better classes are smoother: vertical PSD falls monotonically from class 1 to class 6
    v = [float(target_psd(f"fra{c}", "vertical", 0.5)) for c in range(1, 7)]
    assert all(a > b for a, b in zip(v, v[1:]))


def test_china_piecewise_and_per_rad_conversion():
    """TB/T 3352-2014: S(f) = A/f^n, f in 1/m, S in mm^2/(1/m); vertical between f = 0.0474 and 0.1533
    uses A = 1.9784e-2, n = 1.3643. S_W(W) = S_f(W/2pi) x 1e-6/(2 pi). The published segments meet at
    their breakpoints (within 0.5 %), which a mistyped coefficient would break."""
    f = 0.1
    expected = 1.9784e-2 / f ** 1.3643 * 1e-6 / (2 * math.pi)
    assert float(target_psd("china_hsr", "vertical", 2 * math.pi * f)) == pytest.approx(expected, rel=1e-13)
    for component, (breaks, _) in irr.CHINA_HSR.items():
        for fb in breaks:
            below, at = target_psd("china_hsr", component, 2 * math.pi * np.array([fb * (1 - 1e-9), fb]))
            assert at == pytest.approx(below, rel=5e-3), f"{component} jumps at f = {fb} 1/m"
    assert SPECTRA["china_hsr"].valid_wavelengths == (2.0, 200.0)


def test_every_spectrum_is_cited():
    """Every spectrum names its source and the units it was converted from."""
    assert set(SPECTRA) == {"german_low", "german_high", *(f"fra{c}" for c in range(1, 7)), "china_hsr"}
    for spec in SPECTRA.values():
        assert spec.reference and spec.units and spec.coefficients
        w = np.geomspace(0.01, 10.0, 50)
        for component in COMPONENTS:
            s = spec.psd(component, w)
            assert s.shape == w.shape and np.all(np.isfinite(s)) and np.all(s > 0)


def test_target_psd_rejects_bad_input():
    """Unknown spectrum (lists the known ones), unknown component, omega <= 0 or not finite."""
    with pytest.raises(IrregularityError, match="known: german_low, german_high, fra1"):
        target_psd("german_medium", "vertical", 1.0)
    with pytest.raises(IrregularityError, match="component"):
        target_psd("fra6", "twist", 1.0)
    for bad in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(IrregularityError, match="omega"):
            target_psd("fra6", "vertical", [1.0, bad])


# --------------------------------------------------------------------------------------------------
# determinism, ends, components
# --------------------------------------------------------------------------------------------------

def test_deterministic_and_seeded():
    """Same (spectrum, length, seed, band, dx, x0): identical profile; another seed: a different
    one; the four components are independent draws (correlation well below 0.1)."""
    a = synthesize("german_low", 3000.0, 11)
    b = synthesize("german_low", 3000.0, 11)
    c = synthesize("german_low", 3000.0, 12)
    np.testing.assert_array_equal(a.samples, b.samples)
    assert a.source == b.source and "seed 11" in a.source and "german_low" in a.source
    assert not np.allclose(a.samples, c.samples)
    comps = synthesize("fra6", 20_000.0, 3).components()
    r = np.corrcoef([comps[k] for k in COMPONENTS])
    assert np.max(np.abs(r - np.eye(4))) < 0.1
    shifted = synthesize("german_low", 3000.0, 11, x0=125.0)
    assert shifted.x0 == 125.0 and shifted.x[0] == 125.0
    np.testing.assert_array_equal(shifted.samples, a.samples)


def test_profile_starts_and_ends_at_zero():
    """The cosine taper brings the profile and its slope to 0 at both ends (no step when a wheel
    enters or leaves it); the grid, dtype and layout are as documented."""
    p = synthesize("fra4", 2000.0, 0)
    assert p.samples.shape == (4, 8001) and p.samples.dtype == np.float64 and p.samples.flags.c_contiguous
    assert p.x[-1] == pytest.approx(2000.0) and p.x_end == pytest.approx(2000.0)
    np.testing.assert_array_equal(p.samples[:, 0], 0.0)
    assert np.max(np.abs(p.samples[:, -1])) < 1e-15
    slopes = p.slopes()
    assert slopes.shape == p.samples.shape and slopes.flags.c_contiguous
    typical = np.max(np.abs(slopes))
    assert np.max(np.abs(slopes[:, [0, -1]])) < 1e-3 * typical


def test_from_components_round_trip():
    """components() gives back what from_components() was given; rails by z_L = v + c/2,
    z_R = v - c/2, y_L = a + g/2, y_R = a - g/2 (rows yL, zL, yR, zR)."""
    rng = np.random.default_rng(0)
    v, a, c, g = rng.normal(size=(4, 50)) * 1e-3
    p = from_components(10.0, 0.5, v, a, c, g, "test")
    back = p.components()
    for name, value in zip(COMPONENTS, (v, a, c, g)):
        np.testing.assert_allclose(back[name], value, rtol=0, atol=1e-18)
    np.testing.assert_allclose(p.samples, [a + g / 2, v + c / 2, a - g / 2, v - c / 2], atol=1e-18)
    with pytest.raises(IrregularityError, match="differ in length"):
        from_components(0.0, 0.5, v, a, c, g[:-1], "test")


def test_slopes_second_order():
    """slopes() is np.gradient with second-order edges: exact on a quadratic, close on a sine."""
    x = 0.1 * np.arange(200)
    quad = 1e-4 * x ** 2
    p = from_components(0.0, 0.1, quad, np.sin(x), 0 * x, 0 * x, "test")
    zl_slope = p.slopes()[1]
    np.testing.assert_allclose(zl_slope, 2e-4 * x, rtol=0, atol=1e-15)
    np.testing.assert_allclose(p.slopes()[0], np.cos(x), atol=4e-3)  # h^2/3 at the ends


def test_profile_is_checked_and_frozen():
    """A Profile refuses a wrong shape, a non-finite sample, dx <= 0; its samples are read-only."""
    with pytest.raises(IrregularityError, match="shape"):
        Profile(0.0, 0.25, np.zeros((3, 10)), "x")
    with pytest.raises(IrregularityError, match="not finite"):
        Profile(0.0, 0.25, np.full((4, 10), np.nan), "x")
    with pytest.raises(IrregularityError, match="dx"):
        Profile(0.0, 0.0, np.zeros((4, 10)), "x")
    p = Profile(0.0, 0.25, np.zeros((4, 10)), "x")
    with pytest.raises(ValueError):
        p.samples[0, 0] = 1.0


@pytest.mark.parametrize("kwargs,parameter", [
    ({"spectrum": "german_medium"}, "spectrum"),
    ({"length": 100.0}, "length"),            # not > wavelength_max (120 m)
    ({"length": -5.0}, "length"),
    ({"length": float("nan")}, "length"),
    ({"wavelength_min": 0.0}, "wavelength_min"),
    ({"wavelength_min": 130.0}, "wavelength_max"),   # min above max
    ({"wavelength_max": 1.0}, "wavelength_max"),
    ({"dx": 0.3}, "dx"),                      # > wavelength_min/4
    ({"dx": 0.0}, "dx"),
    ({"seed": -1}, "seed"),
    ({"seed": 1.5}, "seed"),
    ({"seed": True}, "seed"),
    ({"x0": float("inf")}, "x0"),
    ({"length": 1e9}, "length"),              # too many samples
])
def test_synthesize_validates_arguments(kwargs, parameter):
    """Each bad argument is refused with an IrregularityError naming the parameter."""
    args = {"spectrum": "german_low", "length": 1000.0, "seed": 0, **kwargs}
    with pytest.raises(IrregularityError, match=f"^{parameter}"):
        synthesize(**args)


def test_unknown_spectrum_lists_the_known_ones():
    with pytest.raises(IrregularityError) as info:
        synthesize("uic_b176", 1000.0, 0)
    for name in SPECTRA:
        assert name in str(info.value)


# --------------------------------------------------------------------------------------------------
# measured files
# --------------------------------------------------------------------------------------------------

def _write(tmp_path, text, name="track.txt"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_measured_round_trip(tmp_path):
    """A profile written in the documented format (default column order, header, comments, SI)
    loads back to the same grid and samples; the source names the file."""
    p = synthesize("german_low", 500.0, 4, 2.0, 100.0, dx=0.5, x0=20.0)
    yl, zl, yr, zr = p.samples
    lines = ["# quakerail measured irregularity, m", "",
             "x vertical_left vertical_right lateral_left lateral_right"]
    lines += [f"{x:.17g} {a:.17g} {b:.17g} {c:.17g} {d:.17g}" for x, a, b, c, d in zip(p.x, zl, zr, yl, yr)]
    path = _write(tmp_path, "\n".join(lines) + "\n")
    q = load_measured(path)
    assert q.x0 == pytest.approx(20.0) and q.dx == pytest.approx(0.5, rel=1e-12) and q.n == p.n
    np.testing.assert_allclose(q.samples, p.samples, rtol=0, atol=1e-18)
    assert str(path) in q.source and "resampled" not in q.source


def test_measured_header_sets_column_order(tmp_path):
    """A header with another column order, comma separated: the columns are taken by name."""
    path = _write(tmp_path, "lateral_right, x, vertical_right, lateral_left, vertical_left\n"
                            "4e-3, 0.0, 2e-3, 3e-3, 1e-3\n"
                            "8e-3, 1.0, 6e-3, 7e-3, 5e-3\n"
                            "0, 2.0, 0, 0, 0\n")
    p = load_measured(path)
    np.testing.assert_allclose(p.samples, [[3e-3, 7e-3, 0], [1e-3, 5e-3, 0], [4e-3, 8e-3, 0], [2e-3, 6e-3, 0]])
    assert (p.x0, p.dx) == (0.0, 1.0)


def test_measured_without_header_uses_default_order(tmp_path):
    """No header: x vertical_left vertical_right lateral_left lateral_right."""
    p = load_measured(_write(tmp_path, "0 1e-3 2e-3 3e-3 4e-3\n2 5e-3 6e-3 7e-3 8e-3\n4 0 0 0 0\n"))
    np.testing.assert_allclose(p.samples, [[3e-3, 7e-3, 0], [1e-3, 5e-3, 0], [4e-3, 8e-3, 0], [2e-3, 6e-3, 0]])
    assert p.dx == 2.0


def test_measured_non_uniform_x_is_resampled(tmp_path):
    """Non-uniform x: linear resampling onto dx = the smallest spacing, said in the source."""
    path = _write(tmp_path, "0.0 0 0 0 0\n0.5 1e-3 0 0 0\n2.0 4e-3 0 0 0\n2.6 4e-3 0 0 0\n")
    p = load_measured(path)
    assert p.dx == pytest.approx(0.5) and p.n == 6 and p.x0 == 0.0
    np.testing.assert_allclose(p.samples[1], [0, 1e-3, 2e-3, 3e-3, 4e-3, 4e-3], atol=1e-15)
    assert "resampled" in p.source and "0.5" in p.source


@pytest.mark.parametrize("text,line,message", [
    ("x vertical_left vertical_right lateral_left lateral_right\n0 0 0 0 0\n1 0 0 0\n", 3, "4 columns"),
    ("# c\n0 0 0 0 0\n1 0 zero 0 0\n", 3, "'zero' is not a number"),
    ("0 0 0 0 0\n1 0 0 nan 0\n", 2, "not finite"),
    ("0 0 0 0 0\n1 0 0 inf 0\n", 2, "not finite"),
    ("0 0 0 0 0\n1 0 0 0 0\n1 0 0 0 0\n", 3, "increase strictly"),
    ("0 0 0 0 0\n2 0 0 0 0\n1 0 0 0 0\n", 3, "increase strictly"),
    ("x vertical_left vertical_right lateral_left cant\n0 0 0 0 0\n1 0 0 0 0\n", 1, "unknown column name 'cant'"),
    ("x x vertical_right lateral_left lateral_right\n0 0 0 0 0\n1 0 0 0 0\n", 1, "appears twice"),
    ("0 0 0 0 0\n0.25 3.0 0 0 0\n", 2, "is the file in mm"),
])
def test_measured_errors_name_file_and_line(tmp_path, text, line, message):
    """Each malformed file is refused with an IrregularityError naming the file and the line."""
    path = _write(tmp_path, text, "bad.txt")
    with pytest.raises(IrregularityError) as info:
        load_measured(path)
    assert f"{path}:{line}:" in str(info.value)
    assert message in str(info.value)


def test_measured_file_level_errors(tmp_path):
    """Unreadable (missing, a directory, UTF-16) and fewer than 3 rows (the slopes take three): the
    file is named."""
    for path in (tmp_path / "missing.txt", tmp_path):
        with pytest.raises(IrregularityError, match="cannot read") as info:
            load_measured(path)
        assert str(path) in str(info.value)
    binary = tmp_path / "binary.txt"
    binary.write_bytes(b"\xff\xfe\x00\x81 0 0 0 0\n")
    with pytest.raises(IrregularityError, match="cannot read"):
        load_measured(binary)
    header = "x vertical_left vertical_right lateral_left lateral_right\n"
    for text in ("", "# only a comment\n", header + "0 0 0 0 0\n", header + "0 0 0 0 0\n1 0 0 0 0\n"):
        path = _write(tmp_path, text, "short.txt")
        with pytest.raises(IrregularityError, match="need at least 3") as info:
            load_measured(path)
        assert str(path) in str(info.value)


def test_measured_x_with_few_digits_is_uniform(tmp_path):
    """x written with few digits (within 1 % of a step of the uniform grid) is taken as uniform:
    no resampling, dx from the end points."""
    rows = [f"{k / 3:.3f} {1e-3 * k} 0 0 0" for k in range(7)]  # 0.000 0.333 0.667 1.000 ...
    p = load_measured(_write(tmp_path, "\n".join(rows) + "\n"))
    assert "resampled" not in p.source and p.n == 7
    assert p.dx == pytest.approx(1 / 3, rel=1e-9)
    np.testing.assert_allclose(p.samples[1], 1e-3 * np.arange(7))
