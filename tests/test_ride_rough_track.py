"""The high-speed check: the car on the German low-disturbance track at 97 m/s, no
earthquake, evaluated as acceptance tests process it (orchestrator/validation/ride.py: UIC 518 /
EN 14363 filtering, sliding means and percentiles as the GENSYS course page summarises them).

References: closed forms for the processing (a constant signal, a sine the filters keep or
remove, the 2 m sliding mean); the acceptance limits for the runs ((Y/Q)_2m <= 0.8, UIC 518 / EN
14363; (SumY)_2m <= 10 + P0/3 kN, Prud'homme); convergence in the step between h and h/2.
No publication's figures for this car and track could be checked here (docs/validation.md, Track
irregularities): the runs are held to the limits a car fit for the speed must meet."""
from __future__ import annotations

import numpy as np
import pytest

from orchestrator.validation.ride import ride_figures, rough_track_config, run_figures

FS = 4000.0


def _ramp(t):
    """Raised-cosine ramps over the first and last second (a run starts at rest and ends anywhere;
    the evaluation skips both seconds)."""
    up = 0.5 - 0.5 * np.cos(np.pi * np.clip(t, 0.0, 1.0))
    return up * up[::-1]


def _signals(n=40000, fz=None, fy=None, ay=None, az=None):
    t = np.arange(n) / FS
    z = np.zeros((8, n))
    return (t, z + (0.0 if fy is None else fy(t)), z + (60e3 if fz is None else fz(t)),
            np.zeros(n) if ay is None else ay(t), np.zeros(n) if az is None else az(t))


def test_constant_loads_and_ratios():
    t, fy, fz, ay, az = _signals(fy=lambda t: 12e3 + 0 * t)
    r = ride_figures(t, fy, fz, ay, az, np.full(8, 60e3), speed=50.0)
    assert r["wheel_load_cov_raw"] == pytest.approx(0.0, abs=1e-12)
    assert r["unloading_20hz"] == pytest.approx(0.0, abs=1e-9)
    assert r["yq_2m"] == pytest.approx(0.2, rel=1e-9)
    assert r["qp_raw_max"] == pytest.approx(0.2, rel=1e-12)
    assert r["sum_y_2m_kn"] == pytest.approx(24.0, rel=1e-9)        # both wheels of an axle, 12 kN each
    assert r["sum_y_2m_limit_kn"] == pytest.approx(10 + 120 / 3)   # axle load 120 kN


def test_filters_keep_and_remove_what_the_standard_says():
    a = 6e3
    # a 50 Hz wheel-load ripple: in the raw CoV, gone at 20 Hz
    t, fy, fz, ay, az = _signals(fz=lambda t: 60e3 + a * np.sin(2 * np.pi * 50 * t),
                                 ay=lambda t: 0.3 * np.sin(2 * np.pi * 2 * t) * _ramp(t),   # in 0.4-10 Hz
                                 az=lambda t: 0.3 * np.sin(2 * np.pi * 30 * t) * _ramp(t))  # out of it
    r = ride_figures(t, fy, fz, ay, az, np.full(8, 60e3), speed=50.0)
    assert r["wheel_load_cov_raw"] == pytest.approx(a / np.sqrt(2) / 60e3, rel=1e-3)
    # forwards and backwards through a 4th-order Butterworth at 20 Hz: |H|^2 = 1/(1 + (50/20)^8) =
    # 6.5e-4 of the amplitude, plus the transients at the record's ends
    assert r["wheel_load_cov_20hz"] < 3e-3 * r["wheel_load_cov_raw"]
    assert r["car_ay_rms"] == pytest.approx(0.3 / np.sqrt(2), rel=0.01)   # 2 Hz: inside the band
    assert r["car_az_rms"] < 1e-3 * 0.3   # (30/10)^8: 1.5e-4 of the amplitude
    # a 5 Hz lateral force at 50 m/s: 10 m wavelength; the 2 m sliding mean keeps sinc(0.2) of it
    t, fy, fz, ay, az = _signals(fy=lambda t: 12e3 * np.sin(2 * np.pi * 5 * t))
    r = ride_figures(t, fy, fz, ay, az, np.full(8, 60e3), speed=50.0)
    kept = np.sinc(2.0 / 10.0)                                       # mean of a sine over 1/5 of its period
    # |Y|/Q averaged over 2 m: the rectified sine's local mean; its peak lies between the
    # sine's kept amplitude and the full one
    assert 0.2 * kept * 0.9 < r["yq_2m"] < 0.2
    assert r["sum_y_2m_kn"] == pytest.approx(24.0 * kept, rel=0.01)


def test_history_must_be_uniform_and_fast_enough():
    t, fy, fz, ay, az = _signals(n=1000)
    with pytest.raises(ValueError, match="at least 200 Hz"):
        ride_figures(t[::40], fy[:, ::40], fz[:, ::40], ay[::40], az[::40], np.full(8, 60e3), 50.0)
    t2 = t.copy()
    t2[500:] += 0.1
    with pytest.raises(ValueError, match="uniform step"):
        ride_figures(t2, fy, fz, ay, az, np.full(8, 60e3), 50.0)


@pytest.mark.slow
def test_97_m_s_on_german_low_is_converged_in_the_step():
    """Seed 1, 10 s (1-9 s evaluated): every figure within 1 % between h = 1e-4 and 5e-5 s
    (measured, seed 1: the largest change of these 0.11 %, (Y/Q)_2m; the fraction of samples with a
    wheel in the air, not asserted, changes by 0.46 %)."""
    h1 = run_figures(rough_track_config(97.0, yaw_damper_c=3.0e5, step=1e-4))
    h2 = run_figures(rough_track_config(97.0, yaw_damper_c=3.0e5, step=5e-5))
    for key in ("wheel_load_cov_raw", "wheel_load_cov_20hz", "unloading_20hz", "q20_max_kn", "yq_2m",
                "sum_y_2m_kn", "car_ay_rms", "car_az_rms", "car_ay_max", "car_az_max"):
        assert h2[key] == pytest.approx(h1[key], rel=0.01), key


@pytest.mark.slow
def test_yaw_dampers_make_the_car_pass_the_lateral_acceptance_limits_at_97_m_s():
    """The paper's car hunts at 97 m/s (docs/validation.md): on the German low track its (Y/Q)_2m and
    (SumY)_2m exceed the limits (measured 1.28 and 102 kN, seed 1). With MPE2019's yaw dampers
    both hold on three seeds (measured 0.19-0.61 and 17-44 kN against 0.8 and 46 kN)."""
    without = run_figures(rough_track_config(97.0, seed=1, yaw_damper_c=0.0))
    assert without["yq_2m"] > 0.8 and without["sum_y_2m_kn"] > without["sum_y_2m_limit_kn"]
    for seed in (1, 2, 3):
        r = run_figures(rough_track_config(97.0, seed=seed, yaw_damper_c=3.0e5))
        assert r["yq_2m"] < 0.8, (seed, r)
        assert r["sum_y_2m_kn"] < r["sum_y_2m_limit_kn"], (seed, r)
        assert r["car_ay_rms"] < 0.5 * without["car_ay_rms"], (seed, r)
