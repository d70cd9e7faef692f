"""Incremental dynamic analysis on dask.distributed: derailment intensities over a record suite.

A study runs, for every record and case (L: lateral only, L+V: lateral and vertical), a
hunt-and-fill search on the lateral PGA (:mod:`orchestrator.search`) for the intensity at which
the car derails by the study's criterion. Every simulation is one task; its run directory (with
summary.json and fingerprint.json) is written as it finishes, so an interrupted study resumes
without redoing finished runs. A stored run is reused only if its summary is sound and its
fingerprint (scenario content, FMU GUIDs, record file hashes, step, stop time and the package
sources) matches the study's; otherwise it is recomputed, and the study says how many and why.
One study runs at a time in a study folder (a lock file holding pid and host). A run that fails
for a software reason (an exception, an FMU error other than a blow-up) is never counted as a
derailment: it stops its search, and the outputs name it as a failed run. Results per record
and case: DIG (PGA at derailment), DID (peak deck acceleration beneath the car at derailment)
and Ir = 1 - DIG(L+V)/DIG(L) (Jin et al. 2016, eq 24); per suite the statistics of the paper's
Table 6 and Figs. 18-23.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import socket
import time
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.config import ConfigError, check_record_file, check_table, load_config
from orchestrator.ground_motion import FORMATS, GroundMotion, from_files
from orchestrator.search import HuntFill
from orchestrator.suite import EMBEDDED_SUITE
from subsystems.common.params import read_toml

CASES = ("L", "L+V")
SUMMARY = "summary.json"
FINGERPRINT = "fingerprint.json"
FINGERPRINT_VERSION = 1
STUDY_LOCK = ".quakerail-study.lock"
#: the scheduler must answer within this time (s): connect and identify
SCHEDULER_TIMEOUT = 4.0
#: longest record name (bytes of UTF-8): it is a folder name
RECORD_NAME_MAX = 200


class StudyError(Exception):
    """The study cannot start: its folder is locked by another live study or unwritable, or the
    scheduler does not answer. The message names the path or address."""


class RunFailedError(ValueError):
    """A run gave no verdict: it failed for a software reason, not by the physics."""


class RunError(RuntimeError):
    """Raised by a task whose run failed with an exception (the message names it): dask retries
    the task, and the study then records a failed run, never a derailment."""
#: Readings of DID (the peak deck acceleration of the run at DIG, up to the derailment): the
#: summary key of each, with {axis} = lateral | vertical. 'beneath_car' is the default.
DID_READINGS = {
    "beneath_car": "pda_{axis}_before_derailment_g",                    # absolute, beneath the wheelsets
    "beneath_car_relative": "pda_{axis}_relative_before_derailment_g",  # relative to the ground
    "midspan": "pda_{axis}_midspan_before_derailment_g",                # absolute, monitor midspan
    "midspan_relative": "pda_{axis}_midspan_relative_before_derailment_g",
}


@dataclass(frozen=True)
class Record:
    name: str
    synthetic_index: int | None = None
    lateral: Path | None = None
    vertical: Path | None = None
    duration: float | None = None  # embedded records only: shorten (quick studies, tests)
    format: str = "auto"           # files: 'auto' (detected), 'at2' or 'two-column'

    def ground_motion(self) -> GroundMotion:
        if self.synthetic_index is not None:
            record = EMBEDDED_SUITE[self.synthetic_index]
            if self.duration is not None:
                record = dataclasses.replace(record, duration=self.duration)
            return record.ground_motion()
        gm = from_files(self.lateral, self.vertical, self.format)
        return dataclasses.replace(gm, name=self.name)


@dataclass(frozen=True)
class Study:
    path: Path
    scenario: Path
    cases: tuple[str, ...]
    criterion: str
    output: Path
    records: tuple[Record, ...]
    search: dict
    workers: int
    scheduler: str | None
    stop_time: float | None
    step: float | None
    did: str = "beneath_car"       # reading of DID, a key of DID_READINGS


def check_record_name(name: str, at: str) -> None:
    """A record name is its runs' folder name: a plain label, never a path. Refused: empty or
    blank, '.' and '..', a path separator or absolute path, control characters, leading or
    trailing blanks, and names over RECORD_NAME_MAX bytes."""
    why = None
    if not name.strip():
        why = "is empty"
    elif name in (".", ".."):
        why = "is a relative path component"
    elif "/" in name or "\\" in name:
        why = "contains a path separator (absolute or relative paths are not record names)"
    elif any(unicodedata.category(c).startswith("C") for c in name):
        why = "contains a control character"
    elif name != name.strip():
        why = "has leading or trailing blanks"
    elif len(name.encode("utf-8")) > RECORD_NAME_MAX:
        why = f"is longer than {RECORD_NAME_MAX} bytes"
    if why:
        raise ConfigError(f"{at}: {name!r} {why}; a record name is the folder of its runs and must be a plain "
                          "label, e.g. 'Northridge Beverly Hills-14145 Mulhol'")


def _k(types, default=None, **kw):
    from orchestrator.config import Key

    return Key(types, default, **kw)


def load_study(path: Path | str) -> Study:
    """Read and validate a study file; every record file must exist (checked before any run)."""
    path = Path(path)
    raw = read_toml(path, "study file", ConfigError)
    where = str(path)
    allowed = {"study", "search", "records", "execution"}
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown table(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")
    base = path.resolve().parent
    st = check_table(raw.get("study", {}), {
        "scenario": _k((str,), required=True, doc="base scenario file (units, step, criteria)"),
        "cases": _k((list,), ["L", "L+V"]),
        "criterion": _k((str,), "uplift", choices=("uplift", "lateral")),
        "output": _k((str,), "studies/default"),
        "stop_time": _k((float, int), None, positive=True, doc="cut every run at this time (s)"),
        "step": _k((float, int), None, positive=True, doc="override the scenario's step (s)"),
        "did": _k((str,), "beneath_car", choices=tuple(DID_READINGS), doc="reading of DID (README)"),
    }, f"{where} [study]")
    bad = [c for c in st["cases"] if c not in CASES]
    if bad or not st["cases"]:
        raise ConfigError(f"{where} [study].cases: {bad or 'empty'}; allowed: {', '.join(CASES)}")
    scenario = (base / st["scenario"]).resolve()
    if not scenario.is_file():
        raise ConfigError(f"{where} [study].scenario: file not found: {scenario}")
    se = check_table(raw.get("search", {}), {
        "start": _k((float, int), 0.05, positive=True), "step": _k((float, int), 0.05, positive=True),
        "growth": _k((float, int), 0.05, nonnegative=True), "tolerance": _k((float, int), 0.01, positive=True),
        "maximum": _k((float, int), 2.0, positive=True),
    }, f"{where} [search]")
    rec = check_table(raw.get("records", {}), {
        "suite": _k((str,), "embedded", choices=("embedded", "files")),
        "count": _k((int,), len(EMBEDDED_SUITE), positive=True),
        "pair": _k((list,), []),
        "duration": _k((float, int), None, positive=True, doc="embedded records: duration override (s)"),
    }, f"{where} [records]")
    records: list[Record] = []
    if rec["suite"] == "embedded":
        if rec["count"] > len(EMBEDDED_SUITE):
            raise ConfigError(f"{where} [records].count: at most {len(EMBEDDED_SUITE)} embedded records")
        records = [Record(EMBEDDED_SUITE[i].name, synthetic_index=i, duration=rec["duration"])
                   for i in range(rec["count"])]
    else:
        if not rec["pair"]:
            raise ConfigError(f"{where} [records]: suite = 'files' needs [[records.pair]] entries")
        for i, pair in enumerate(rec["pair"]):
            if not isinstance(pair, dict):
                raise ConfigError(f"{where} [[records.pair]] #{i + 1}: expected a table (name, lateral, vertical, "
                                  f"format), got {pair!r}")
            p = check_table(pair, {"name": _k((str,), required=True), "lateral": _k((str,), required=True),
                                   "vertical": _k((str,), None),
                                   "format": _k((str,), "auto", choices=FORMATS,
                                                doc="auto: AT2 or two-column text, detected from the content")},
                            f"{where} [[records.pair]] #{i + 1}")
            check_record_name(p["name"], f"{where} [[records.pair]] #{i + 1}.name")
            files = []
            for key in ("lateral", "vertical"):
                if p[key] is None:
                    files.append(None)
                    continue
                f = (base / p[key]).resolve()
                at = f"{where} [[records.pair]] #{i + 1} ({p['name']}).{key}"
                if not f.is_file():
                    raise ConfigError(f"{at}: file not found: {f}")
                check_record_file(f, p["format"], at)  # a bad record fails here, before any run
                files.append(f)
            records.append(Record(p["name"], lateral=files[0], vertical=files[1], format=p["format"]))
    names = [r.name for r in records]
    if len(set(names)) != len(names):
        raise ConfigError(f"{where} [records]: record names must be unique")
    folded: dict[str, str] = {}
    for name in names:  # folders: unique on a case-insensitive file system too
        other = folded.setdefault(unicodedata.normalize("NFC", name).casefold(), name)
        if other != name:
            raise ConfigError(f"{where} [records]: record names {other!r} and {name!r} differ only in case; "
                              "their run folders would collide on a case-insensitive file system")
    ex = check_table(raw.get("execution", {}), {"workers": _k((int,), 0, nonnegative=True),
                                                "scheduler": _k((str,), "")}, f"{where} [execution]")
    load_config(scenario)  # the base scenario must be valid too, before any run
    return Study(path, scenario, tuple(st["cases"]), st["criterion"], (base / st["output"]).resolve(),
                 tuple(records), se, ex["workers"] or (os.cpu_count() or 1), ex["scheduler"] or None,
                 st["stop_time"], st["step"], st["did"])


# -- fingerprints: what a stored run depends on ---------------------------------------------
def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def package_roots() -> list[Path]:
    """The source trees the runs execute: orchestrator (the master) and subsystems (the FMUs
    run the installed, editable package, so their GUIDs, which hash the units' sources only,
    do not cover it all)."""
    import orchestrator
    import subsystems

    return [Path(orchestrator.__file__).resolve().parent, Path(subsystems.__file__).resolve().parent]


def source_hash(roots: list[Path] | None = None) -> str:
    """SHA-256 over every .py and .toml file under ``roots`` (relative path and content)."""
    h = hashlib.sha256()
    for root in roots or package_roots():
        files = sorted(f for f in root.rglob("*") if f.suffix in (".py", ".toml") and f.is_file()
                       and "__pycache__" not in f.parts)
        for f in files:
            h.update(f"{root.name}/{f.relative_to(root).as_posix()}\0".encode())
            h.update(bytes.fromhex(_sha256(f)))
    return h.hexdigest()


#: component of a fingerprint -> what a difference in it means
CHANGES = {"version": "fingerprint format changed", "scenario": "scenario changed", "fmus": "FMUs changed",
           "code": "code changed", "step": "step changed", "stop_time": "stop time changed",
           "record": "record file changed", "criterion": "criterion changed (it ends DID)"}


@dataclass(frozen=True)
class StudyFingerprint:
    common: dict       # scenario, FMU GUIDs, code, step, stop time: shared by every run
    records: dict      # record name -> what its runs read of it

    def run(self, record: str) -> dict:
        return {**self.common, "record": self.records[record]}


def study_fingerprint(study: Study) -> StudyFingerprint:
    """Everything the study's runs depend on, computed once per study (on the client)."""
    from fmpy import read_model_description

    config = load_config(study.scenario)
    fmus = {}
    for role, unit in sorted(config.units.items()):
        try:
            fmus[role] = read_model_description(str(unit.fmu)).guid
        except Exception as exc:  # noqa: BLE001 - a bad FMU is a named input error
            raise StudyError(f"{unit.fmu}: cannot read the FMU's modelDescription ({exc})") from None
    common = {"version": FINGERPRINT_VERSION, "scenario": _sha256(study.scenario), "fmus": fmus,
              "code": source_hash(), "step": study.step if study.step is not None else config.step,
              "stop_time": study.stop_time, "criterion": study.criterion}
    records = {}
    for rec in study.records:
        if rec.synthetic_index is not None:  # the suite's definition is in the code
            records[rec.name] = {"embedded": rec.synthetic_index, "duration": rec.duration}
        else:
            try:
                records[rec.name] = {"format": rec.format, **{
                    key: None if f is None else _sha256(f) for key, f in (("lateral", rec.lateral),
                                                                         ("vertical", rec.vertical))}}
            except OSError as exc:
                raise StudyError(f"{exc.filename}: cannot read the record file ({exc.strerror})") from None
    return StudyFingerprint(common, records)


def changes(stored: dict, expected: dict) -> str:
    """Why a stored fingerprint differs from the expected one ('' if it does not)."""
    keys = [k for k in CHANGES if stored.get(k) != expected.get(k)]
    keys += sorted(k for k in set(stored) | set(expected) if k not in CHANGES and stored.get(k) != expected.get(k))
    return ", ".join(CHANGES.get(k, f"{k} changed") for k in keys)


#: what a stored summary must hold to be used: key -> accepted types
SUMMARY_KEYS = {"status": (str,), "message": (str,), "exceedances": (dict,), "max_uplift_m": (float, int),
                "max_lateral_displacement_m": (float, int), "pga_lateral_g": (float, int),
                "pga_vertical_g": (float, int), "pda_lateral_g": (float, int), "pda_vertical_g": (float, int)}


def read_json(path: Path) -> tuple[object, str | None]:
    """(content, None), or (None, why it cannot be read)."""
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror or exc})"
    except UnicodeDecodeError:
        return None, "is not UTF-8 text"
    if not text.strip():
        return None, "is empty"
    try:
        return json.loads(text), None
    except json.JSONDecodeError as exc:
        return None, f"is not valid JSON (truncated?): {exc}"


def summary_problem(summary: object) -> str | None:
    """Why a stored summary cannot be used (None: it can)."""
    if not isinstance(summary, dict):
        return f"holds {type(summary).__name__}, not a run summary"
    missing = [k for k in SUMMARY_KEYS if k not in summary]
    if missing:
        return f"lacks {', '.join(missing)}" if len(missing) < len(SUMMARY_KEYS) else "holds no run summary"
    bad = [k for k, types in SUMMARY_KEYS.items() if not isinstance(summary[k], types) or isinstance(summary[k], bool)]
    if bad:
        return f"has a wrong type for {', '.join(bad)}"
    if summary["status"] not in ("completed", "diverged", "interrupted"):
        return f"has status {summary['status']!r}"
    return None


@dataclass(frozen=True)
class StoredRun:
    state: str                   # 'missing' | 'corrupt' | 'stale' | 'ok'
    summary: dict | None = None
    why: str = ""


def stored_run(directory: Path, fingerprint: dict | None) -> StoredRun:
    """What a run folder holds: no result, a corrupt one, one computed from other inputs, or a
    result to reuse (``fingerprint`` None: any sound summary is reused)."""
    summary_file = directory / SUMMARY
    if not summary_file.exists():
        return StoredRun("missing")
    summary, why = read_json(summary_file)
    why = why or summary_problem(summary)
    if why:
        return StoredRun("corrupt", why=f"{SUMMARY} {why}")
    if summary["status"] == "interrupted":  # stopped by the user: not a result, simply rerun
        return StoredRun("missing")
    if fingerprint is not None:
        stored, why = read_json(directory / FINGERPRINT)
        if why and not (directory / FINGERPRINT).exists():
            return StoredRun("stale", summary, "no fingerprint (an older version's run, or interrupted before it "
                                               "was stored)")
        if why or not isinstance(stored, dict):
            return StoredRun("stale", summary, f"{FINGERPRINT} unreadable")
        why = changes(stored, fingerprint)
        if why:
            return StoredRun("stale", summary, why)
    return StoredRun("ok", summary)


def _write_json(path: Path, data) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)


# -- one run (executed on a worker) ---------------------------------------------------------
@dataclass(frozen=True)
class RunTask:
    scenario: Path
    record: Record
    case: str
    pga_g: float
    directory: Path
    stop_time: float | None
    step: float | None
    did: str = "beneath_car"       # reading of DID, a key of DID_READINGS
    fingerprint: dict | None = None  # of this run; stored beside its summary (None: not checked)
    criterion: str = "uplift"        # the study's criterion: the runs' verdict (and DID's end)


def intensity_label(pga: float) -> str:
    """The folder label of an intensity, exact: 4 decimals when they hold it exactly (as the
    default searches' intensities), else the shortest form that reads back as the same float,
    so that distinct intensities never share a folder, whatever the tolerance."""
    return f"{pga:.4f}" if round(pga, 4) == pga else repr(float(pga))


def run_directory(study: Study, record: str, case: str, pga: float) -> Path:
    runs = study.output / "runs"
    path = runs / record / case.replace("+", "") / f"pga_{intensity_label(pga)}"
    if runs.resolve() not in path.resolve().parents:  # names are checked at load; never leave the study
        raise StudyError(f"{path}: the run folder of record {record!r} would lie outside {runs}")
    return path


KEEP = ("status", "message", "derailed", "exceedances", "max_uplift_m", "max_lateral_displacement_m",
        "max_derailment_coefficient", "max_unloading_rate", "pga_lateral_g", "pga_vertical_g", "pda_lateral_g",
        "pda_vertical_g", "pda_lateral_before_derailment_g", "pda_vertical_before_derailment_g",
        *(key.format(axis=axis) for key in list(DID_READINGS.values())[1:] for axis in ("lateral", "vertical")),
        "max_wheel_load_N")
#: files of a run folder (orchestrator.run, reports): a folder holding only these is a run's
RUN_FILES = (SUMMARY, FINGERPRINT, "timeseries.csv")


def _adopt(directory: Path) -> None:
    """A run folder of this study written before run folders carried the run marker: mark it,
    so that the run can replace it (a folder holding anything else stays refused)."""
    from orchestrator.run import RUN_MARKER

    if not directory.is_dir() or (directory / RUN_MARKER).exists():
        return
    if all(f.is_file() and (f.name in RUN_FILES or f.suffix == ".png") for f in directory.iterdir()):
        (directory / RUN_MARKER).write_text(json.dumps({"written_by": "quakerail orchestrator", "status": "complete",
                                                        "adopted_by": "ida"}) + "\n")


def failed(message: str) -> dict:
    """The summary of a run that gave no verdict (a software failure)."""
    return {"status": "failed", "message": message}


def simulate(task: RunTask) -> dict:
    """One IDA run: the base scenario under the record scaled to ``pga_g``, in its own directory.

    A stored run is reused if sound and of the same fingerprint. A run that fails with an
    exception raises RunError naming it (nothing stored: a rerun retries it)."""
    from orchestrator.run import run_config

    stored = stored_run(task.directory, task.fingerprint)
    if stored.state == "ok":  # finished before (a resumed study)
        return {k: v for k, v in stored.summary.items() if k in KEEP}
    try:
        _adopt(task.directory)
        config = load_config(task.scenario)
        # the study's criterion decides the verdict, so that "up to the derailment" (DID) stops
        # where the study's derailment is, not at another criterion of the scenario
        config = dataclasses.replace(config, criteria=dataclasses.replace(config.criteria, verdict=(task.criterion,)))
        if task.step is not None:
            config = dataclasses.replace(config, step=task.step)
        gm = task.record.ground_motion().scaled_to(task.pga_g)
        if task.case == "L":
            gm = gm.lateral_only()
        summary, _ = run_config(config, out_dir=task.directory, stop_time=task.stop_time, force=True,
                                progress=False, plots=False, ground=gm)
    except Exception as exc:  # noqa: BLE001 - reported as a failed run, never as physics
        raise RunError(f"{type(exc).__name__}: {exc}") from None
    if task.fingerprint is not None:
        try:
            _write_json(task.directory / FINGERPRINT, task.fingerprint)
        except OSError:
            pass  # the result stands; without its fingerprint a resumed study recomputes it
    return {k: v for k, v in summary.items() if k in KEEP}


# -- the study ------------------------------------------------------------------------------
@dataclass
class StudyResult:
    study: Study
    searches: dict[tuple[str, str], HuntFill]
    runs: dict[tuple[str, str, float], dict] = field(default_factory=dict)
    submitted: int = 0
    recomputed: dict[str, int] = field(default_factory=dict)       # why -> runs recomputed
    corrupt: list[tuple[Path, str]] = field(default_factory=list)  # (run folder, why), recomputed

    @property
    def failed(self) -> list[tuple[str, str, float, str]]:
        """(record, case, intensity, why) of every search stopped by a failed run."""
        return [(k[0], k[1], s.failure[0], s.failure[1]) for k, s in self.searches.items() if s.failure]


#: messages of a 'diverged' run that mean the physics blew up: the master's bound and finiteness
#: check ("diverged at step ..."), or an FMU's own check of its outputs ("non-finite ...")
BLOW_UP = ("diverged at step", "non-finite")


def outcome(summary: dict, criterion: str) -> str:
    """'derailed', 'safe' or 'failed' (no verdict: a software failure, never a derailment).

    The master (orchestrator.master) gives 'completed' or 'diverged'; it labels 'diverged' both a
    blow-up of the physics (the car left the track by metres, or values went non-finite) and any
    FMU error while stepping. A completed run derails when its criterion was exceeded. A
    diverged run derails if the criterion was exceeded before it stopped, or if it blew up; one
    stopped by another FMU error, before any exceedance, failed. A task that raised ('failed')
    failed."""
    status = summary.get("status")
    exceeded = (summary.get("exceedances") or {}).get(criterion) is not None
    if status == "completed":
        return "derailed" if exceeded else "safe"
    if status == "diverged":
        message = str(summary.get("message", ""))
        if exceeded or message.startswith(BLOW_UP[0]) or BLOW_UP[1] in message:
            return "derailed"
    return "failed"


def derailed(summary: dict, criterion: str) -> bool:
    """Whether a run derailed by ``criterion`` (see :func:`outcome`); a run that failed for a
    software reason raises RunFailedError: it is no verdict, and never a derailment."""
    verdict = outcome(summary, criterion)
    if verdict == "failed":
        raise RunFailedError(f"run failed ({summary.get('status')}): {summary.get('message', '')}")
    return verdict == "derailed"


class StudyLock:
    """The claim of one study on its folder: a lock file holding pid and host, created
    exclusively. A lock of a dead process on this host (gone, or a zombie) is taken over."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / STUDY_LOCK
        self.created_folder: Path | None = None  # the topmost folder this lock created
        self.held = False

    def acquire(self) -> None:
        if self.folder.exists() and not self.folder.is_dir():
            raise StudyError(f"{self.folder}: the study output exists and is not a folder")
        try:
            if not self.folder.exists():
                top = self.folder
                while not top.parent.exists():
                    top = top.parent
                self.folder.mkdir(parents=True)
                self.created_folder = top
            for _ in range(3):
                try:
                    fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
                except FileExistsError:
                    self._take_over_if_stale()
                    continue
                with os.fdopen(fd, "w") as fh:
                    json.dump({"pid": os.getpid(), "host": socket.gethostname(), "since": time.time()}, fh)
                self.held = True
                return
        except StudyError:
            self.release()
            raise
        except OSError as exc:
            self.release()
            raise StudyError(f"{exc.filename or self.folder}: cannot write the study folder "
                             f"({exc.strerror or exc})") from None
        self.release()
        raise StudyError(f"{self.path}: could not take the study lock")

    def _holder(self) -> tuple[int | None, str | None, bool]:
        """(pid, host, readable) of the lock's holder."""
        try:
            holder = json.loads(self.path.read_text())
            return int(holder["pid"]), holder.get("host"), True
        except FileNotFoundError:
            return None, None, True
        except (OSError, ValueError, KeyError, TypeError):
            return None, None, False

    def _take_over_if_stale(self) -> None:
        import fcntl

        from orchestrator.run import _pid_alive

        # one taker at a time (a lock on the folder, released by the kernel if we die), so that
        # two studies taking over the same stale lock cannot both succeed
        fd = os.open(self.folder, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            pid, host, readable = self._holder()
            if pid is None and readable:
                return  # gone meanwhile: try again
            if not readable:  # a taker killed between creating and writing it, or garbage
                try:
                    age = time.time() - self.path.stat().st_mtime
                except FileNotFoundError:
                    return
                if age < 10.0:
                    raise StudyError(f"{self.path}: study lock being written by another study; try again")
                self.path.unlink(missing_ok=True)
                return
            if host == socket.gethostname() and not _pid_alive(pid):
                self.path.unlink(missing_ok=True)  # stale: its study died; ours to take
                return
            where = "this host" if host == socket.gethostname() else f"host {host}"
            raise StudyError(f"{self.path}: the study is running already (pid {pid} on {where}); wait for it, "
                             "or remove the lock if that process is gone")
        finally:
            os.close(fd)

    def release(self) -> None:
        if self.held:
            self.path.unlink(missing_ok=True)
            self.held = False
        if self.created_folder is not None:  # refused before any work: leave no folder behind
            folder = self.folder
            try:
                while True:
                    folder.rmdir()
                    if folder == self.created_folder:
                        break
                    folder = folder.parent
            except OSError:
                pass
            self.created_folder = None

    def keep_folder(self) -> None:
        self.created_folder = None


def run_study(study: Study, client=None, progress: bool = True, on_result=None) -> StudyResult:
    """Drive every search to its end, one dask task per run, resuming finished runs.

    ``client``: a dask.distributed Client (default: a LocalCluster on loopback, or the study's
    scheduler address). ``on_result(result)`` is called after each finished run (monitoring).
    Raises StudyError before any run if the study folder is locked by a live study or
    unwritable, or the scheduler does not answer."""
    from dask.distributed import as_completed

    if client is None:
        check_cluster_settings(study)
    lock = StudyLock(study.output)
    lock.acquire()
    try:
        fingerprint = study_fingerprint(study)
        own_client = client is None
        own_cluster = None
        if own_client:
            client, own_cluster = make_client(study)
        lock.keep_folder()
        try:
            result = _drive(study, client, fingerprint, progress, on_result, as_completed)
        finally:
            if own_client:
                client.close()
            if own_cluster is not None:
                own_cluster.close()
        write_study_results(result)
    finally:
        lock.release()
    return result


def _drive(study: Study, client, fingerprint: StudyFingerprint, progress: bool, on_result, as_completed):
    result = StudyResult(study, {(r.name, c): HuntFill(**study.search) for r in study.records for c in study.cases})
    records = {r.name: r for r in study.records}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(desc="IDA runs", unit="run", total=len(result.searches) * 8)
    pending = {}

    def launch(key):
        search = result.searches[key]
        while (im := search.next_intensity()) is not None:
            directory = run_directory(study, key[0], key[1], im)
            expected = fingerprint.run(key[0])
            stored = stored_run(directory, expected)
            if stored.state == "ok":  # resume: no task for a finished run
                finish(key, im, {k: v for k, v in stored.summary.items() if k in KEEP})
                continue
            if stored.state == "corrupt":
                result.corrupt.append((directory, stored.why))
            elif stored.state == "stale":
                result.recomputed[stored.why] = result.recomputed.get(stored.why, 0) + 1
            task = RunTask(study.scenario, records[key[0]], key[1], im, directory, study.stop_time, study.step,
                           study.did, expected, study.criterion)
            future = client.submit(simulate, task, key=f"ida-{key[0]}-{key[1]}-{intensity_label(im)}", retries=3,
                                   pure=False)
            pending[future] = (key, im)
            result.submitted += 1
            return future
        return None

    def finish(key, im, summary):
        result.runs[(key[0], key[1], im)] = summary
        verdict = outcome(summary, study.criterion)
        if verdict == "failed":
            result.searches[key].fail(im, str(summary.get("message") or summary.get("status")))
        else:
            result.searches[key].report(im, verdict == "derailed")
        if bar is not None:
            bar.update(1)

    try:
        first = [f for f in (launch(k) for k in result.searches) if f is not None]
        queue = as_completed(first)
        for future in queue:
            key, im = pending.pop(future)
            try:
                summary = future.result()
            except RunError as exc:  # the run raised (after the retries)
                summary = failed(str(exc))
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the worker died running it
                summary = failed(f"the task failed on the cluster: {type(exc).__name__}: {exc}")
            finish(key, im, summary)
            if on_result is not None:
                on_result(result)
            nxt = launch(key)
            if nxt is not None:
                queue.add(nxt)
    finally:
        if bar is not None:
            bar.close()
    return result


def check_cluster_settings(study: Study) -> None:
    """Workers and scheduler, checked before any work: a bad address or a scheduler that does not
    answer within SCHEDULER_TIMEOUT is a StudyError naming it."""
    if study.scheduler:
        probe_scheduler(study.scheduler)
    elif study.workers < 1:
        raise StudyError(f"workers: must be at least 1, got {study.workers}")


def probe_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT) -> None:
    """Connect to a dask scheduler and ask its identity, within ``timeout`` s, or StudyError."""
    import asyncio
    import concurrent.futures

    from distributed.comm.addressing import parse_address, parse_host_port

    where = f"scheduler {address!r}"
    try:
        scheme, loc = parse_address(address, strict=True)
        host, port = parse_host_port(loc)
    except (ValueError, TypeError) as exc:
        raise StudyError(f"{where}: not an address of the form tcp://host:port ({exc})") from None
    if scheme != "tcp":
        raise StudyError(f"{where}: scheme '{scheme}' is not supported; give tcp://host:port")
    if not host or not 0 < port < 65536:
        raise StudyError(f"{where}: not an address of the form tcp://host:port")

    try:  # a refused port or an unknown host fails at once, with its own reason
        socket.create_connection((host, port), timeout=timeout).close()
    except socket.gaierror as exc:
        raise StudyError(f"{where}: cannot reach a dask scheduler: host {host!r} not found ({exc.strerror})") from None
    except TimeoutError:
        raise StudyError(f"{where}: cannot reach a dask scheduler: no connection within {timeout:g} s") from None
    except OSError as exc:
        raise StudyError(f"{where}: cannot reach a dask scheduler: {exc.strerror or exc}") from None

    async def identify():
        from distributed.comm import connect
        from distributed.core import send_recv

        async def go():
            comm = await connect(address, timeout=timeout)
            try:
                return await send_recv(comm, op="identity")
            finally:
                comm.abort()

        return await asyncio.wait_for(go(), timeout)

    pool = concurrent.futures.ThreadPoolExecutor(1)  # its own event loop, whatever the caller runs
    try:
        answer = pool.submit(asyncio.run, identify()).result(timeout + 2.0)
    except (concurrent.futures.TimeoutError, TimeoutError, asyncio.TimeoutError):
        raise StudyError(f"{where}: no answer from a dask scheduler within {timeout:g} s (not a dask scheduler, "
                         "or unreachable)") from None
    except Exception as exc:  # noqa: BLE001 - refused, reset, name not found ...
        text = str(exc).strip() or type(exc).__name__
        raise StudyError(f"{where}: cannot reach a dask scheduler: {text}") from None
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    if not isinstance(answer, dict) or answer.get("type") != "Scheduler":
        kind = answer.get("type") if isinstance(answer, dict) else type(answer).__name__
        raise StudyError(f"{where}: answers, but is not a dask scheduler ({kind})")


def make_client(study: Study):
    from dask.distributed import Client, LocalCluster

    if study.scheduler:
        try:
            return Client(study.scheduler), None
        except (OSError, ValueError) as exc:
            raise StudyError(f"scheduler {study.scheduler!r}: cannot connect: {exc}") from None
    cluster = LocalCluster(n_workers=study.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None)
    return Client(cluster), cluster


# -- results --------------------------------------------------------------------------------
def table(result: StudyResult) -> list[dict]:
    """One row per record: DIG and DID per case, Ir, and the V/L ratios at the L+V derailment."""
    rows = []
    for rec in result.study.records:
        row = {"record": rec.name}
        for case in result.study.cases:
            search = result.searches[(rec.name, case)]
            dig = search.result
            run = result.runs.get((rec.name, case, dig)) if dig is not None else None
            tag = case.replace("+", "")
            row[f"DIG_{tag}_g"] = dig
            if search.failure is not None:  # no DIG: the search stopped on a run without verdict
                row[f"failed_{tag}"] = failure_text(*search.failure)
            # DID: the peak deck acceleration beneath the car up to the derailment (the impacts of a
            # car already off its rails would otherwise count), in the run at DIG
            did = result.study.did
            row[f"DID_{tag}_g"] = None if run is None else _pda(run, "lateral", did)
            if case == "L+V" and run is not None:
                lat = _pda(run, "lateral", did)
                row["PDA_V_over_L"] = _pda(run, "vertical", did) / lat if lat else None
                row["PGA_V_over_L"] = run["pga_vertical_g"] / run["pga_lateral_g"] if run["pga_lateral_g"] else None
        dl, dlv = row.get("DIG_L_g"), row.get("DIG_LV_g")
        row["Ir"] = None if not dl or dlv is None else 1.0 - dlv / dl
        rows.append(row)
    return rows


def failure_text(pga: float, why: str) -> str:
    """One line: the run that stopped a search and why (for a table cell)."""
    first = (why.strip().splitlines() or [""])[0].replace("|", "/")
    return f"run at {pga:.6g} g failed (software, not a derailment): {first[:300]}"


def _pda(run: dict, axis: str, did: str = "beneath_car") -> float | None:
    """Peak deck acceleration up to derailment (g) in the study's reading of DID; for the default
    reading, the whole run's peak in summaries older than the 'before derailment' keys."""
    key = DID_READINGS[did].format(axis=axis)
    if did == "beneath_car":
        return run.get(key, run[f"pda_{axis}_g"])
    return run.get(key)


def statistics(rows: list[dict]) -> dict:
    from scipy import stats

    out = {}
    for key in ("DIG_L_g", "DIG_LV_g", "DID_L_g", "DID_LV_g"):
        vals = np.array([r[key] for r in rows if r.get(key) is not None], dtype=float)
        out[key] = {"mean": float(vals.mean()) if vals.size else None,
                    "std": float(vals.std(ddof=1)) if vals.size > 1 else None, "n": int(vals.size)}
    ir = np.array([r["Ir"] for r in rows if r.get("Ir") is not None], dtype=float)
    if ir.size >= 2:
        mu, sigma = stats.norm.fit(ir)
        out["Ir"] = {"mean": float(ir.mean()), "std": float(ir.std(ddof=1)), "n": int(ir.size),
                     "fit": "normal", "fit_mean": float(mu), "fit_std": float(sigma),
                     "p95": float(stats.norm.ppf(0.95, mu, sigma)), "empirical_p95": float(np.quantile(ir, 0.95))}
        for ratio in ("PDA_V_over_L", "PGA_V_over_L"):
            pairs = [(r["Ir"], r[ratio]) for r in rows if r.get("Ir") is not None and r.get(ratio) is not None]
            if len(pairs) >= 3 and np.std([p[1] for p in pairs]) > 0:
                out[f"corr_Ir_{ratio}"] = float(np.corrcoef(np.array(pairs).T)[0, 1])
    return out


def write_study_results(result: StudyResult) -> None:
    import csv

    out = result.study.output
    out.mkdir(parents=True, exist_ok=True)
    rows = table(result)
    columns = list(dict.fromkeys(k for r in rows for k in r))
    with (out / "table6.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    stats_ = statistics(rows)
    (out / "statistics.json").write_text(json.dumps(stats_, indent=2) + "\n")
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        lines.append("| " + " | ".join("" if r.get(c) is None else (f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]))
                                      for c in columns) + " |")
    for key in ("DIG_L_g", "DIG_LV_g", "DID_L_g", "DID_LV_g"):
        s = stats_.get(key, {})
        if s.get("mean") is not None:
            lines.append(f"\n{key}: mean {s['mean']:.3f} g, std {s['std'] if s['std'] is not None else float('nan'):.3f} g "
                         f"(n = {s['n']})")
    if "Ir" in stats_:
        lines.append(f"\nIr: mean {stats_['Ir']['mean']:.3f}, std {stats_['Ir']['std']:.3f}, "
                     f"95 % value (normal fit) {stats_['Ir']['p95']:.3f}")
    if result.failed:
        lines.append(f"\n{len(result.failed)} search(es) stopped on a run that failed for a software reason "
                     "(no DIG; not counted as a derailment; a rerun retries them):")
        lines += [f"- {rec} {case}: {failure_text(pga, why)}" for rec, case, pga, why in result.failed]
    (out / "table6.md").write_text("\n".join(lines) + "\n")
    runs = [{"record": k[0], "case": k[1], "pga_g": k[2], "outcome": outcome(v, result.study.criterion), **v}
            for k, v in sorted(result.runs.items())]
    (out / "runs.json").write_text(json.dumps(runs, indent=2) + "\n")
    plot_study(result, rows, stats_)


def plot_study(result: StudyResult, rows: list[dict], stats_: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy import stats

    out = result.study.output
    limit = {"uplift": 0.028, "lateral": 0.094}[result.study.criterion]
    measure = {"uplift": "max_uplift_m", "lateral": "max_lateral_displacement_m"}[result.study.criterion]
    for x_key, fname, xlabel in (("pga_lateral_g", "uplift_vs_pga.png", "lateral PGA (g)"),
                                 ("pda_lateral_before_derailment_g", "uplift_vs_pda.png",
                                  "lateral PDA beneath the car, up to derailment (g)")):
        fig, axes = plt.subplots(1, len(result.study.cases), figsize=(5 * len(result.study.cases), 4), squeeze=False)
        for ax, case in zip(axes[0], result.study.cases):
            for rec in result.study.records:
                pts = sorted((v.get(x_key, v["pda_lateral_g"]), v[measure] * 1e3) for k, v in result.runs.items()
                             if k[0] == rec.name and k[1] == case and v.get("status") != "failed")
                if pts:
                    ax.plot(*zip(*pts), "o-", ms=3, lw=0.8, label=rec.name)
            ax.axhline(limit * 1e3, color="r", ls="--", label="derailment limit")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(f"max {result.study.criterion} (mm)")
            ax.set_title(f"case {case}")
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=6, ncol=2)
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)
    pairs = [(r["PDA_V_over_L"], r["Ir"]) for r in rows if r.get("Ir") is not None and r.get("PDA_V_over_L") is not None]
    fig, ax = plt.subplots(figsize=(5, 4))
    if pairs:
        ax.plot(*zip(*pairs), "o")
    ax.set_xlabel("vertical / lateral PDA at derailment (L+V)")
    ax.set_ylabel("Ir = 1 - DIG(L+V)/DIG(L)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "ir_vs_pda_ratio.png", dpi=110)
    plt.close(fig)
    ir = np.sort([r["Ir"] for r in rows if r.get("Ir") is not None])
    fig, ax = plt.subplots(figsize=(5, 4))
    if ir.size:
        ax.step(ir, np.arange(1, ir.size + 1) / ir.size, where="post", label="empirical")
        if "Ir" in stats_:
            x = np.linspace(ir.min() - 0.1, ir.max() + 0.1, 200)
            ax.plot(x, stats.norm.cdf(x, stats_["Ir"]["fit_mean"], stats_["Ir"]["fit_std"]), label="normal fit")
            ax.axvline(stats_["Ir"]["p95"], color="r", ls="--", label=f"95 %: {stats_['Ir']['p95']:.3f}")
    else:
        ax.text(0.5, 0.5, "no record with both DIG(L) and DIG(L+V)", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("Ir")
    ax.set_ylabel("cumulative probability")
    if ir.size:
        ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "ir_cdf.png", dpi=110)
    plt.close(fig)
