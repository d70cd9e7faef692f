"""Convergence in the time step (issue 9, item 6): does the answer stop changing when h is halved?

Two runs of the default car, each at h, h/2 and h/4 (h = the scenario's step, 1e-4 s, the
paper's): one Table 5 sine case on plain track, and the default scenario's earthquake record at a
fixed intensity a little below its derailment intensity. For each, the peak uplift, the peak
lateral wheel-rail displacement and the peak wheel load (the largest Fz of any wheel at any
step, impacts included) are compared between successive steps; the acceptance is a change below
2 % from h to h/2. Then the derailment intensity (DIG, hunt and fill to the search tolerance) of
that record is searched at h and at h/2: it may move by at most one tolerance.

Run: ``python -m orchestrator.validation.convergence [--out DIR] [--quick]``.
"""
from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

from orchestrator.config import CosimConfig, load_config
from orchestrator.ground_motion import from_config as build_ground_motion
from orchestrator.search import HuntFill
from orchestrator.validation import Check, Section, bound_check

REPO = Path(__file__).resolve().parents[2]
DEFAULT_SCENARIO = REPO / "cosim.toml"
TOLERANCE = 0.02          # the acceptance: < 2 % change from h to h/2
SEARCH = dict(start=0.05, step=0.05, growth=0.05, tolerance=0.01, maximum=2.0)  # as ida.toml
BELOW_DIG = 0.9           # the fixed intensity of the earthquake run: 0.9 x DIG at h
SINE_CASE = 2             # Table 5 case 2 (105 mm, 0.8 Hz): the wheels lift and land
QUANTITIES = (("max_uplift_m", "peak uplift", 1e3, "mm"),
              ("max_lateral_displacement_m", "peak lateral wheel-rail displacement", 1e3, "mm"),
              ("max_wheel_load_N", "peak wheel load", 1e-3, "kN"))


def _unit_fmu(config: CosimConfig, role: str, fmu: Path) -> CosimConfig:
    units = dict(config.units)
    units[role] = dataclasses.replace(units[role], fmu=fmu)
    return dataclasses.replace(config, units=units)


def run_once(config: CosimConfig, step: float, ground, workdir: Path, label: str) -> dict:
    """One run at ``step`` into ``workdir/label`` (no plots); its summary."""
    from orchestrator.run import run_config

    cfg = dataclasses.replace(config, step=step)
    summary, _ = run_config(cfg, out_dir=workdir / label, force=True, progress=False, plots=False, ground=ground)
    return summary


def derails(summary: dict, criterion: str = "uplift") -> bool:
    from orchestrator.ida import derailed

    return derailed(summary, criterion)


def step_sequence(config: CosimConfig, ground, workdir: Path, label: str, levels: int = 3) -> list[tuple[float, dict]]:
    """Summaries at h, h/2, ... (``levels`` steps)."""
    out = []
    for k in range(levels):
        h = config.step / 2 ** k
        out.append((h, run_once(config, h, ground, workdir, f"{label}_h{k}")))
    return out


def converged_step(seq: list[tuple[float, dict]], key: str) -> float | None:
    """The largest h whose value changes by less than TOLERANCE at h/2 (None: never within the sequence)."""
    for (h, a), (_, b) in zip(seq, seq[1:]):
        if abs(b[key] - a[key]) <= TOLERANCE * max(abs(a[key]), 1e-12):
            return h
    return None


def sequence_checks(seq: list[tuple[float, dict]], what: str) -> list[Check]:
    checks = []
    (h0, s0), (h1, s1) = seq[0], seq[1]
    for key, name, scale, unit in QUANTITIES:
        rel = abs(s1[key] - s0[key]) / max(abs(s0[key]), 1e-12)
        values = ", ".join(f"{scale * s[key]:.4g}" for _, s in seq)
        hs = ", ".join(f"{h:g}" for h, _ in seq)
        stop = converged_step(seq, key)
        checks.append(Check(f"{what}: {name} change from h = {h0:g} to {h1:g} s (values {values} {unit} at h = {hs} s; "
                            f"stops changing at h = {stop if stop is not None else 'n/a'})",
                            100 * rel, 100 * TOLERANCE, "%", f"< {100 * TOLERANCE:g} %", rel < TOLERANCE,
                            "issue 9 item 6 (self-convergence)"))
    return checks


def search_dig(config: CosimConfig, ground, step: float, workdir: Path, label: str) -> tuple[float | None, list]:
    search = HuntFill(**SEARCH)
    runs = []

    def trial(pga: float) -> bool:
        s = run_once(config, step, ground.scaled_to(pga), workdir, f"{label}_pga{pga:.4f}")
        runs.append((pga, s["status"], derails(s)))
        return derails(s)

    return search.run(trial), runs


def run(out: Path, quick: bool = False, scenario: Path = DEFAULT_SCENARIO) -> Section:
    out.mkdir(parents=True, exist_ok=True)
    base = load_config(scenario)
    levels = 2 if quick else 3
    checks: list[Check] = []
    with tempfile.TemporaryDirectory(prefix="convergence.", dir=out) as tmp:
        work = Path(tmp)
        # 1. a Table 5 sine case on plain track
        ground_fmu = REPO / "fmus" / "track_bridge_ground.fmu"
        sine_cfg = _unit_fmu(base, "track_bridge", ground_fmu)
        from orchestrator.ground_motion import sine_case

        sine = sine_case(SINE_CASE)
        seq_sine = step_sequence(dataclasses.replace(sine_cfg, stop_time=sine.duration + 1.0), sine, work,
                                 "sine", levels)
        checks += sequence_checks(seq_sine, f"Table 5 case {SINE_CASE}, plain track")
        # 2. the default scenario's record a little below its DIG
        record = build_ground_motion(dataclasses.replace(base.ground_motion, pga_lateral_g=None))
        dig_h, runs_h = search_dig(base, record, base.step, work, "dig_h")
        text_runs = [f"DIG search at h = {base.step:g} s: " + ", ".join(
            f"{p:.3f} g {'derails' if d else 'holds'}" for p, _, d in runs_h)]
        if dig_h is not None:
            fixed = record.scaled_to(BELOW_DIG * dig_h)
            seq_eq = step_sequence(base, fixed, work, "eq", levels)
            checks += sequence_checks(seq_eq, f"default record at {BELOW_DIG:g} x DIG = {BELOW_DIG * dig_h:.3f} g")
        if not quick:
            dig_h2, runs_h2 = search_dig(base, record, base.step / 2, work, "dig_h2")
            text_runs.append(f"DIG search at h = {base.step / 2:g} s: " + ", ".join(
                f"{p:.3f} g {'derails' if d else 'holds'}" for p, _, d in runs_h2))
            if dig_h is not None and dig_h2 is not None:
                move = abs(dig_h2 - dig_h)
                checks.append(bound_check(f"DIG of the default record: {dig_h:.3f} g at h, {dig_h2:.3f} g at h/2; move",
                                          move, upper=SEARCH["tolerance"] + 1e-9, unit="g",
                                          source="issue 9 item 6: at most one search tolerance"))
            else:
                checks.append(Check("DIG of the default record at h and h/2", float("nan"), None, "g",
                                    "found at both steps", False, "issue 9 item 6"))
    text = ("Self-convergence in the communication step h of the co-simulation (all three units step with h). "
            f"Runs at h = {base.step:g} s and its halves; peak quantities are per-step peaks (the criteria "
            "recorder sees every step, so the peak wheel load includes the impacts of landing wheels, which the "
            "5 ms time history samples only). " + "; ".join(text_runs) + ".")
    return Section("Convergence in the time step", tuple(checks), text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("validation-convergence"))
    parser.add_argument("--quick", action="store_true", help="h and h/2 only, no DIG search at h/2")
    args = parser.parse_args(argv)
    section = run(args.out, args.quick)
    print(section.text)
    for c in section.checks:
        print(f"{'PASS' if c.passed else 'FAIL' if c.passed is False else 'info'}  {c.measured:10.4g} {c.unit:3s}  {c.name}")
    return 0 if section.passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
