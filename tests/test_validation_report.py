"""The validation report (orchestrator validate): what it writes, what it refuses, how a failing
section shows. The sections' physics are tested in their own test files; here the report itself."""
from __future__ import annotations

import math
import sys
import types

import pytest

from orchestrator.validation import Check, Section, bound_check, relative_check
from orchestrator.validation import report as R


def test_relative_and_bound_checks_judge_their_tolerance():
    assert relative_check("f", 5.25, 5.205, 0.01, "Hz", "Fig. 8").passed
    assert not relative_check("f", 5.41, 5.205, 0.01, "Hz", "Fig. 8").passed  # +3.9 %
    assert bound_check("Fz", 249.0, upper=250.0, unit="kN", source="Fig. 11").passed
    assert not bound_check("Fz", 251.0, upper=250.0, unit="kN", source="Fig. 11").passed
    assert not bound_check("Fz min", 1.0, upper=0.0, lower=0.0, unit="kN", source="lift-off").passed


def test_report_lists_every_row_with_its_verdict(tmp_path):
    sections = [Section("Bridge", (relative_check("vertical | midspan", 5.2, 5.205, 0.01, "Hz", "Fig. 8"),
                                   Check("info row", 1.0, 0.76, "g", "", None, "Table 6")), "method text"),
                Section("Sine", (bound_check("peak", 300.0, upper=250.0, unit="kN", source="Figs. 11-13"),))]
    report = R.write_report(tmp_path, sections, quick=True, records=None)
    text = report.read_text()
    assert "**1 checks pass, 1 fail**" in text
    assert "| Bridge | PASS |" in text and "| Sine | **FAIL** |" in text
    assert "vertical \\| midspan" in text  # a '|' in a name does not break the table
    assert "method text" in text and "| info |" in text


def test_folder_is_claimed_and_only_a_report_is_replaced(tmp_path):
    out = tmp_path / "report"
    R.claim_folder(out, force=False)
    assert (out / R.MARKER).is_file()
    with pytest.raises(R.ReportExistsError, match="exists"):
        R.claim_folder(out, force=False)
    R.claim_folder(out, force=True)  # a report folder may be replaced with force
    other = tmp_path / "mine"
    other.mkdir()
    (other / "thesis.tex").write_text("precious")
    with pytest.raises(R.ReportExistsError, match="not a quakerail validation report"):
        R.claim_folder(other, force=True)
    assert (other / "thesis.tex").read_text() == "precious"


def test_a_section_that_raises_is_a_failed_section_not_a_result(tmp_path, monkeypatch):
    broken = types.ModuleType("orchestrator.validation.closed_form")

    def run(out, quick=False):
        raise RuntimeError("FMU missing")
    broken.run = run
    monkeypatch.setitem(sys.modules, "orchestrator.validation.closed_form", broken)
    sections = R.run_sections(tmp_path, ("closed_form",), quick=True, records=None, log=lambda *a: None)
    assert len(sections) == 1 and not sections[0].passed
    assert "RuntimeError: FMU missing" in sections[0].checks[0].name
    assert math.isnan(sections[0].checks[0].measured)


def test_unknown_section_and_missing_records_are_refused_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="unknown validation section"):
        R.validate(tmp_path / "a", only=("bridges",))
    with pytest.raises(FileNotFoundError, match="--records"):
        R.validate(tmp_path / "b", records=tmp_path / "nowhere")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
