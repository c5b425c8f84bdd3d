"""Actuator sizing (issue 11; ``interfaces.md``, "Additions for feasibility, sizing, reports and
sweeps": ``actuators_by_type``, ``actuators.csv``, energy and cost of transport, the robot file's
limits): requirements per actuator type, set and leg; torque–speed operating
points; the robot file's limits checked on every sample; mechanical energy and cost of transport.

:class:`ActuatorRequirements` is a run collector (``runner.collectors``): ``add(start, res,
stats)`` per chunk of results columns, ``summary()`` for ``summary.json``, ``finish(folder,
plots)`` writes ``actuators.csv`` and (with ``plots``) the ``torque_speed_tau{2,6,19}.png``
figures, which ``figure_painters()`` gives to the run's figure processes instead, ``warnings()``
the limit violations for stderr.  Everything is accumulated over every sample, vectorized over
the samples of a chunk and the eight legs; nothing is taken from the decimated plot buffer.

Definitions (joint side, SI; θ̇ is the rate of the actuated angle, τ its torque,
``interfaces.md``):

- peak |τ|, peak |θ̇|, peak mechanical power max |τ θ̇|: over every sample, with the leg and time;
- RMS τ = sqrt(mean τ²) over the run's samples (all samples weigh the same: uniform sampling);
- positive and negative mechanical work W+ = ∫ max(τθ̇, 0) dt and W− = ∫ min(τθ̇, 0) dt, each by
  the trapezoid rule over the samples of the clipped power (exact across chunk boundaries);
- total positive work E = Σ W+ over the 24 actuators; mechanical cost of transport E / (m g d),
  m the robot's total mass, g the scenario's gravity, d the path length (the distance module 1
  travels along the path).

``summary["actuators_by_type"]`` (issue 13 reads it)::

    {"tau2" | "tau6" | "tau19": {
        "all":   {"legs": [1, ..., 8],  "dynamic": R, "static": R},
        "sets":  {"long":  {"legs": [1, 2, 7, 8], "dynamic": R, "static": R},
                  "short": {"legs": [3, 4, 5, 6], "dynamic": R, "static": R}},
        "legs":  {"leg1": {"set": "long", "dynamic": R, "static": R}, ..., "leg8": {...}}}}

with the modes the run computed ("dynamic" and/or "static") and R::

    {"peak_abs_torque_Nm", "peak_torque_leg", "peak_torque_time_s", "rate_at_peak_torque_rad_s",
     "rms_torque_Nm", "rms_torque_leg",
     "peak_abs_rate_rad_s", "peak_rate_leg", "peak_rate_time_s", "torque_at_peak_rate_Nm",
     "peak_mechanical_power_W", "peak_power_leg", "peak_power_time_s",
     "positive_work_J", "negative_work_J"}

For a set (and "all") the peaks are the largest of its legs (with that leg and time), the RMS
is the largest per-leg RMS (the motor of the worst leg) and the works are summed over its legs.
The rates are kinematic (the same in both modes); ``torque_at_peak_rate_Nm`` is given in the
checked mode only (dynamic if computed, else static) and None in the other.  ``actuators.csv`` holds the same rows flat:
``actuator, scope (all | long | short | leg1 ... leg8), legs, mode`` and the keys of R.

``summary["energy"]``: ``{"distance_m", "total_mass_kg", "gravity_m_s2", "dynamic": {...},
"static": {...}}``, each mode ``{"positive_work_J", "negative_work_J", "cost_of_transport"}``
(cost of transport None with zero gravity).

``summary["feasibility"]["actuator_limits"]`` and ``["joint_limits"]`` (only when the robot file
has a ``[limits]`` table of that kind, see :func:`octopod.model._read_limits`) follow the
feasibility format of ``runner``: ``pass``, ``worst``, ``time_s``, ``leg``,
``first_failure_s``, and ``first_failure`` (leg, value, limit, excess = by how much) and
``checks``: one such entry per limit (``"tau19.peak_torque"``, ``"q6"`` ...).  For actuators
``worst`` is the largest ratio demand / limit (> 1 fails): |τ| / peak_torque, |θ̇| / max_speed,
|τ| / stall_torque + |θ̇| / no_load_speed (the DC-motor line: 1 on the line; its ``value`` is
|τ| and its ``limit`` the torque the line allows at that speed, 0 from the no-load speed on,
where the motor cannot turn at all; its entries also give ``speed_rad_s``, |θ̇|, and
``no_load_speed_rad_s``, and :func:`limit_text` words them), RMS / rms_torque (a run-level
value: no time).  For joints ``worst`` is the largest excess beyond [lo, hi] in
rad (negative: the smallest margin inside); an angle is compared as its representative nearest
the range's middle (revolute joints: θ and θ + 2π are the same pose).  The mode checked is the
dynamic one when the run computes it, else the static (``"mode"``).

Torque–speed operating points (item 2): the figures are 2-D histograms with exact counts over
every sample of every leg, not points from the decimated plot buffer (≤ 1500 points per line
would drop the short peaks that size a motor).  :class:`GrowingHistogram` keeps a fixed number of
bins from 0 and doubles the bin width (merging pairs of bins) whenever a value falls beyond, so the
counts stay exact without knowing the range in advance.
"""

from __future__ import annotations

import csv
import functools
import math
from pathlib import Path

import numpy as np

from . import _actkernel
from .blockrows import RowTaker
from .model import ACTUATORS, LEG_COUNT, Robot

__all__ = ["ActuatorRequirements", "GrowingHistogram", "format_table", "limit_text",
           "ROLLUP_KEYS", "torque_speed_figure"]

#: actuator -> the angle it drives
ANGLE_OF = {"tau2": "q2", "tau6": "q6", "tau19": "q19"}
ROLLUP_KEYS = ("peak_abs_torque_Nm", "peak_torque_leg", "peak_torque_time_s",
               "rate_at_peak_torque_rad_s", "rms_torque_Nm", "rms_torque_leg",
               "peak_abs_rate_rad_s", "peak_rate_leg", "peak_rate_time_s",
               "torque_at_peak_rate_Nm", "peak_mechanical_power_W", "peak_power_leg",
               "peak_power_time_s", "positive_work_J", "negative_work_J")
_MODE_NAME = {"": "dynamic", "_static": "static"}


def _stack(res, fmt, n_legs):
    return np.stack([np.asarray(res[fmt.format(i=i)], float) for i in range(1, n_legs + 1)], 1)


class _Peak:
    """Largest value per leg (``n_legs``, the robot's) over the run, with its time and a
    companion value there; ``shape`` (…, n_legs): that many series at once (:meth:`add_last`)."""

    def __init__(self, n_legs=LEG_COUNT, shape=None):
        shape = (n_legs,) if shape is None else tuple(shape)
        self.value = np.full(shape, -np.inf)
        self.time = np.full(shape, np.nan)
        self.other = np.full(shape, np.nan)

    @staticmethod
    def keep(value, time, other, v, tv, ov):
        """Where ``v`` beats ``value`` (arrays of one shape, changed in place): its value, time
        ``tv`` and companion ``ov`` kept (the one update of every peak)."""
        better = v > value
        value[better] = v[better]
        time[better] = tv[better]
        other[better] = ov[better]

    def add(self, t, values, other):
        """values, other (n, n_legs): the slow, obvious twin of :meth:`add_last`."""
        j = np.argmax(values, 0)
        legs = np.arange(len(self.value))
        self.keep(self.value, self.time, self.other, values[j, legs], t[j], other[j, legs])

    def add_last(self, t, values, other):
        """The same as :meth:`add` for every series, the samples on the last axis: values and
        other (…, n_legs, n) (``other`` may be a broadcast view); the first sample of the
        largest value, as ``add`` (issue 12)."""
        j = np.argmax(values, -1)[..., None]
        self.keep(self.value, self.time, self.other, np.take_along_axis(values, j, -1)[..., 0],
                  t[j[..., 0]], np.take_along_axis(other, j, -1)[..., 0])

    def series(self, index):
        """A _Peak over the series ``index`` of this one's arrays (views: it sees every change)."""
        out = _Peak.__new__(_Peak)
        out.value, out.time, out.other = self.value[index], self.time[index], self.other[index]
        return out


class _Mode:
    """Accumulators of one actuator type in one mode, per leg."""

    def __init__(self, n_legs=LEG_COUNT):
        self.tau, self.power = _Peak(n_legs), _Peak(n_legs)
        self.sumsq = np.zeros(n_legs)
        self.n = 0
        self.w_pos, self.w_neg = np.zeros(n_legs), np.zeros(n_legs)
        self.last = None                   # (t, power) of the previous chunk's last sample

    def add(self, t, tau, rate):
        p = tau * rate
        self.tau.add(t, np.abs(tau), rate)
        self.power.add(t, np.abs(p), p)
        self.sumsq += np.sum(tau * tau, 0)
        self.n += len(t)
        tc, pc = t, p
        if self.last is not None:
            tc = np.r_[self.last[0], t]
            pc = np.vstack([self.last[1][None], p])
        dt = np.diff(tc)[:, None]
        for clip, acc in ((np.maximum, self.w_pos), (np.minimum, self.w_neg)):
            q = clip(pc, 0.0)
            acc += np.sum(0.5 * (q[1:] + q[:-1]) * dt, 0)
        self.last = (t[-1], p[-1].copy())

    @property
    def rms(self):
        return np.sqrt(self.sumsq / max(self.n, 1))


class _Modes:
    """:class:`_Mode`'s accumulators of several series (actuator type × mode × leg) at once,
    a chunk of every series in one compiled pass over its samples (issue 12: the reference
    makes some twenty NumPy passes per actuator type and mode, and NumPy's sums over a
    contiguous axis are pairwise, not the reference's order); :meth:`series` gives each type
    and mode as a :class:`_Mode` over views of these arrays.  The same numbers, to the bit, as
    a :class:`_Mode` per type and mode fed the same chunks (tests/test_actuators.py)."""

    def __init__(self, shape, n_legs=LEG_COUNT):
        shape = (*shape, n_legs)
        self.tau, self.power = _Peak(shape=shape), _Peak(shape=shape)
        self.sumsq = np.zeros(shape)
        self.n = 0
        self.w_pos, self.w_neg = np.zeros(shape), np.zeros(shape)
        self.last = None                   # (t, power) of the previous chunk's last sample
        self._series = []

    def series(self, index) -> _Mode:
        m = _Mode.__new__(_Mode)
        m.tau, m.power = self.tau.series(index), self.power.series(index)
        m.sumsq, m.w_pos, m.w_neg = self.sumsq[index], self.w_pos[index], self.w_neg[index]
        m.n, m.last = self.n, None
        self._series.append(m)
        return m

    def add(self, t, tau, rate, rate_row):
        """tau (K, n) C-contiguous, the K = prod(shape) × n_legs series in the order of this
        one's arrays; rate (R, n), series k's rates rate[rate_row[k]] (the compiled loop of
        :func:`octopod._actkernel.modes_chunk`)."""
        K = tau.shape[0]
        has_last = self.last is not None
        last_t, last_p = self.last if has_last else (0.0, np.zeros(K))
        jt, jp, sq, pos, neg, p_last = _actkernel.modes_chunk(
            t, tau, rate, rate_row, has_last, float(last_t), last_p)
        flat = self.sumsq.shape
        k = np.arange(K)
        p = tau[k, jp] * rate[rate_row, jp]              # as the reference's tau * rate
        for peak, j, v, other in ((self.tau, jt, np.abs(tau[k, jt]), rate[rate_row, jt]),
                                  (self.power, jp, np.abs(p), p)):
            _Peak.keep(*(x.reshape(-1) for x in (peak.value, peak.time, peak.other)), v, t[j],
                       other)
        self.sumsq += sq.reshape(flat)
        self.w_pos += pos.reshape(flat)
        self.w_neg += neg.reshape(flat)
        self.n += len(t)
        self.last = (t[-1], p_last)
        for m in self._series:
            m.n = self.n


class GrowingHistogram:
    """Exact 2-D counts of (x, y) ≥ 0 on ``bins`` × ``bins`` bins from 0, for several series
    (``series`` of them).  The bin widths are powers of two; when a value falls beyond the grid
    the width of that axis doubles and pairs of bins merge, so every sample stays counted exactly
    in a grid that covers at least half its extent."""

    def __init__(self, series: int, bins: int = 128):
        if bins < 2 or bins & (bins - 1):
            # (the grid grows by several doublings at once, merging 2^d bins: review9)
            raise ValueError("bins must be a power of two")
        self.bins, self.series = bins, series
        self.counts = np.zeros((series, bins, bins), np.int64)
        self.width = None                  # (2,) bin widths of x and y

    @staticmethod
    def _pow2(extent, bins):
        return 2.0 ** math.ceil(math.log2(extent / bins)) if extent > 0 else 2.0 ** -20

    def add(self, which, x, y):
        """Count the points (x[k], y[k]) of series which[k] (flat int arrays): the grid grown
        first, then counted by a compiled loop (:func:`octopod._actkernel.hist_add`; the slow,
        obvious twin: :meth:`_add_reference`, the same counts)."""
        x, y, which = np.ravel(x), np.ravel(y), np.ravel(which)
        if not len(x):
            return
        self._grow(x.max(), y.max())
        _actkernel.hist_add(self.counts, np.ascontiguousarray(which, np.int64),
                            np.ascontiguousarray(x, float), np.ascontiguousarray(y, float),
                            float(self.width[0]), float(self.width[1]))

    def add_masked(self, series_of_leg, swing, phase, x, y):
        """:meth:`add` of the points (|x|, |y|) of the legs × samples (x, y: (legs, n)) where
        ``swing`` (legs, n) is ``phase``, leg l's in series series_of_leg[l]: the extent and the
        counts each one compiled pass, nothing selected into new arrays (issue 12)."""
        swing = np.ascontiguousarray(swing).view(np.uint8)
        x, y = np.ascontiguousarray(x, float), np.ascontiguousarray(y, float)
        xmax, ymax, m = _actkernel.masked_abs_max(swing, bool(phase), x, y)
        if not m:
            return
        self._grow(xmax, ymax)
        _actkernel.hist_add_masked(self.counts, np.ascontiguousarray(series_of_leg, np.int64),
                                   swing, bool(phase), x, y, float(self.width[0]),
                                   float(self.width[1]))

    def _grow(self, xmax, ymax):
        """Set the widths from the first points' extent, then double each until the largest
        value falls inside the grid, merging pairs of bins (d doublings at once: groups of
        2^d bins, the same counts)."""
        B = self.bins
        if self.width is None:
            self.width = np.array([self._pow2(xmax * 1.001, B), self._pow2(ymax * 1.001, B)])
        for axis, vmax in ((0, float(xmax)), (1, float(ymax))):
            d, top = 0, B * float(self.width[axis])
            while vmax >= top * 2.0 ** d:
                d += 1
            if not d:
                continue
            g = min(2 ** d, B)          # (beyond B: every count in the first bin already)
            c = np.moveaxis(self.counts, axis + 1, -1)
            merged = c.reshape(*c.shape[:-1], B // g, g).sum(-1)
            c = np.concatenate([merged, np.zeros((*merged.shape[:-1], B - B // g),
                                                 merged.dtype)], -1)
            self.counts = np.ascontiguousarray(np.moveaxis(c, -1, axis + 1))
            self.width[axis] *= 2.0 ** d

    def _add_reference(self, which, x, y):
        """:meth:`add` as it was: pairs of bins merged one doubling at a time, the counts by
        NumPy's bincount (the slow, obvious twin)."""
        x, y, which = np.ravel(x), np.ravel(y), np.ravel(which)
        if not len(x):
            return
        B = self.bins
        if self.width is None:
            self.width = np.array([self._pow2(x.max() * 1.001, B),
                                   self._pow2(y.max() * 1.001, B)])
        for axis, v in ((0, x), (1, y)):
            while v.max() >= B * self.width[axis]:
                c = np.moveaxis(self.counts, axis + 1, -1)
                merged = c.reshape(*c.shape[:-1], B // 2, 2).sum(-1)
                c = np.concatenate([merged, np.zeros_like(merged)], -1)
                self.counts = np.ascontiguousarray(np.moveaxis(c, -1, axis + 1))
                self.width[axis] *= 2
        ix = np.minimum((x / self.width[0]).astype(np.int64), B - 1)
        iy = np.minimum((y / self.width[1]).astype(np.int64), B - 1)
        flat = (which.astype(np.int64) * B + ix) * B + iy
        self.counts += np.bincount(flat, minlength=self.series * B * B).reshape(self.counts.shape)

    def edges(self):
        """Bin edges (x, y); None before any point."""
        if self.width is None:
            return None
        k = np.arange(self.bins + 1)
        return k * self.width[0], k * self.width[1]

    @property
    def total(self):
        return int(self.counts.sum())


class _Check:
    """One limit over the run: a severity per sample and leg (ratio or excess) that fails above
    ``threshold``, with the worst and the first failing sample."""

    def __init__(self, name, unit, threshold, run_level=False):
        self.name, self.unit, self.threshold, self.run_level = name, unit, threshold, run_level
        self.worst = -np.inf
        self.worst_at = None               # (time, leg, value, limit, excess, extra)
        self.first = None                  # (time, leg, value, limit, excess, extra)

    def add(self, t, severity, value, limit, excess, extra=None):
        """All (n, n_legs); NaN severity where a leg has no such limit.  ``extra`` {key:
        (n, n_legs)}: more of the sample, kept with the worst and the first failure (the DC
        line's speed and no-load speed)."""
        s = np.where(np.isnan(severity), -np.inf, severity)
        if not np.isfinite(s).any():
            return
        at = lambda j, leg: {k: float(v[j, leg]) for k, v in (extra or {}).items()}  # noqa: E731
        j, leg = np.unravel_index(np.argmax(s), s.shape)
        if s[j, leg] > self.worst:
            self.worst = float(s[j, leg])
            self.worst_at = (None if t is None else float(t[j]), int(leg) + 1,
                             float(value[j, leg]), float(limit[j, leg]), float(excess[j, leg]),
                             at(j, leg))
        if self.first is None:
            bad = s > self.threshold
            if bad.any():
                rows = np.flatnonzero(bad.any(1))
                j = int(rows[0])
                leg = int(np.argmax(np.where(bad[j], s[j], -np.inf)))
                self.first = (None if t is None else float(t[j]), leg + 1, float(value[j, leg]),
                              float(limit[j, leg]), float(excess[j, leg]), at(j, leg))

    def entry(self):
        if self.worst_at is None:
            return None
        ok = self.first is None
        out = {"pass": ok, "worst": self.worst, "time_s": self.worst_at[0],
               "leg": self.worst_at[1], "value": self.worst_at[2], "limit": self.worst_at[3],
               "excess": self.worst_at[4], "unit": self.unit, **self.worst_at[5],
               "first_failure_s": None if ok else self.first[0],
               "first_failure": None if ok else {**dict(zip(
                   ("time_s", "leg", "value", "limit", "excess"), self.first)),
                   **self.first[5]}}
        if self.run_level:
            out["note"] = "a value over the whole run: no time"
        return out


def limit_text(e: dict, unit: str) -> str:
    """A limit check's sample (an entry of ``feasibility[...]["checks"]`` or its
    ``first_failure``) in words: its value against its limit and by how much (``unit`` after
    the limit); for the DC line at or above the no-load speed, where the line allows no torque,
    that the motor cannot turn that fast at all (trust 9: "against -3.1 N·m", a negative torque
    limit, was shown there)."""
    speed, no_load = e.get("speed_rad_s"), e.get("no_load_speed_rad_s")
    if speed is not None and no_load is not None and speed >= no_load:
        return (f"|rate| {speed:.4g} rad/s is at or above the motor's no-load speed "
                f"{no_load:.4g} rad/s: it cannot turn that fast at all, whatever the torque "
                f"(|torque| {e['value']:.4g} N·m)")
    return f"{e['value']:.4g} against {e['limit']:.4g}{' ' + unit if unit else ''} " \
           f"(by {e['excess']:.4g})"


class ActuatorRequirements:
    """The run collector of issue 11 (see the module docstring)."""

    def __init__(self, sc, robot: Robot, plan, modes, histograms=True):
        #: ``modes`` () (``octopod check`` with a constrained solver, whose torques it does not
        #: compute): the kinematic limits only, the angles and ``max_speed``; the torque limits
        #: are listed in ``untested`` (then only :meth:`feasibility` and :meth:`warnings`).
        #: ``histograms``: count the torque–speed operating points, which only the figures
        #: draw (False: a run without figures, ``octopod check``; issue 12: 0.006 s of the
        #: parent's CPU per 1 kHz run); then :meth:`figure_painters` has none to give, nor
        #: :meth:`finish` with ``plots`` (a ValueError)
        self.robot, self.modes = robot, tuple(modes)
        self.scenario_name, self.solver = sc.name, sc.solver
        self.gravity = sc.gravity
        self.distance = float(plan.timing.length)
        self.design = "" if "" in self.modes else (self.modes[0] if self.modes else None)
        self.untested = []
        L = self.n_legs = robot.n_legs
        # every actuator type and mode at once (issue 12); acc and rate: views of them by type
        self._modes = _Modes((len(ACTUATORS), len(self.modes)), L)
        self._rates = _Peak(shape=(len(ACTUATORS), L))
        self.acc = {a: {m: self._modes.series((i, j)) for j, m in enumerate(self.modes)}
                    for i, a in enumerate(ACTUATORS)}
        self.rate = {a: self._rates.series(i) for i, a in enumerate(ACTUATORS)}
        legs = range(1, L + 1)
        self._tau = RowTaker([f"leg{i}_{a}{m}" for a in ACTUATORS for m in self.modes
                              for i in legs])
        self._rate = RowTaker([f"leg{i}_{ANGLE_OF[a]}_d" for a in ACTUATORS for i in legs])
        self._contact = RowTaker([f"leg{i}_contact" for i in legs])
        # the row of each (type, mode, leg) series' rates among the (type, leg) rows
        self._rate_row = np.array([i * L + k for i in range(len(ACTUATORS))
                                   for _ in self.modes for k in range(L)], np.intp)
        self.set_index = np.where(robot.long, 0, 1)         # 0 long, 1 short
        # per actuator: stance and swing histograms, each with the series long, short
        self.hist = {a: (GrowingHistogram(2), GrowingHistogram(2)) for a in ACTUATORS} \
            if histograms else None
        lim = robot.limits
        self.checks = {}
        for a, al in lim.actuators.items():
            for q, unit in (("peak_torque", "N·m"), ("max_speed", "rad/s"),
                            ("dc_line", "N·m"), ("rms_torque", "N·m")):
                keys = ("stall_torque",) if q == "dc_line" else (q,)
                if not all(np.isfinite(al.get(k)).any() for k in keys):
                    continue
                if self.design is None and q != "max_speed":
                    self.untested.append(f"{a}.{q}")
                    if q == "dc_line":
                        # without torques, the line's speed part still: no motor turns faster
                        # than its no-load speed, whatever the torque (audit 9: check said
                        # "ok" where the run's dc_line failed above the no-load speed)
                        self.checks[f"{a}.no_load_speed"] = _Check(f"{a}.no_load_speed",
                                                                   "rad/s", 1.0)
                else:
                    self.checks[f"{a}.{q}"] = _Check(f"{a}.{q}", unit, 1.0,
                                                     run_level=q == "rms_torque")
        self.joint_checks = {q: _Check(q, "rad", 0.0) for q in lim.angles}

    # -- accumulation -----------------------------------------------------------------------
    def add(self, start, res, st):
        """Accumulate a chunk: every actuator type and mode at once, the samples on the last
        axis, each column taken once (issue 12).  The same numbers, to the bit, as
        :meth:`_add_reference` (a collector is fed by one or the other)."""
        t = np.asarray(res["t"], float)
        L, A, M, n = self.n_legs, len(ACTUATORS), len(self.modes), len(t)
        rate = self._rate(res).reshape(A, L, n)
        if not M:                                   # (no torques: the speed limit only)
            for i, a in enumerate(ACTUATORS):
                self._check_actuator(a, t, None, rate[i].T)
        else:
            taus = self._tau(res)                           # (A × M × L, n)
            rates = rate.reshape(A * L, n)
            self._modes.add(t, taus, rates, self._rate_row)
            tau = taus.reshape(A, M, L, n)
            d = self.modes.index(self.design)
            abs_rate = np.abs(rate)
            self._rates.add_last(t, abs_rate, tau[:, d])
            if self.hist is not None:
                swing = self._contact(res) == 0                 # (legs, samples)
                for i, a in enumerate(ACTUATORS):
                    for phase in (0, 1):
                        self.hist[a][phase].add_masked(self.set_index, swing, phase, rate[i],
                                                       tau[i, d])
            for i, a in enumerate(ACTUATORS):
                if a in self.robot.limits.actuators:
                    # (samples × legs views, as the reference's: the same first and worst)
                    self._check_actuator(a, t, tau[i, d].T, rate[i].T)
        self._check_joints(t, res)

    def _add_reference(self, start, res, st):
        """The slow, obvious twin of :meth:`add`: actuator by actuator, mode by mode, each
        column stacked by name."""
        t = np.asarray(res["t"], float)
        L = self.n_legs
        swing = _stack(res, "leg{i}_contact", L) == 0
        which = np.broadcast_to(self.set_index[None, :], swing.shape)
        for a in ACTUATORS:
            rate = _stack(res, f"leg{{i}}_{ANGLE_OF[a]}_d", L)
            for m in self.modes:
                tau = _stack(res, f"leg{{i}}_{a}{m}", L)
                self.acc[a][m].add(t, tau, rate)
                if m == self.design:
                    for phase, sel in ((0, ~swing), (1, swing)) if self.hist is not None \
                            else ():
                        self.hist[a][phase]._add_reference(which[sel], np.abs(rate[sel]),
                                                           np.abs(tau[sel]))
                    self._check_actuator(a, t, tau, rate)
            if self.design is None:                 # (no torques: the speed limit only)
                self._check_actuator(a, t, None, rate)
                continue
            self.rate[a].add(t, np.abs(rate), _stack(res, f"leg{{i}}_{a}{self.design}", L))
        self._check_joints(t, res)

    def _check_joints(self, t, res):
        L = self.n_legs
        for q, (lo, hi) in self.robot.limits.angles.items():
            v = _stack(res, f"leg{{i}}_{q}", L)
            mid = 0.5 * (lo + hi)
            v = v - 2 * np.pi * np.round((v - mid) / (2 * np.pi))
            excess = np.maximum(lo - v, v - hi)
            bound = np.where(v < mid, lo, hi) + 0 * v
            self.joint_checks[q].add(t, excess, v, bound, excess)

    def _check_actuator(self, a, t, tau, rate):
        al = self.robot.limits.actuators.get(a)
        if al is None:
            return
        # (tau None: no torques, and no torque limit among the checks; see __init__)
        at, ar = None if tau is None else np.abs(tau), np.abs(rate)
        one = np.ones_like(ar)
        for q, value, limit in (("peak_torque", at, al.peak_torque),
                                ("max_speed", ar, al.max_speed),
                                ("no_load_speed", ar, al.no_load_speed)):
            if f"{a}.{q}" in self.checks:
                L = limit[None] * one
                self.checks[f"{a}.{q}"].add(t, value / L, value, L, value - L)
        if f"{a}.dc_line" in self.checks:
            s = at / al.stall_torque + ar / al.no_load_speed
            # the torque the motor line allows at this speed (none from the no-load speed on,
            # where the motor cannot turn at all: trust 9, the line's negative torque had been
            # shown as the limit), and the demand; the speed kept for the words (limit_text)
            allowed = al.stall_torque * np.maximum(1 - ar / al.no_load_speed, 0.0)
            self.checks[f"{a}.dc_line"].add(t, s, at, allowed, at - allowed, extra={
                "speed_rad_s": ar, "no_load_speed_rad_s": al.no_load_speed[None] * one})

    # -- results ----------------------------------------------------------------------------
    def _rollup(self, a, m, legs):
        """R of the module docstring over the legs (0-based indices)."""
        acc, rate = self.acc[a][m], self.rate[a]
        legs = np.asarray(legs)

        def pick(peak):
            k = legs[int(np.argmax(peak.value[legs]))]
            return k, float(peak.value[k]), float(peak.time[k]), float(peak.other[k])

        kt, vt, tt, rt = pick(acc.tau)
        kp, vp, tp, _ = pick(acc.power)
        rms = acc.rms
        kr_rms = legs[int(np.argmax(rms[legs]))]
        k_rate, v_rate, t_rate, _ = pick(rate)
        # the torque (this mode) at the peak rate sample is recorded for the design mode only
        tau_at_rate = float(rate.other[k_rate]) if m == self.design else None
        return {"peak_abs_torque_Nm": vt, "peak_torque_leg": int(kt) + 1, "peak_torque_time_s": tt,
                "rate_at_peak_torque_rad_s": rt,
                "rms_torque_Nm": float(rms[kr_rms]), "rms_torque_leg": int(kr_rms) + 1,
                "peak_abs_rate_rad_s": v_rate, "peak_rate_leg": int(k_rate) + 1,
                "peak_rate_time_s": t_rate, "torque_at_peak_rate_Nm": tau_at_rate,
                "peak_mechanical_power_W": vp, "peak_power_leg": int(kp) + 1,
                "peak_power_time_s": tp,
                "positive_work_J": float(acc.w_pos[legs].sum()),
                "negative_work_J": float(acc.w_neg[legs].sum())}

    def by_type(self) -> dict:
        long = np.flatnonzero(self.robot.long)
        short = np.flatnonzero(~self.robot.long)
        out = {}
        for a in ACTUATORS:
            def scope(legs):
                return {"legs": [int(i) + 1 for i in legs],
                        **{_MODE_NAME[m]: self._rollup(a, m, legs) for m in self.modes}}
            out[a] = {
                "all": scope(np.arange(self.n_legs)),
                "sets": {"long": scope(long), "short": scope(short)},
                "legs": {f"leg{i + 1}": {"set": "long" if self.robot.long[i] else "short",
                                         **{_MODE_NAME[m]: self._rollup(a, m, [i])
                                            for m in self.modes}}
                         for i in range(self.n_legs)},
            }
        return out

    def energy(self) -> dict:
        m_total = self.robot.total_mass
        out = {"distance_m": self.distance, "total_mass_kg": m_total,
               "gravity_m_s2": self.gravity}
        for m in self.modes:
            e = float(sum(self.acc[a][m].w_pos.sum() for a in ACTUATORS))
            neg = float(sum(self.acc[a][m].w_neg.sum() for a in ACTUATORS))
            denom = m_total * self.gravity * self.distance
            out[_MODE_NAME[m]] = {"positive_work_J": e, "negative_work_J": neg,
                                  "cost_of_transport": e / denom if denom > 0 else None}
        return out

    def _finish_rms_checks(self):
        for a, al in self.robot.limits.actuators.items():
            c = self.checks.get(f"{a}.rms_torque")
            if c is None or c.worst_at is not None:
                continue
            rms = self.acc[a][self.design].rms[None]
            L = al.rms_torque[None]
            c.add(None, rms / L, rms, L, rms - L)

    def feasibility(self) -> dict:
        self._finish_rms_checks()
        out = {}
        mode = _MODE_NAME.get(self.design, "kinematic only")
        for name, checks, key in (("actuator_limits", self.checks, "limit_name"),
                                  ("joint_limits", self.joint_checks, "angle")):
            entries = {k: c.entry() for k, c in checks.items()}
            entries = {k: e for k, e in entries.items() if e is not None}
            if not checks:
                continue
            if not entries:                # limits given, nothing to compare (no samples)
                out[name] = {"pass": True, "worst": None, "time_s": None, "leg": None,
                             "first_failure_s": None, "checks": {}}
                continue
            # the worst: the largest ratio (actuators; only ratios are comparable) or excess
            wk = max(entries, key=lambda k: entries[k]["worst"])
            failing = [k for k, e in entries.items() if not e["pass"]]
            timed = [k for k in failing if entries[k]["first_failure_s"] is not None]
            fk = min(timed, key=lambda k: entries[k]["first_failure_s"]) if timed else \
                (failing[0] if failing else None)
            w = entries[wk]
            out[name] = {"pass": not failing, "worst": w["worst"], "time_s": w["time_s"],
                         "leg": w["leg"], key: wk,
                         "first_failure_s": None if fk is None else
                         entries[fk]["first_failure_s"],
                         "first_failure": None if fk is None else
                         {key: fk, **entries[fk]["first_failure"]},
                         "checks": entries}
            if name == "actuator_limits":
                out[name]["mode"] = mode
        return out

    def summary(self) -> dict:
        out = {"actuators_by_type": self.by_type(), "energy": self.energy()}
        f = self.feasibility()
        if f:
            out["feasibility"] = f
        return out

    def warnings(self) -> list:
        out = []
        for name, checks in (("actuator", self.checks), ("joint", self.joint_checks)):
            for k, c in checks.items():
                e = c.entry()
                if e is None or e["pass"]:
                    continue
                ff = e["first_failure"]
                when = "over the run" if ff["time_s"] is None else f"first at t = " \
                    f"{ff['time_s']:.4f} s"
                worst = "" if e["time_s"] is None else f" at t = {e['time_s']:.4f} s"
                # the first failure and the worst, each as its value, its limit and by how much
                # (the worst was its value alone, next to the first's excess: read as one)
                out.append(f"{name} limit {k} exceeded {when} on leg {ff['leg']}: "
                           f"{limit_text(ff, e['unit'])}; worst "
                           f"{limit_text(e, '')}{worst} on leg {e['leg']}")
        return out

    # -- files ------------------------------------------------------------------------------
    def rows(self):
        """The rows of ``actuators.csv`` (dicts)."""
        rows = []
        for a, t in self.by_type().items():
            scopes = [("all", t["all"]), ("long", t["sets"]["long"]),
                      ("short", t["sets"]["short"])] + [(k, {"legs": [int(k[3:])], **v})
                                                        for k, v in t["legs"].items()]
            for name, s in scopes:
                for m in self.modes:
                    rows.append({"actuator": a, "scope": name,
                                 "legs": " ".join(map(str, s["legs"])),
                                 "mode": _MODE_NAME[m], **s[_MODE_NAME[m]]})
        return rows

    def write_csv(self, path: Path):
        rows = self.rows()
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, ["actuator", "scope", "legs", "mode", *ROLLUP_KEYS])
            w.writeheader()
            for r in rows:
                w.writerow({k: ("" if v is None else v) for k, v in r.items()})

    def figures(self) -> dict:
        """The torque–speed figures by file name (matplotlib Figures, to inspect), each a new
        Figure (:meth:`figure_painters`)."""
        return {name: paint() for name, paint in self.figure_painters().items()}

    def figure_painters(self) -> dict:
        """The torque–speed figures to draw, by file name: ``painter(into=fig)`` draws one
        (:func:`torque_speed_figure`), into the last one's Figure — its axes and colorbars,
        which keep their ticks (issue 12: making the ticks was about half of these figures'
        time).  Drawn by ``figures.paint_painters``; the run hands them to the figure processes
        (``figures.start_figures``), the histograms being complete; the same pixels as the
        figures of :meth:`figures` saved by ``figures.save_figures`` (tests/test_actuators.py)."""
        if self.hist is None:
            raise ValueError("no torque–speed figures: this collector was made with "
                             "histograms=False")
        title = f"{self.scenario_name}, solver {self.solver}, {_MODE_NAME[self.design]}"
        return {f"torque_speed_{a}.png": functools.partial(torque_speed_figure, a, self.hist[a],
                                                           self.robot, title)
                for a in ACTUATORS}

    def finish(self, folder: Path, plots=True) -> list:
        """Write ``actuators.csv`` into the run folder and, with ``plots``, the figures
        (:meth:`figure_painters`) into ``figures/``, in this process. Returns the figure names
        written.  (``octopod run`` draws the figures with the others: ``plots=False`` here.)"""
        self.write_csv(Path(folder) / "actuators.csv")
        if not plots:
            return []
        from .figures import paint_painters
        return paint_painters(self.figure_painters(), Path(folder) / "figures")


def torque_speed_figure(actuator: str, hists, robot: Robot, title: str = "", into=None):
    """Operating points of one actuator type in the (|θ̇|, |τ|) plane: a 2×2 grid, rows the long
    and short legs, columns stance (blue) and swing (orange); colour: the number of samples in
    each bin (log scale) over every sample of every leg of the set; the envelope of the robot
    file's limits, if any: peak torque (red, horizontal), max speed (blue, vertical), the DC-motor
    line from stall torque to no-load speed (black, dashed) and the RMS torque (red, dotted: a
    continuous rating, not a per-sample bound).  ``hists``: the (stance, swing)
    :class:`GrowingHistogram` (series long, short).  The torque axis is shared and covers the
    envelope; each column has its own speed axis (stance rates are an order of magnitude below
    swing rates): the swing column's covers the envelope, the stance column's only its data
    (the envelope's speed limits may lie beyond it).
    ``into``: a figure this function made before, emptied and drawn into instead of a new one
    (its axes and colorbars kept)."""
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    from .figures import title_size
    k = actuator[3:]
    if into is not None and [h.edges() is None for h in hists] != \
            [cb is None for cb in into._octopod_colorbars]:
        into = None         # a colorbar to add or to take away: a new figure
    if into is None:
        fig = Figure(figsize=(11, 8))
        fig.subplots_adjust(left=0.08, right=0.88, bottom=0.08, top=0.87, hspace=0.3,
                            wspace=0.2)
        axes = fig.subplots(2, 2, sharex="col", sharey=True)
        fig._octopod_colorbars = [None, None]
    else:
        fig = into
        axes = np.array(fig.axes[:4]).reshape(2, 2)
        for ax in axes.ravel():
            for artist in [*ax.lines, *ax.images]:
                artist.remove()
            if ax.get_legend() is not None:
                ax.get_legend().remove()
    colorbars = fig._octopod_colorbars
    text = f"τ{k}: torque–speed operating points (samples per bin)\n{title}"
    fig.suptitle(text, fontsize=title_size(text, fig, "large"))
    vmax = max(max(int(h.counts.max()) for h in hists), 1)
    norm = LogNorm(0.3, vmax)            # a single sample still shows in colour
    al = robot.limits.actuators.get(actuator)
    xmax, ymax = [0.0, 0.0], 0.0
    for p, (phase, cmap) in enumerate((("stance", "Blues"), ("swing", "Oranges"))):
        h = hists[p]
        edges = h.edges()
        image = None
        for s, kind in enumerate(("long", "short")):
            legs = [i + 1 for i in range(robot.n_legs) if robot.long[i] == (kind == "long")]
            ax = axes[s, p]
            c = h.counts[s]
            if edges is not None:
                image = ax.imshow(np.ma.masked_equal(c.T, 0), origin="lower", aspect="auto",
                                  interpolation="nearest", cmap=cmap, norm=norm,
                                  extent=(0, edges[0][-1], 0, edges[1][-1]))
                nz = np.argwhere(c > 0)
                if len(nz):
                    xmax[p] = max(xmax[p], edges[0][nz[:, 0].max() + 1])
                    ymax = max(ymax, edges[1][nz[:, 1].max() + 1])
            if al is not None:
                i = legs[0] - 1
                env = {q: float(al.get(q)[i]) for q in ("peak_torque", "rms_torque",
                                                        "max_speed", "stall_torque",
                                                        "no_load_speed")}
                _envelope(ax, env)
                if p == 1:       # stance speeds stay small: that column's range is its data's
                    xmax[p] = max([xmax[p]] + [1.05 * env[q] for q in ("max_speed",
                                                                       "no_load_speed")
                                               if math.isfinite(env[q])])
                ymax = max([ymax] + [1.05 * env[q] for q in ("peak_torque", "stall_torque",
                                                             "rms_torque")
                                     if math.isfinite(env[q])])
                if s == 0 and p == 0:
                    ax.legend(fontsize="small", loc="upper right")
            ax.set_title(f"{kind} legs {', '.join(map(str, legs))}: {phase} "
                         f"({int(c.sum())} samples)")
            ax.grid(True, alpha=0.3)
            if s == 1:
                ax.set_xlabel(f"|dθ{k}/dt| [rad/s]")
            if p == 0:
                ax.set_ylabel(f"|τ{k}| [N·m]")
        if image is not None and colorbars[p] is None:
            colorbars[p] = fig.colorbar(image, ax=list(axes[:, p]),
                                        label=f"samples per bin ({phase})", fraction=0.05,
                                        pad=0.02)
        elif image is not None:
            colorbars[p].update_normal(image)
        axes[0, p].set_xlim(0, xmax[p] or 1.0)
    axes[0, 0].set_ylim(0, ymax or 1.0)
    return fig


def _envelope(ax, env):
    if math.isfinite(env["peak_torque"]):
        ax.axhline(env["peak_torque"], color="r", linewidth=1.2, label="peak torque")
    if math.isfinite(env["rms_torque"]):
        ax.axhline(env["rms_torque"], color="r", linestyle=":", linewidth=1.2,
                   label="RMS (continuous) torque")
    if math.isfinite(env["max_speed"]):
        ax.axvline(env["max_speed"], color="b", linewidth=1.2, label="max speed")
    if math.isfinite(env["stall_torque"]):
        ax.plot([0.0, env["no_load_speed"]], [env["stall_torque"], 0.0], color="k",
                linestyle="--", linewidth=1.2, label="DC motor line")


def format_table(summary: dict) -> str:
    """The short requirement table printed at the end of ``octopod run``."""
    by = summary.get("actuators_by_type")
    if not by:
        return ""
    mode = "dynamic" if "dynamic" in by["tau2"]["all"] else "static"
    lines = [f"actuator requirements ({mode}; per set of legs: peaks and RMS of its worst leg, "
             "work summed over its legs):",
             f"  {'':6} {'':5} {'peak |τ|':>8} {'':>3} {'at t':>7} {'RMS τ':>7} {'|dθ/dt|':>9} "
             f"{'peak |P|':>8} {'W+':>8} {'W−':>8}",
             f"  {'':6} {'set':5} {'N·m':>8} {'leg':>3} {'s':>7} {'N·m':>7} {'rad/s':>9} "
             f"{'W':>8} {'J':>8} {'J':>8}"]
    for a, t in by.items():
        for kind in ("long", "short"):
            r = t["sets"][kind][mode]
            lines.append(f"  {a:6} {kind:5} {r['peak_abs_torque_Nm']:8.3f} "
                         f"{r['peak_torque_leg']:3d} {r['peak_torque_time_s']:7.2f} "
                         f"{r['rms_torque_Nm']:7.3f} {r['peak_abs_rate_rad_s']:9.3f} "
                         f"{r['peak_mechanical_power_W']:8.3f} {r['positive_work_J']:8.2f} "
                         f"{r['negative_work_J']:8.2f}")
    e = summary.get("energy", {}).get(mode)
    if e:
        cot = "n/a" if e["cost_of_transport"] is None else f"{e['cost_of_transport']:.4g}"
        lines.append(f"  total positive mechanical work {e['positive_work_J']:.2f} J over "
                     f"{summary['energy']['distance_m']:.3f} m; mechanical cost of transport "
                     f"E/(m g d) = {cot}")
    for name in ("actuator_limits", "joint_limits"):
        f = summary.get("feasibility", {}).get(name)
        if f:
            lines.append(f"  {name.replace('_', ' ')}: {'pass' if f['pass'] else 'FAIL'}")
    return "\n".join(lines)
