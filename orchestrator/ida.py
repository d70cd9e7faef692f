"""Incremental dynamic analysis on dask.distributed: derailment intensities over a record suite.

A study runs, for every record and case (L: lateral only, L+V: lateral and vertical), a
hunt-and-fill search on the lateral PGA (:mod:`orchestrator.search`) for the intensity at which
the car derails by the study's criterion. Every simulation is one task; its run directory (with
summary.json) is written as it finishes, so an interrupted study resumes without redoing
finished runs. Results per record and case: DIG (PGA at derailment), DID (peak deck
acceleration beneath the car at derailment) and Ir = 1 - DIG(L+V)/DIG(L) (Jin et al. 2016,
eq 24); per suite the statistics of the paper's Table 6 and Figs. 18-23.
"""
from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.config import ConfigError, _check, check_record_file, load_config
from orchestrator.ground_motion import FORMATS, GroundMotion, from_files
from orchestrator.search import HuntFill
from orchestrator.suite import EMBEDDED_SUITE
from subsystems.common.params import read_toml

CASES = ("L", "L+V")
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
    st = _check(raw.get("study", {}), {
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
    se = _check(raw.get("search", {}), {
        "start": _k((float, int), 0.05, positive=True), "step": _k((float, int), 0.05, positive=True),
        "growth": _k((float, int), 0.05, nonnegative=True), "tolerance": _k((float, int), 0.01, positive=True),
        "maximum": _k((float, int), 2.0, positive=True),
    }, f"{where} [search]")
    rec = _check(raw.get("records", {}), {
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
            p = _check(pair, {"name": _k((str,), required=True), "lateral": _k((str,), required=True),
                              "vertical": _k((str,), None),
                              "format": _k((str,), "auto", choices=FORMATS,
                                           doc="auto: AT2 or two-column text, detected from the content")},
                       f"{where} [[records.pair]] #{i + 1}")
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
    ex = _check(raw.get("execution", {}), {"workers": _k((int,), 0, nonnegative=True),
                                           "scheduler": _k((str,), "")}, f"{where} [execution]")
    load_config(scenario)  # the base scenario must be valid too, before any run
    return Study(path, scenario, tuple(st["cases"]), st["criterion"], (base / st["output"]).resolve(),
                 tuple(records), se, ex["workers"] or (os.cpu_count() or 1), ex["scheduler"] or None,
                 st["stop_time"], st["step"], st["did"])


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


def run_directory(study: Study, record: str, case: str, pga: float) -> Path:
    return study.output / "runs" / record / case.replace("+", "") / f"pga_{pga:.4f}"


KEEP = ("status", "message", "derailed", "exceedances", "max_uplift_m", "max_lateral_displacement_m",
        "max_derailment_coefficient", "max_unloading_rate", "pga_lateral_g", "pga_vertical_g", "pda_lateral_g",
        "pda_vertical_g", "pda_lateral_before_derailment_g", "pda_vertical_before_derailment_g",
        *(key.format(axis=axis) for key in list(DID_READINGS.values())[1:] for axis in ("lateral", "vertical")),
        "max_wheel_load_N")


def simulate(task: RunTask) -> dict:
    """One IDA run: the base scenario under the record scaled to ``pga_g``, in its own directory."""
    from orchestrator.run import run_config

    summary_file = task.directory / "summary.json"
    if summary_file.is_file():  # finished before (a resumed study)
        return {k: v for k, v in json.loads(summary_file.read_text()).items() if k in KEEP}
    config = load_config(task.scenario)
    if task.step is not None:
        config = dataclasses.replace(config, step=task.step)
    gm = task.record.ground_motion().scaled_to(task.pga_g)
    if task.case == "L":
        gm = gm.lateral_only()
    summary, _ = run_config(config, out_dir=task.directory, stop_time=task.stop_time, force=True, progress=False,
                            plots=False, ground=gm)
    return {k: v for k, v in summary.items() if k in KEEP}


# -- the study ------------------------------------------------------------------------------
@dataclass
class StudyResult:
    study: Study
    searches: dict[tuple[str, str], HuntFill]
    runs: dict[tuple[str, str, float], dict] = field(default_factory=dict)
    submitted: int = 0


def derailed(summary: dict, criterion: str) -> bool:
    """A run derails when its criterion was exceeded; a run that diverged (the car left the track
    by metres, or an FMU failed on the violence of the motion) counts as derailed too."""
    if summary["status"] != "completed":
        return True
    return summary["exceedances"].get(criterion) is not None


def run_study(study: Study, client=None, progress: bool = True, on_result=None) -> StudyResult:
    """Drive every search to its end, one dask task per run, resuming finished runs.

    ``client``: a dask.distributed Client (default: a LocalCluster on loopback, or the study's
    scheduler address). ``on_result(result)`` is called after each finished run (monitoring)."""
    from dask.distributed import as_completed

    own_client = client is None
    own_cluster = None
    if own_client:
        client, own_cluster = make_client(study)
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
            if (directory / "summary.json").is_file():  # resume: no task for a finished run
                summary = json.loads((directory / "summary.json").read_text())
                finish(key, im, {k: v for k, v in summary.items() if k in KEEP})
                continue
            task = RunTask(study.scenario, records[key[0]], key[1], im, directory, study.stop_time, study.step)
            future = client.submit(simulate, task, key=f"ida-{key[0]}-{key[1]}-{im:.4f}", retries=3, pure=False)
            pending[future] = (key, im)
            result.submitted += 1
            return future
        return None

    def finish(key, im, summary):
        result.runs[(key[0], key[1], im)] = summary
        result.searches[key].report(im, derailed(summary, study.criterion))
        if bar is not None:
            bar.update(1)

    try:
        first = [f for f in (launch(k) for k in result.searches) if f is not None]
        queue = as_completed(first)
        for future in queue:
            key, im = pending.pop(future)
            finish(key, im, future.result())
            if on_result is not None:
                on_result(result)
            nxt = launch(key)
            if nxt is not None:
                queue.add(nxt)
    finally:
        if bar is not None:
            bar.close()
        if own_client:
            client.close()
        if own_cluster is not None:
            own_cluster.close()
    write_study_results(result)
    return result


def make_client(study: Study):
    from dask.distributed import Client, LocalCluster

    if study.scheduler:
        return Client(study.scheduler), None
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
            dig = result.searches[(rec.name, case)].result
            run = result.runs.get((rec.name, case, dig)) if dig is not None else None
            tag = case.replace("+", "")
            row[f"DIG_{tag}_g"] = dig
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
    (out / "table6.md").write_text("\n".join(lines) + "\n")
    runs = [{"record": k[0], "case": k[1], "pga_g": k[2], **v} for k, v in sorted(result.runs.items())]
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
                             if k[0] == rec.name and k[1] == case)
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
    ax.set_xlabel("Ir")
    ax.set_ylabel("cumulative probability")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "ir_cdf.png", dpi=110)
    plt.close(fig)
