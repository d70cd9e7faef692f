"""The paper's Table 5 sine cases on plain track, through the built FMUs (fmpy).

Reference: Jin et al. (2016), Figs. 11-13 (after Nishimura et al., their ref. [23]): in all three
cases the vertical forces of the wheels of wheelset 1 rock between 0 and about 200 kN; the wheels
lift and land and the car keeps its rails. Read as acceptance (orchestrator.validation.sine):
Fz touches 0 and at least one lift-off ends in a landing, the peak in the 5 ms output is at most
250 kN (the plotted range with a 50 kN margin), the lateral derailment criterion (94 mm, section
2.4) is not reached and the run completes. The uplift criterion may be exceeded.

The printed-value set (Table 1 as printed, subsystems/vehicle/car_jin2016_printed.toml) differs
from the default set in the secondary lateral and longitudinal dampers (1.22e3 instead of 2.5e4
N s/m) and the anti-roll stiffness (1.6e6 instead of 3.2e6 N m/rad per truck). Its case 1
(0.5 Hz, below the car body's 0.64 Hz lower-sway mode, which the printed dampers leave about
2 % damped) rocks far harder: the second test documents that, with bounds set from the model's
own outcome (printed in the test output; sensitivity study: 466 kN / 437 mm printed against
121 kN / 29 mm default), not from the paper.
"""
from __future__ import annotations

import pytest

from orchestrator.validation.sine import PEAK_BOUND_KN, describe, run_case
from subsystems.vehicle.parameters import PRINTED_FILE, overrides_of

pytestmark = pytest.mark.slow  # whole Table 5 runs (4-11 s each) through the FMUs


@pytest.fixture(scope="module")
def default_runs(built_fmus):
    return {case: run_case(case, "plain track") for case in (1, 2, 3)}


def test_default_set_reproduces_figs_11_to_13_on_plain_track(default_runs):
    for case, r in default_runs.items():
        print(describe(r))
    for case, r in default_runs.items():
        assert r.status == "completed", (case, r.message)
        assert r.min_fz_kN == 0.0, case                 # the wheels lift ...
        assert r.n_landed >= 1, case                    # ... and land again
        assert r.peak_fz_kN <= PEAK_BOUND_KN, case      # within the paper's plotted range + 50 kN
        assert not r.lateral_exceeded, case             # the car keeps its rails laterally
        assert r.meets_figs


def test_printed_set_rocks_case_1_much_harder(default_runs, built_fmus):
    overrides = overrides_of(PRINTED_FILE)
    assert overrides == {"c2x": 1.22e3, "c2y": 1.22e3, "k_antiroll": 1.6e6}  # Table 1 as printed
    printed = run_case(1, "plain track", overrides, "printed")
    default = default_runs[1]
    print(describe(default))
    print(describe(printed))
    assert printed.status == "completed" and not printed.lateral_exceeded
    # Model outcome, not a paper value: the weakly damped lower sway throws the car twice as far.
    assert printed.peak_fz_kN > PEAK_BOUND_KN
    assert printed.peak_fz_kN > 2.0 * default.peak_fz_kN
    assert printed.peak_uplift_m > 5.0 * default.peak_uplift_m   # tipped onto one rail, not rocking
    assert printed.liftoff_total_s > default.liftoff_total_s
