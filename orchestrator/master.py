"""The fixed-step co-simulation master: Zhai's explicit coupling sequence over the three units.

One communication step h from t_n to t_n+1 (INTERFACE.md, seed eqs 21-23):
1. set the forces F(t_n) and the ground accelerations a_g(t_n) on vehicle and track_bridge;
2. doStep both: each evaluates its accelerations at t_n and predicts its state at t_n+1;
3. copy the predicted wheelset and rail kinematics into contact; doStep contact: F(t_n+1);
4. record every criterion at t_n+1.
Time is t_n = t0 + n h with an integer step counter.

Static initialisation (before t0, in the FMUs' initialisation mode): the vehicle publishes its
static wheel loads; the track_bridge unit is initialised under those loads (rails and deck at
their static deflection); then each wheelset is lowered onto its rails until the contact unit
returns its static load (secant iteration on the contact's direct feedthrough), and the car
starts there, at rest.
"""
from __future__ import annotations

import json
import math
import shutil
import signal
import threading
import time as wallclock
from dataclasses import dataclass
from decimal import ROUND_FLOOR, Decimal
from pathlib import Path

import numba
import numpy as np

from orchestrator.config import ConfigError, CosimConfig, GroundMotionConfig
from orchestrator.fmi import FmuError
from orchestrator.ground_motion import G, GroundMotion, from_at2, from_files, sine, sine_case, synthetic
from orchestrator.observers import CriteriaRecorder, HistoryRecorder
from orchestrator.static_start import StaticStartError, static_start
from orchestrator.system import System
from subsystems.interface import WHEELS, WHEELSETS

#: Displacements beyond these bounds mean the run has left physics (m): the car is far off the
#: track or the structure deforms by metres. The run stops there.
DISPLACEMENT_BOUND = 2.0
#: Extra run time after the last wheelset leaves the bridge, with 'auto' stop (s).
LEAVE_MARGIN = 0.0
#: Zhai's velocity predictor is the Adams-Bashforth 2 formula; on the damping of the lateral
#: creep force (c = dFy/dv, about f22/V) acting on the light lateral rail mode it is stable only
#: for h c / M < 1, beyond which wheel and rail ring at the Nyquist frequency. The master refuses
#: a scenario with h c / M above this bound at the static state: dynamic wheel loads up to twice
#: the static ones raise c by 2^(2/3) = 1.59 (Hertz: c ~ ab ~ N^(2/3)), still below 1.
CREEP_STABILITY_LIMIT = 0.6


class Divergence(RuntimeError):
    """The run left physics or an FMU failed: names the step, time, unit and variable."""


@dataclass
class RunResult:
    summary: dict
    directory: Path | None
    history: HistoryRecorder
    recorder: CriteriaRecorder


def build_ground_motion(cfg: GroundMotionConfig) -> GroundMotion | None:
    """The record the scenario asks for, scaled and with the components it asks for."""
    if cfg.source == "none":
        return None
    if cfg.source == "synthetic":
        s = cfg.synthetic
        gm = synthetic(duration=s["duration"], dt=s["dt"], site=s["site"], seed=s["seed"], vh_ratio=s["vh_ratio"])
    elif cfg.source == "at2":
        gm = from_at2(cfg.at2["lateral"], cfg.at2["vertical"])
    elif cfg.source == "record":
        gm = from_files(cfg.record["lateral"], cfg.record["vertical"], cfg.record["format"])
    else:
        s = cfg.sine
        gm = sine_case(s["case"]) if s["case"] is not None else sine(s["amplitude"], s["frequency"], s["cycles"])
    if cfg.pga_lateral_g is not None:
        gm = gm.scaled_to(cfg.pga_lateral_g)
    if cfg.components == "L":
        gm = gm.lateral_only()
    return gm


def floor_significant(x: float, digits: int = 2) -> str:
    """``x`` > 0 rounded down to ``digits`` significant digits, as text: advice of a bound that
    must not be exceeded (1.08e-4 -> '0.0001', never '0.00011')."""
    d = Decimal(repr(float(x)))
    exponent = d.adjusted() - digits + 1
    down = d.quantize(Decimal(1).scaleb(exponent), rounding=ROUND_FLOOR)
    return f"{float(down):g}"


def check_stop_time(value: float, step: float, where: str) -> None:
    """A stop time must be finite, > 0 and at least one step; else a ConfigError naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not value > 0:
        raise ConfigError(f"{where}: must be a finite time > 0 s, got {value!r}")
    if value < step:
        raise ConfigError(f"{where}: {value!r} s is shorter than one step ({step:g} s)")
    if value / step > MAX_STEPS:
        raise ConfigError(f"{where}: {value!r} s is {value / step:.3g} steps of {step:g} s; at most {MAX_STEPS:.0e} "
                          "steps are run (the criteria are kept per step, the history per output interval)")


#: the longest run accepted (2e9 steps: 55 h of simulated time at 1e-4 s)
MAX_STEPS = 2e9


@numba.njit(cache=True)
def first_out_of_bounds(values, index, bound):
    for k in range(index.shape[0]):
        x = values[index[k]]
        if not (abs(x) <= bound):  # also catches NaN
            return k
    return -1


def _check_overrides(system: System, config: CosimConfig) -> None:
    for role, unit_cfg in config.units.items():
        unit = system.units[role]
        params = unit.names_with("parameter")
        bad = [n for n in unit_cfg.parameters if n not in params]
        if bad:
            raise ConfigError(f"{config.path} [units.{role}.parameters]: {', '.join(bad)} not parameter(s) of "
                              f"{unit.path}; its parameters: {', '.join(params)}")


class CtrlC:
    """Ctrl-C as a flag that the stepping loop reads between steps (main thread only; elsewhere
    a no-op). A KeyboardInterrupt raised inside an FMU's Python code would come back as an FMU
    error (a false divergence, or a "broken FMU" while loading): with this installed from before
    the FMUs load, a Ctrl-C at any time ends the run as "interrupted" at its next step."""

    def __init__(self):
        self.flag: list[bool] = []
        self._previous = None
        self._installed = False

    def __enter__(self) -> "CtrlC":
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, lambda signum, frame: self.flag.append(True))
            self._installed = True
        return self

    def __exit__(self, *exc) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous if self._previous is not None else signal.default_int_handler)
            self._installed = False


class Master:
    """A scenario's coupled run. Construct (loads and checks everything), then :meth:`run`."""

    def __init__(self, config: CosimConfig, stop_time: float | None = None, ground: GroundMotion | None = None,
                 unit_factory=None):
        """``ground`` replaces the scenario's ground motion (campaigns pass their scaled record);
        ``unit_factory`` replaces FMU loading (see System)."""
        self.config = config
        self.h = config.step
        if stop_time is not None:
            check_stop_time(stop_time, config.step, f"{config.path}: stop time")
        elif config.stop_time is not None:
            check_stop_time(config.stop_time, config.step, f"{config.path} [simulation].stop_time")
        self.ground = ground if ground is not None else build_ground_motion(config.ground_motion)
        self._stop_time = stop_time if stop_time is not None else config.stop_time
        self._duration()  # 'auto' without a record, or a record shorter than a step: refused before any FMU loads
        self.system = System(config.units) if unit_factory is None else System(config.units, unit_factory)
        try:
            _check_overrides(self.system, config)
            self._initialise()
        except BaseException:  # Ctrl-C included: free the units and their extracted copies
            self.system.close()
            raise

    # -- initialisation -----------------------------------------------------------------------
    def _initialise(self) -> None:
        sys_ = self.system
        for role, unit in sys_.units.items():
            unit.enter_initialization(0.0, self.config.units[role].parameters)
        start = static_start(sys_)
        self.static_loads = start.static_loads
        con = sys_.units["contact"]
        con.exit_initialization()
        sys_.push("contact")
        sys_.pull("contact")
        self.creep_stability = self._check_creep_stability()

    def _check_creep_stability(self) -> float | None:
        """h c / M of the stiffest lateral creep damper on the lightest body it acts on (the rail's
        lateral moving mode), c measured by perturbing the wheelsets' lateral velocity through the
        contact unit's direct feedthrough. Raises ConfigError above CREEP_STABILITY_LIMIT."""
        sys_ = self.system
        tb = sys_.units["track_bridge"]
        if "design.M_rail_lateral" not in tb.variables:
            return None
        mass = tb.get_dict(["design.M_rail_lateral"])["design.M_rail_lateral"]
        v = sys_.values
        vy_idx = sys_.idx([f"ws{j}.vy" for j in WHEELSETS])
        fy_idx = sys_.idx([f"ws{j}.{s}.Fy" for j, s in WHEELS])
        base = v[fy_idx].copy()
        dv = 1e-5
        v[vy_idx] += dv
        sys_.push("contact")
        sys_.pull("contact")
        c = np.abs(v[fy_idx] - base) / dv
        v[vy_idx] -= dv
        sys_.push("contact")
        sys_.pull("contact")
        ratio = float(self.h * c.max() / mass)
        if ratio > CREEP_STABILITY_LIMIT:
            speed = v[sys_.index["speed"]]
            raise ConfigError(
                f"{self.config.path}: step {self.h:g} s is too large for the lateral creep damping "
                f"({c.max():.3g} N.s/m at {speed:g} m/s) on the {mass:.1f} kg lateral rail mode: h c / M = {ratio:.2f} "
                f"> {CREEP_STABILITY_LIMIT} (Zhai's explicit method rings there). Use [simulation].step <= "
                f"{floor_significant(CREEP_STABILITY_LIMIT * mass / c.max())} s, or a higher running_speed "
                "(c falls as 1/V).")
        return ratio

    # -- the run ------------------------------------------------------------------------------
    def _duration(self) -> float:
        if self._stop_time is not None:
            return float(self._stop_time)
        if self.ground is None:
            raise ConfigError(f"{self.config.path} [simulation].stop_time: 'auto' needs a ground motion record; "
                              "give a time in s")
        if not self.ground.duration >= self.h:
            raise ConfigError(f"{self.config.path} [simulation].stop_time: 'auto' ends with the record "
                              f"({self.ground.name}, {self.ground.duration:g} s), shorter than one step ({self.h:g} s)")
        return self.ground.duration

    def run(self, progress: bool = True, ctrl_c: "CtrlC | None" = None) -> tuple[HistoryRecorder, CriteriaRecorder, dict]:
        """Step to the end. ``ctrl_c``: a :class:`CtrlC` already catching Ctrl-C (run_config
        installs one before the FMUs load); default: one for the stepping alone."""
        if ctrl_c is None:
            with CtrlC() as own:
                return self._run(progress, own)
        return self._run(progress, ctrl_c)

    def _run(self, progress: bool, ctrl_c: "CtrlC") -> tuple[HistoryRecorder, CriteriaRecorder, dict]:
        sys_ = self.system
        h = self.h
        n_steps = int(math.floor(self._duration() / h + 1e-9))
        leave_x = self._bridge_end()
        if self._stop_time is None and leave_x is not None:
            # 'auto' ends when the car leaves the bridge: size the record and the history to that
            # run, not to a record that may be far longer (a 1e6-point record, a 30 s crossing)
            speed = float(sys_.values[sys_.index["speed"]])
            if speed > 0.0:
                t_leave = (leave_x - float(sys_.values[sys_.index["ws4.x"]])) / speed
                n_steps = min(n_steps, max(1, int(math.ceil(t_leave / h)) + 10))
        every = max(1, int(round(self.config.output_interval / h)))
        history = HistoryRecorder(sys_.names, n_steps, every)
        recorder = CriteriaRecorder(sys_, self.static_loads, self.config.criteria)
        if self.ground is not None:
            gm = self.ground.resampled(h, duration=n_steps * h)
            ag_y, ag_z = gm.lateral, gm.vertical
        else:
            ag_y = ag_z = np.zeros(n_steps + 1)
        v = sys_.values
        gy, gz = sys_.index["ground.ay"], sys_.index["ground.az"]
        bound_idx = sys_.idx([n for n in sys_.names if n.split(".")[-1] in
                              ("y", "z", "rail_y", "rail_z", "deck_y", "deck_z")])
        last_x = sys_.index["ws4.x"]
        units = sys_.units
        veh, tb, con = units["vehicle"], units["track_bridge"], units["contact"]
        v[gy], v[gz] = ag_y[0], ag_z[0]
        history.record(0, 0.0, v)
        status, message, n = "completed", "", 0
        interrupted = ctrl_c.flag
        bar = _progress(n_steps, progress)
        t_wall = wallclock.perf_counter()
        try:
            for n in range(n_steps):
                if interrupted:
                    status, message = "interrupted", f"interrupted by the user at step {n} (t = {n * h:.6g} s)"
                    break
                t = n * h
                v[gy] = ag_y[n]
                v[gz] = ag_z[n]
                sys_.push("vehicle")
                sys_.push("track_bridge")
                veh.do_step(t, h)
                tb.do_step(t, h)
                sys_.pull("vehicle")
                sys_.pull("track_bridge")
                sys_.push("contact")
                con.do_step(t, h)
                sys_.pull("contact")
                t1 = (n + 1) * h
                v[gy] = ag_y[n + 1]
                v[gz] = ag_z[n + 1]
                bad = recorder.update(v, t1)
                out = first_out_of_bounds(v, bound_idx, DISPLACEMENT_BOUND)
                if bad >= 0 or out >= 0:
                    name = sys_.names[bound_idx[out]] if out >= 0 else _first_nonfinite(sys_, v)
                    raise Divergence(f"diverged at step {n + 1} (t = {t1:.6g} s): unit {sys_.owner[name]}, "
                                     f"variable {name} = {v[sys_.index[name]]!r}")
                history.record(n + 1, t1, v)
                if bar is not None and (n + 1) % 1000 == 0:
                    bar.update(1000)
                if leave_x is not None and v[last_x] > leave_x and self._stop_time is None:
                    status, message = "completed", "the car left the bridge"
                    n += 1
                    break
            else:
                n = n_steps
        except (Divergence, FmuError) as exc:
            status, message = "diverged", str(exc)
        except KeyboardInterrupt:  # Ctrl-C outside the FMUs' code: keep what was recorded
            status, message = "interrupted", f"interrupted by the user at step {n} (t = {n * h:.6g} s)"
        finally:
            if bar is not None:
                bar.close()
        wall = wallclock.perf_counter() - t_wall
        return history, recorder, {"status": status, "message": message, "steps": n, "end_time_s": n * h,
                                   "wall_time_s": wall, "us_per_step": wall / max(n, 1) * 1e6}

    def _bridge_end(self) -> float | None:
        """End of the bridge along the line, from the design summary the track_bridge unit
        publishes (design.n_spans x design.span); None for plain track or an FMU without it."""
        tb = self.system.units["track_bridge"]
        names = ("design.n_spans", "design.span")
        if not all(n in tb.variables for n in names):
            return None
        d = tb.get_dict(names)
        length = d["design.n_spans"] * d["design.span"]
        return length + LEAVE_MARGIN if length > 0 else None

    def close(self) -> None:
        self.system.close()


def _first_nonfinite(system: System, values: np.ndarray) -> str:
    bad = np.flatnonzero(~np.isfinite(values))
    return system.names[int(bad[0])] if bad.size else "?"


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="step", unit_scale=True, desc="co-simulation", smoothing=0.1)


def summarise(master: Master, history: HistoryRecorder, recorder: CriteriaRecorder, info: dict) -> dict:
    from orchestrator.observers import AXLE, LATERAL, QP, UNLOADING, UPLIFT, wheel_label

    verdict = recorder.verdict()
    peak = recorder.peak

    def per_wheel(c):
        return {wheel_label(w): float(peak[c, w]) for w in range(len(WHEELS))}

    cfg = master.config
    return {
        "status": info["status"],
        "message": info["message"],
        "derailed": verdict.derailed,
        "derailment": None if not verdict.derailed else
        {"criterion": verdict.criterion, "wheel": verdict.wheel, "time_s": verdict.time},
        "max_uplift_m": float(peak[UPLIFT].max()),
        "max_lateral_displacement_m": float(peak[LATERAL].max()),
        "max_derailment_coefficient": float(peak[QP].max()),
        "max_unloading_rate": float(peak[UNLOADING].max()),
        "max_axle_lateral_force_N": float(peak[AXLE, :len(WHEELSETS)].max()),
        "max_wheel_load_N": float(recorder.fz_max.max()),
        "min_wheel_load_N": float(np.min(recorder.p0 * (1.0 - peak[UNLOADING]))),
        "pga_lateral_g": float(recorder.pga[0] / G),
        "pga_vertical_g": float(recorder.pga[1] / G),
        "pda_lateral_g": float(recorder.pda[0] / G),
        "pda_vertical_g": float(recorder.pda[1] / G),
        "pda_lateral_before_derailment_g": float(recorder.pda_before[0] / G),
        "pda_vertical_before_derailment_g": float(recorder.pda_before[1] / G),
        # other readings of DID (README), each up to the derailment: beneath the car relative to the
        # ground; at the monitor midspan, absolute and relative
        "pda_lateral_relative_before_derailment_g": float(recorder.deck_peaks_before[0, 0] / G),
        "pda_vertical_relative_before_derailment_g": float(recorder.deck_peaks_before[1, 0] / G),
        "pda_lateral_midspan_before_derailment_g": float(recorder.deck_peaks_before[0, 1] / G),
        "pda_vertical_midspan_before_derailment_g": float(recorder.deck_peaks_before[1, 1] / G),
        "pda_lateral_midspan_relative_before_derailment_g": float(recorder.deck_peaks_before[0, 2] / G),
        "pda_vertical_midspan_relative_before_derailment_g": float(recorder.deck_peaks_before[1, 2] / G),
        "limits": {"uplift_m": cfg.criteria.uplift_limit, "lateral_displacement_m": cfg.criteria.lateral_limit,
                   "derailment_coefficient": cfg.criteria.derailment_coefficient_limit,
                   "unloading_rate": cfg.criteria.unloading_rate_limit, "axle_lateral_force_N": recorder.axle_limit},
        "exceedances": recorder.exceedances(),
        "per_wheel": {"uplift_m": per_wheel(UPLIFT), "lateral_displacement_m": per_wheel(LATERAL),
                      "derailment_coefficient": per_wheel(QP), "unloading_rate": per_wheel(UNLOADING),
                   "max_wheel_load_N": {wheel_label(w): float(f) for w, f in enumerate(recorder.fz_max)}},
        "static_wheel_loads_N": {wheel_label(w): float(p) for w, p in enumerate(recorder.p0)},
        "ground_motion": None if master.ground is None else
        {"name": master.ground.name, "duration_s": master.ground.duration, "dt_s": master.ground.dt},
        "fmus": master.system.describe(),
        "run": info,
        "step_s": master.h,
        "creep_stability_hc_over_m": master.creep_stability,
        "configuration": {"file": str(cfg.path), "scenario": cfg.raw},
    }
