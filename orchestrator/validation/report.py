"""``orchestrator validate``: run the validation sections and write one markdown report.

Sections (each a module of this package with ``run(out, quick) -> Section``):

- ``closed_form``: the kernels' closed-form checks (Zhai, Hertz, creep, moving load, modes);
- ``bridge``: the bridge's frequencies measured on the built FMU against Figs. 7-8;
- ``sine``: the Table 5 sine cases in the form of Figs. 11-13, plain track and bridge;
- ``convergence``: peak responses and DIG from h to h/2;
- ``table6``: the section 5 IDA on real records against Table 6 (only with ``--records``);
- ``envelope``: the same over study variants of what the paper leaves open, and whether Table 6
  lies inside their range (only with ``--records``).

A section that raises is reported as failed with its error (a software failure is never shown
as a result). The report folder is new: an existing one is refused unless ``force``, and only a
folder holding a report written by this command is replaced.
"""
from __future__ import annotations

import datetime as _dt
import importlib
import math
import os
import shutil
import subprocess
import traceback
from pathlib import Path

from orchestrator.validation import Check, Section

SECTIONS = ("closed_form", "bridge", "sine", "convergence", "table6", "envelope")
#: the sections that run studies on a records folder (skipped without ``--records``)
RECORD_SECTIONS = ("table6", "envelope")
MARKER = ".quakerail-validation"
REPO = Path(__file__).resolve().parents[2]


class ReportExistsError(FileExistsError):
    pass


def _fmt(value: float | None) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return f"{value:.4g}"


def _result(c: Check) -> str:
    return "info" if c.passed is None else ("PASS" if c.passed else "**FAIL**")


def section_markdown(section: Section, folder: Path) -> str:
    lines = [f"## {section.title}", ""]
    if section.text:
        lines += [section.text, ""]
    lines += ["| check | model | reference | tolerance | result | source of the reference |",
              "|---|---|---|---|---|---|"]
    for c in section.checks:
        unit = f" {c.unit}" if c.unit and c.unit != "1" else ""
        model = _fmt(c.measured) + (unit if _fmt(c.measured) else "")
        ref = _fmt(c.reference) + (unit if _fmt(c.reference) else "")
        cells = (c.name, model, ref, c.tolerance, _result(c), c.source)
        lines.append("| " + " | ".join(str(x).replace("|", "\\|").replace("\n", " ") for x in cells) + " |")
    lines.append("")
    for p in section.plots:
        p = Path(p)
        rel = Path(os.path.relpath(p, folder)) if p.is_absolute() else p
        lines.append(f"![{rel.stem}]({rel.as_posix()})")
    if section.plots:
        lines.append("")
    return "\n".join(lines)


def _commit() -> str:
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=REPO, capture_output=True, text=True,
                              timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def claim_folder(out: Path, force: bool) -> None:
    """Create ``out`` for a new report; replace an old one only with ``force`` and only if it is a report."""
    if out.exists():
        if not force:
            raise ReportExistsError(f"{out}: exists; choose another --out or pass --force")
        if not (out / MARKER).is_file():
            raise ReportExistsError(f"{out}: exists and is not a quakerail validation report (no {MARKER}); "
                                    "refusing to delete it")
        shutil.rmtree(out)
    out.mkdir(parents=True)
    (out / MARKER).write_text("written by orchestrator validate\n")


def run_sections(out: Path, names: tuple[str, ...], quick: bool, records: Path | None,
                 workers: int | None = None, log=print, studies: Path | None = None) -> list[Section]:
    """Run the named sections into ``out/<name>``; ``studies`` keeps the Table 6 studies in a
    folder of their own (resumed there: finished runs are not redone)."""
    sections = []
    for name in names:
        if name in RECORD_SECTIONS and records is None:
            continue
        log(f"validate: {name} ...")
        start = _dt.datetime.now()
        try:
            module = importlib.import_module(f"orchestrator.validation.{name}")
            sub = out / name
            if name in RECORD_SECTIONS and studies is not None:
                sub = Path(studies) if name == "table6" else Path(studies) / name
            if name in RECORD_SECTIONS:
                section = module.run(sub, records=records, quick=quick, workers=workers)
            else:
                section = module.run(sub, quick=quick)
        except Exception as exc:  # reported as a failed section, with the error, never as physics
            section = Section(f"{name} (failed to run)", (Check(f"{type(exc).__name__}: {exc}", float("nan"), None, "",
                                                              "runs", False, "software"),),
                              "```\n" + traceback.format_exc()[-3000:] + "\n```")
        seconds = (_dt.datetime.now() - start).total_seconds()
        log(f"validate: {name}: {'passed' if section.passed else 'FAILED'} ({seconds:.0f} s)")
        sections.append(section)
    return sections


def write_report(out: Path, sections: list[Section], quick: bool, records: Path | None) -> Path:
    now = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    n_fail = sum(c.passed is False for s in sections for c in s.checks)
    n_pass = sum(c.passed is True for s in sections for c in s.checks)
    head = ["# quakerail validation report", "",
            f"Written {now} by `orchestrator validate{' --quick' if quick else ''}"
            f"{f' --records {records}' if records else ''}` at commit `{_commit()}`. "
            "Reference: Jin, Pei, Li, Liu & Qiang, J. Sound Vib. 383 (2016) 277-294 (\"the paper\").", "",
            f"**{n_pass} checks pass, {n_fail} fail** (rows marked info are comparisons without an acceptance "
            "tolerance).", "", "| section | result |", "|---|---|"]
    head += [f"| {s.title} | {'PASS' if s.passed else '**FAIL**'} |" for s in sections]
    body = "\n\n".join(section_markdown(s, out) for s in sections)
    report = out / "report.md"
    report.write_text("\n".join(head) + "\n\n" + body + "\n")
    return report


def validate(out: Path, records: Path | None = None, quick: bool = False, only: tuple[str, ...] = SECTIONS,
             force: bool = False, workers: int | None = None, log=print,
             studies: Path | None = None) -> tuple[Path, bool]:
    bad = [n for n in only if n not in SECTIONS]
    if bad:
        raise ValueError(f"unknown validation section(s) {', '.join(bad)}; known: {', '.join(SECTIONS)}")
    if records is not None and not Path(records).is_dir():
        raise FileNotFoundError(f"--records {records}: not a folder")
    claim_folder(out, force)
    sections = run_sections(out, tuple(only), quick, records, workers, log, studies)
    report = write_report(out, sections, quick, records)
    return report, all(s.passed for s in sections)
