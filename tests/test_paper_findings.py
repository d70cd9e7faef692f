"""The paper's qualitative findings (Jin et al. 2016, section 5.2), asserted on a real study.

Jin et al. find, over their 18 records: (1) the vertical component changes the derailment
intensity by little: |Ir| = |1 - DIG(L+V)/DIG(L)| mostly below 10 % ("the derailment intensity
overestimation will be very likely below 20 %"); (2) DID scatters less than DIG across records
("the standard deviation of the DID is smaller than that of the DIG ... the PDA is a more
effective indicator for derailment than PGA"), compared here by the coefficient of variation.

The study: the first RECORDS records of the embedded suite (orchestrator/suite.py: synthetic
two-component records, V/H 0.4-1.0), both cases, the default scenario (paper's car and bridge,
30 m/s), either displacement criterion, hunt and fill to 0.02 g, compiled transport, 2 workers.
The statistics are the study's own (``statistics.json`` "findings", orchestrator.ida.findings).
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
RECORDS = 8


@pytest.fixture(scope="module")
def study_stats(tmp_path_factory, built_fmus):
    from orchestrator.ida import load_study, run_study

    folder = tmp_path_factory.mktemp("findings")
    (folder / "study.toml").write_text(f"""[study]
scenario = "{(REPO / 'cosim.toml').as_posix()}"
cases = ["L", "L+V"]
output = "out"
[search]
start = 0.1
step = 0.1
tolerance = 0.02
maximum = 1.5
[records]
suite = "embedded"
count = {RECORDS}
[execution]
workers = 2
""")
    result = run_study(load_study(folder / "study.toml"), progress=False)
    assert not result.failed, result.failed
    return json.loads((folder / "out" / "statistics.json").read_text())


@pytest.mark.slow
def test_the_vertical_component_changes_dig_by_little(study_stats):
    e = study_stats["findings"]["Ir_small"]
    assert e["n"] == RECORDS
    assert e["holds"] is True, e          # more than half the records with |Ir| < 10 %


@pytest.mark.slow
def test_did_scatters_less_than_dig(study_stats):
    for case in ("L", "LV"):
        e = study_stats["findings"][f"DID_scatters_less_{case}"]
        assert e["n"] == RECORDS and e["holds"] is True, (case, e)
