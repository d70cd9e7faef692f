"""The compiled transport ([simulation] transport = "compiled"): this package's three units, their
coupling and the master's observers stepped in one numba loop.

Same physics, same numbers: the loop calls the units' own step kernels (the functions their FMU
slaves call in doStep) on the slaves' own state arrays, with the exchange of Zhai's sequence
(orchestrator/algorithm.py) done by index arrays over the master's value vector, and the
observers that a run uses (the criteria, the divergence guard, the history, the stop at the
derailment, leaving the bridge) compiled alongside. Each value goes through exactly the same
floating-point operations as through the FMUs, so a run gives the same history and summary
bitwise (tests/test_transport.py). The units are set up, seated and initialised through the
slaves as in-process units (orchestrator/inprocess.py), and are left consistent after the run.

The loop runs in chunks of :data:`CHUNK` steps; between chunks Python updates the progress bar and
reads the Ctrl-C flag. It applies only when all three units run in-process (our own, current
units) and the run has no observer it does not know; otherwise the master uses the per-step
sequence and the summary says so.
"""
from __future__ import annotations

import math
import time as wallclock

import numba
import numpy as np

from orchestrator.fmi import FmuError
from orchestrator.observers import (CriteriaRecorder, Divergence, DivergenceGuard, GroundInput, HistoryRecorder,
                                    Interrupt, LeaveBridge, Progress, Stop, StopAtDerailment, update_criteria,
                                    update_deck_peaks)
from subsystems.contact.kernels import STATE_ADVANCE, contact_step
from subsystems.track_bridge.kernels import add_irregularity
from subsystems.track_bridge.kernels import pack_outputs as tb_pack_outputs
from subsystems.track_bridge.kernels import track_bridge_step
from subsystems.vehicle.kernels import pack_outputs as vehicle_pack_outputs
from subsystems.vehicle.kernels import vehicle_step

#: steps per call of the compiled loop (0.1 s at 1e-4 s): progress and Ctrl-C are seen between calls
CHUNK = 1000

# what ended a chunk
RUNNING, DERAILED, LEFT_BRIDGE, GUARD, BAD_VEHICLE, BAD_TRACK_BRIDGE, BAD_CONTACT = range(7)
_BAD_UNIT = {BAD_VEHICLE: "vehicle", BAD_TRACK_BRIDGE: "track_bridge", BAD_CONTACT: "contact"}


@numba.njit
def _first_nonfinite(buf):
    for i in range(buf.shape[0]):
        if not math.isfinite(buf[i]):
            return i
    return -1


@numba.njit
def _run_chunk(n0, n_end, h, values, counters,
               v_in, v_out, v_x, v_v, v_a, v_ap, v_inbuf, v_outbuf, v_args, v_x0, v_speed, v_t0, v_offsets,
               t_in, t_out, t_x, t_v, t_a, t_ap, t_inbuf, t_outbuf, t_args, t_rows, t_deck, t_monitor, t_irr,
               c_in, c_out, c_extra_out, c_inbuf, c_outbuf, c_args, c_scratch, c_state, c_extra,
               ag_y, ag_z, iy, iz,
               wheel_i, deck_i, ground_i, p0, limits, verdict_mask, freeze_mask, peak, peak_time, first_time, first_where,
               acc, fz_max, monitor_i, deck_peaks,
               bounded, bound, hist, every, stop_at_derailment, leave_i, leave_x):
    """Steps n0 -> n_end (each from t_n = n h to t_n+1) as ZhaiSequence.step and the observers do;
    returns (n, code, index): the steps done so far in all, what ended the chunk (RUNNING: n_end
    reached) and the index of the offending value (GUARD: into ``values``; BAD_*: into the unit's
    outputs), else -1. counters: [vehicle steps, track_bridge steps, contact steps, history rows]."""
    kin, work, kalker, diag, wheel_out = c_scratch
    n_ground = ag_y.shape[0]
    for n in range(n0, n_end):
        t = n * h
        # 1. inputs of the two dynamic units at t_n
        for i in range(v_in.shape[0]):
            v_inbuf[i] = values[v_in[i]]
        for i in range(t_in.shape[0]):
            t_inbuf[i] = values[t_in[i]]
        # 2. both predict t_n+1 (vehicle_slave.do_step, track_bridge_slave.do_step)
        vehicle_step(v_x, v_v, v_a, v_ap, v_inbuf[2:], v_inbuf[0], v_inbuf[1], h, counters[0] == 0, *v_args)
        counters[0] += 1
        vehicle_pack_outputs(v_x, v_v, v_a, v_inbuf[0], v_inbuf[1], v_x0 + v_speed * ((t + h) - v_t0), v_speed,
                             v_offsets, v_outbuf)
        bad = _first_nonfinite(v_outbuf)
        if bad >= 0:
            return n, BAD_VEHICLE, bad
        track_bridge_step(t_x, t_v, t_a, t_ap, t_inbuf, h, counters[1] == 0, *t_args, t_rows, t_deck)
        counters[1] += 1
        tb_pack_outputs(t_x, t_v, t_a, t_inbuf, t_rows, t_monitor, t_outbuf)
        if t_irr[4]:  # the track's irregularity on the rail kinematics (track_bridge_slave._publish)
            add_irregularity(t_outbuf, t_inbuf, h, t_irr[0], t_irr[1], t_irr[2], t_irr[3])
        bad = _first_nonfinite(t_outbuf)
        if bad >= 0:
            return n, BAD_TRACK_BRIDGE, bad
        for i in range(v_out.shape[0]):
            values[v_out[i]] = v_outbuf[i]
        for i in range(t_out.shape[0]):
            values[t_out[i]] = t_outbuf[i]
        # 3. the contact on the predicted kinematics: F(t_n+1) (contact_slave.do_step)
        for i in range(c_in.shape[0]):
            c_inbuf[i] = values[c_in[i]]
        contact_step(c_inbuf, c_outbuf, *c_args, kin, work, kalker, diag, wheel_out, c_state, h, STATE_ADVANCE,
                     c_extra)
        counters[2] += 1
        bad = _first_nonfinite(c_outbuf)
        if bad >= 0:
            return n, BAD_CONTACT, bad
        for i in range(c_out.shape[0]):
            values[c_out[i]] = c_outbuf[i]
        n_extra = c_extra.shape[1]
        for w in range(c_extra.shape[0]):
            for e in range(n_extra):
                values[c_extra_out[n_extra * w + e]] = c_extra[w, e]
        # the ground motion at t_n+1 (GroundInput), then the observers in the master's order
        m = n + 1
        tm = m * h
        if m < n_ground:
            values[iy] = ag_y[m]
            values[iz] = ag_z[m]
        else:
            values[iy] = 0.0
            values[iz] = 0.0
        update_criteria(values, wheel_i, deck_i, ground_i, p0, limits, freeze_mask, peak, peak_time, first_time,
                        first_where, acc, fz_max, tm)
        update_deck_peaks(values, deck_i, ground_i, monitor_i, first_time, freeze_mask, deck_peaks)
        for i in range(values.shape[0]):
            if not math.isfinite(values[i]):
                return m, GUARD, i
        for k in range(bounded.shape[0]):
            if not (abs(values[bounded[k]]) <= bound):
                return m, GUARD, bounded[k]
        if m % every == 0 and counters[3] < hist.shape[0]:
            row = hist[counters[3]]
            row[0] = tm
            for i in range(values.shape[0]):
                row[1 + i] = values[i]
            counters[3] += 1
        if stop_at_derailment:
            for c in range(verdict_mask.shape[0]):
                if verdict_mask[c] and first_time[c] >= 0.0:
                    return m, DERAILED, -1
        if leave_i >= 0 and values[leave_i] > leave_x:
            return m, LEFT_BRIDGE, -1
    return n_end, RUNNING, -1


class CompiledRun:
    """The compiled loop bound to a System of three in-process units and a run's observers."""

    KNOWN = (CriteriaRecorder, DivergenceGuard, HistoryRecorder, StopAtDerailment, LeaveBridge, Interrupt, Progress)

    @staticmethod
    def problem(system, sources, observers) -> str | None:
        """Why this run cannot use the compiled loop (None: it can)."""
        not_in_process = [r for r, u in system.units.items() if getattr(u, "transport", "") != "in-process"]
        if not_in_process:
            return f"unit(s) {', '.join(not_in_process)} not in-process"
        other = [type(o).__name__ for o in observers if not isinstance(o, CompiledRun.KNOWN)]
        if other:
            return f"observer(s) {', '.join(other)} are not compiled"
        if len(sources) != 1 or not isinstance(sources[0], GroundInput):
            return "input sources other than the ground motion"
        return None

    def __init__(self, system, h: float, sources, observers):
        self.system, self.h = system, h
        self.sources, self.observers = list(sources), list(observers)
        units = system.units
        self.veh, self.tb, self.con = (units[r].slave for r in ("vehicle", "track_bridge", "contact"))
        self.counters = np.zeros(4, dtype=np.int64)

    def _out_index(self, slave, group: slice) -> np.ndarray:
        names = [v.name for v in slave.table.variables[group]]
        return self.system.idx(names)

    def _args(self) -> tuple:
        sys_ = self.system
        veh, tb, con = self.veh, self.tb, self.con
        ports = sys_.ports
        obs = {type(o): o for o in self.observers}
        crit: CriteriaRecorder = obs[CriteriaRecorder]
        guard: DivergenceGuard = obs[DivergenceGuard]
        hist: HistoryRecorder = obs[HistoryRecorder]
        leave: LeaveBridge | None = obs.get(LeaveBridge)
        ground: GroundInput = self.sources[0]
        ev = con._evaluator
        self.counters[:3] = (veh._n, tb._n, con._n)
        self.counters[3] = hist.count
        vehicle = (ports["vehicle"].in_index, self._out_index(veh, veh._outputs), veh._x, veh._v, veh._a,
                   veh._a_prev, veh._input_buffer, veh._output_buffer, tuple(veh._kernel_args), float(veh._x0),
                   float(veh._speed), float(veh._start_time), veh._model.wheelset_offsets)
        track = (ports["track_bridge"].in_index, self._out_index(tb, tb._outputs), tb._x, tb._v, tb._a, tb._a_prev,
                 tb._input_buffer, tb._output_buffer, tuple(tb._kernel_args), tb._rows, tb._deck, tb._monitor,
                 self._irregularity(tb))
        contact = (ports["contact"].in_index, self._out_index(con, con._outputs), self._out_index(con, con._extra),
                   con._input_buffer, con._output_buffer, ev._args, (ev.kin, ev.work, ev.kalker, ev.diag, ev.wheel_out),
                   ev.state, ev.extra)
        source = (ground.lateral, ground.vertical, ground.iy, ground.iz)
        criteria = (crit.wheel_i, crit.deck_i, crit.ground_i, crit.p0, crit.limits, crit.verdict_mask, crit.freeze_mask,
                    crit.peak,
                    crit.peak_time, crit.first_time, crit.first_where, crit.acc, crit.fz_max, crit.monitor_i,
                    crit.deck_peaks_before)
        rest = (guard.bounded, float(guard.bound), hist.rows, int(hist.every), StopAtDerailment in obs,
                leave.i if leave is not None else -1, float(leave.x_end) if leave is not None else 0.0)
        return (*vehicle, *track, *contact, *source, *criteria, *rest)

    @staticmethod
    def _irregularity(tb) -> tuple:
        """The track_bridge slave's irregularity as the loop takes it: (samples, slopes, x0, dx, on)."""
        samples, slopes, x0, dx, enabled = tb._irregularity_args
        return (np.ascontiguousarray(samples, dtype=float), np.ascontiguousarray(slopes, dtype=float), float(x0),
                float(dx), bool(enabled))

    def _sync(self, hist: HistoryRecorder) -> None:
        """Leave the slaves as their own doStep would have: step counters and published values."""
        veh, tb, con = self.veh, self.tb, self.con
        veh._n, tb._n, con._n = (int(c) for c in self.counters[:3])
        hist.count = int(self.counters[3])
        values = self.system.values
        for role, slave in (("vehicle", veh), ("track_bridge", tb), ("contact", con)):
            port = self.system.ports[role]
            for refs, vals in ((port.in_refs, values[port.in_index]), (port.out_refs, values[port.out_slice])):
                for vr, x in zip(refs.array, vals.tolist()):
                    slave._values[vr] = x

    def simulate(self, n_steps: int) -> dict:
        """As algorithm.simulate: status, message, steps, end time, wall time, µs per step."""
        from orchestrator.algorithm import _tell

        values, h = self.system.values, self.h
        observers = self.observers
        hist = next(o for o in observers if isinstance(o, HistoryRecorder))
        crit = next(o for o in observers if isinstance(o, CriteriaRecorder))
        flag = next((o.flag for o in observers if isinstance(o, Interrupt)), [])
        progress = next((o for o in observers if isinstance(o, Progress)), None)
        n = 0
        t_wall = wallclock.perf_counter()
        try:
            stop = _tell(observers, "start", self.sources, 0, 0.0, values)
            args = self._args()
            while stop is None and n < n_steps:
                done, code, where = _run_chunk(n, min(n + CHUNK, n_steps), h, values, self.counters, *args)
                if progress is not None:
                    progress.bar.update((done // Progress.EVERY - n // Progress.EVERY) * Progress.EVERY)
                n = done
                if code == RUNNING:
                    if flag:
                        stop = Stop("interrupted", f"interrupted by the user at step {n} (t = {n * h:.6g} s)")
                elif code == DERAILED:
                    v = crit.verdict()
                    stop = Stop("completed", f"stopped at the derailment ({v.criterion}, {v.wheel}, t = {v.time:.6g} s)")
                elif code == LEFT_BRIDGE:
                    stop = Stop("completed", "the car left the bridge")
                elif code == GUARD:
                    name = self.system.names[where]
                    raise Divergence(f"diverged at step {n} (t = {n * h:.6g} s): unit {self.system.owner[name]}, "
                                     f"variable {name} = {float(values[where])!r}")
                else:
                    role = _BAD_UNIT[code]
                    slave = self.system.units[role].slave
                    name = slave.table.names("outputs")[where]
                    raise FmuError(f"{self.system.units[role].path.name} (compiled): doStep at t = {n * h:.6g} s "
                                   f"failed: {role}: non-finite {name} at t = {(n + 1) * h:.6g} s (step {n + 1})")
            status, message = ("completed", "") if stop is None else (stop.status, stop.message)
        except (Divergence, FmuError) as exc:
            status, message = "diverged", str(exc)
        except KeyboardInterrupt:
            status, message = "interrupted", f"interrupted by the user at step {n} (t = {n * h:.6g} s)"
        finally:
            self._sync(hist)
            for obs in observers:
                obs.finish()
        wall = wallclock.perf_counter() - t_wall
        return {"status": status, "message": message, "steps": n, "end_time_s": n * h, "wall_time_s": wall,
                "us_per_step": wall / max(n, 1) * 1e6}
