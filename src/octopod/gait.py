"""The gait, footholds and swing paths (``trajectory.md``, "Gait", "Swing trajectory").

A cycle (one step) is a sequence of phases, one per group of ``gait.order``: in phase k the legs
of group k swing together and every other foot is on the ground.  The default is the thesis' wave
gait, four groups of one leg per module, so six of the eight feet are on the ground at every
sample; any partition of the legs into groups is allowed as long as every module keeps at least
two feet down (:func:`check_order`).  A leg's swing lasts one phase; it lands on the surface below
its neutral position evaluated at the module pose of mid-stance, so that the stance is centred on
it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .path import Surface, quintic

__all__ = ["GaitSettings", "Gait", "plan_gait", "feet_motion", "check_order", "MIN_FEET_DOWN"]

#: the fewest feet a module may keep on the ground: the spherical joint carries no moment, so a
#: module's moment balance about it needs at least two feet (one foot leaves the system without
#: full row rank at every sample)
MIN_FEET_DOWN = 2
#: a chord shorter than this [m] has no direction (the foot lands where it lifted)
CHORD_EPS = 1e-12
#: a swing foot deeper than this [m] below the surface is a warning ...
CLEARANCE_TOL = 1e-9
#: ... away from the ends of the swing (u within this of 0 or 1), where it touches by design
SWING_END_TOL = 1e-6


@dataclass(frozen=True)
class GaitSettings:
    """The [gait] table of a scenario (defaults: data/default_scenario.toml)."""
    timing: str                         # "distance" or "time"
    stride: float                       # m of master-module travel per step (distance timing)
    period: float                       # s per step (time timing)
    order: tuple                        # groups of legs (1-based) that swing together, in turn
    swing_height: float                 # m
    swing_inclination: float            # rad


@dataclass
class Gait:
    """Phase boundaries and, per leg, its footholds and swing phases."""
    phase_times: np.ndarray             # (n_phases + 1,)
    swing_phase: np.ndarray             # (L,) index 0..n_groups-1 of the phase each leg swings in
    footholds: list                     # per leg: (m_i + 1, 3) footholds, the first at t = 0
    swings: list                        # per leg: (m_i,) phase numbers of its swings
    warnings: list = field(default_factory=list)
    n_groups: int = None                # phases per cycle (groups of gait.order; default: from
                                        # swing_phase, the last group's index + 1)
    #: what feet_motion derives from the footholds and swings, the same for every chunk of a run
    #: (issue 12): built on first use, per surface and swing inclination
    _tables: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.n_groups is None:
            self.n_groups = int(np.max(self.swing_phase)) + 1

    @property
    def n_phases(self):
        return len(self.phase_times) - 1

    @property
    def n_legs(self):
        return len(self.swing_phase)

    def events(self):
        """Per leg, the (lift-off, touchdown) times of its swings."""
        T = self.phase_times
        return {leg + 1: [(float(T[k]), float(T[k + 1])) for k in self.swings[leg]]
                for leg in range(self.n_legs)}


def check_order(order, module_of_leg):
    """Why ``order`` (groups of 1-based legs) is not a valid gait, or None: every leg swings
    exactly once per cycle, and every module keeps at least :data:`MIN_FEET_DOWN` feet on the
    ground in every phase."""
    module_of_leg = np.asarray(module_of_leg)
    n_legs = len(module_of_leg)
    if not (isinstance(order, (list, tuple)) and order and all(
            isinstance(g, (list, tuple)) and g and all(
                isinstance(x, int) and not isinstance(x, bool) for x in g) for g in order)):
        return ("expected a list of groups of legs that swing together, e.g. [[3, 7], [1, 5], "
                "[4, 8], [2, 6]]")
    if sorted(x for g in order for x in g) != list(range(1, n_legs + 1)):
        return f"every leg exactly once (legs 1-{n_legs})"
    feet = np.bincount(module_of_leg)
    for k, g in enumerate(order):
        down = feet - np.bincount(module_of_leg[np.asarray(g) - 1], minlength=len(feet))
        if down.min() < MIN_FEET_DOWN:
            j = int(np.argmin(down))
            return (f"group {k + 1} {list(g)} leaves module {j + 1} on {int(down[j])} feet; every "
                    f"module needs at least {MIN_FEET_DOWN} on the ground (the spherical joint "
                    "carries no moment)")
    return None


def phase_times(settings: GaitSettings, timing, duration: float) -> np.ndarray:
    """Phase boundaries: an integer number of phases, each 1/G of a stride of master travel
    (distance timing) or of a period (time timing), G the number of groups of ``gait.order`` (4
    by default: a quarter), adjusted to fit the run."""
    groups = len(settings.order)
    if settings.timing == "distance":
        n = max(1, int(round(_phase_count(timing.length, settings.stride, groups, "gait.stride",
                                          f"the path's {timing.length:.6g} m"))))
        return timing.time_of_distance(np.arange(n + 1) * timing.length / n)
    n = max(1, int(round(_phase_count(duration, settings.period, groups, "gait.period",
                                      f"path.duration {duration:g} s"))))
    return np.arange(n + 1) * duration / n


def _phase_count(total, step, groups, key, what):
    """total / (step / groups), checked against limits.MAX_PHASES before anything is
    allocated."""
    from .errors import ScenarioError
    from .limits import MAX_PHASES
    phase = step / groups
    count = total / phase if phase > 0 else float("inf")
    if not count <= MAX_PHASES:
        raise ScenarioError(f"{what} in phases of 1/{groups} of {step:g} is {count:.3g} gait "
                            "phases, "
                            f"more than the limit of {MAX_PHASES}: increase {key}",
                            key=key, value=step)
    return count


def plan_gait(settings: GaitSettings, robot, surface: Surface, timing, duration: float,
              poses_at) -> Gait:
    """Footholds and swing phases of every leg. ``poses_at(t)`` gives module positions (n, 2, 3)
    and orientations (n, 2, 3, 3) at any times."""
    T = phase_times(settings, timing, duration)
    n = len(T) - 1
    groups = len(settings.order)
    swing_phase = np.zeros(robot.n_legs, int)
    for k, group in enumerate(settings.order):
        for leg in group:
            swing_phase[leg - 1] = k
    # mid-stance: the swing lasts one phase, the stance the other G − 1 (2.5 phases after
    # lift-off with the default four groups)
    mid_stance = 1 + (groups - 1) / 2
    # the pose at "phase coordinate" κ (κ = k at T_k), for mid-stance footholds
    def time_at(kappa):
        kappa = np.clip(kappa, 0, n)
        k = np.minimum(np.floor(kappa).astype(int), n - 1)
        frac = kappa - k
        if settings.timing == "distance":
            s0 = timing.profile(T[k])[0]
            s1 = timing.profile(T[k + 1])[0]
            return timing.time_of_distance(s0 + frac * (s1 - s0))
        return T[k] + frac * (T[k + 1] - T[k])

    def neutral_foothold(legs, times):
        p, R = poses_at(times)
        j = robot.module_of_leg[legs]
        idx = np.arange(len(times))
        W = p[idx, j] + np.einsum("nij,nj->ni", R[idx, j], robot.neutral[legs])
        return surface.project(W)

    # every leg's first foothold (t = 0) and landings in one batch: the module poses once for
    # the run's footholds instead of twice per leg (issue 12)
    swings = [np.arange(swing_phase[leg], n, groups) for leg in range(robot.n_legs)]
    legs = np.concatenate([np.full(1 + len(ks), leg) for leg, ks in enumerate(swings)])
    times = np.concatenate([np.r_[0.0, time_at(ks + mid_stance) if len(ks) else []]
                            for ks in swings])
    footholds = np.split(neutral_foothold(legs, times),
                         np.cumsum([1 + len(ks) for ks in swings])[:-1])
    return Gait(phase_times=T, swing_phase=swing_phase, footholds=footholds, swings=swings,
                n_groups=groups)


def _lift_direction(surface: Surface, P0, P1, inclination):
    """ê: the normal at the chord's midpoint, made perpendicular to the chord, rotated about the
    chord by the swing-plane inclination (trajectory.md)."""
    chord = P1 - P0
    length = np.linalg.norm(chord, axis=-1, keepdims=True)
    n = surface.normal(0.5 * (P0 + P1))
    c = np.where(length > CHORD_EPS, chord / np.where(length > CHORD_EPS, length, 1.0), 0.0)
    e = n - np.einsum("ni,ni->n", n, c)[:, None] * c
    e = e / np.linalg.norm(e, axis=-1, keepdims=True)
    return np.cos(inclination) * e + np.sin(inclination) * np.cross(c, e)


def _phase_scaling(gait: Gait, t):
    """Per sample: its phase k, the quintic scaling u(t) over the phase with u̇, ü, and the
    swing height's profile w = 4 u (1 − u) with ẇ, ẅ."""
    T = gait.phase_times
    k = np.clip(np.searchsorted(T, t, side="right") - 1, 0, gait.n_phases - 1)
    dt = T[k + 1] - T[k]
    tau = np.clip((t - T[k]) / dt, 0.0, 1.0)
    u, ud, udd = quintic(tau)
    ud, udd = ud / dt, udd / dt ** 2
    w, wd, wdd = 4 * u * (1 - u), 4 * ud * (1 - 2 * u), 4 * (udd * (1 - 2 * u) - 2 * ud * ud)
    return k, (u, ud, udd), (w, wd, wdd)


def feet_motion_reference(gait: Gait, settings: GaitSettings, surface: Surface, t,
                          warnings=None):
    """Feet positions, velocities, accelerations (N, 8, 3) and contact flags (N, 8) at times t:
    the obvious version, leg by leg, everything derived from the footholds anew (the reference
    of :func:`feet_motion`).

    Stance feet stand still; a swing foot follows P(u) = P0 + u (P1 − P0) + 4 h_s u (1 − u) ê with
    u(t) the quintic rest-to-rest scaling over its phase.  A swing foot below the surface is a
    warning appended to the list ``warnings`` (if given; the gait itself is not changed).
    """
    t = np.asarray(t, float)
    k, (u, ud, udd), (w, wd, wdd) = _phase_scaling(gait, t)
    N, L = len(t), gait.n_legs
    feet, feet_d, feet_dd = np.zeros((N, L, 3)), np.zeros((N, L, 3)), np.zeros((N, L, 3))
    contact = np.ones((N, L), bool)
    h = settings.swing_height
    for leg in range(L):
        F, ks = gait.footholds[leg], gait.swings[leg]
        # index of the swing that is under way or last completed, per sample
        j = np.searchsorted(ks, k, side="right") - 1           # swings started at or before k
        in_swing = (j >= 0) & (ks[np.maximum(j, 0)] == k) if len(ks) else np.zeros(N, bool)
        done = np.where(in_swing, j, j + 1)                     # footholds already reached
        feet[:, leg] = F[done]
        contact[:, leg] = ~in_swing
        if not len(ks):
            continue
        P0, P1 = F[:-1], F[1:]
        E = _lift_direction(surface, P0, P1, settings.swing_inclination)
        s = np.flatnonzero(in_swing)
        js = j[s]
        chord = P1[js] - P0[js]
        feet[s, leg] = P0[js] + u[s, None] * chord + h * w[s, None] * E[js]
        feet_d[s, leg] = ud[s, None] * chord + h * wd[s, None] * E[js]
        feet_dd[s, leg] = udd[s, None] * chord + h * wdd[s, None] * E[js]
        # clearance: the swing foot stays on the robot's side of the surface
        if len(s):
            f = surface.value(feet[s, leg]) * surface.side
            g = np.linalg.norm(surface.gradient(feet[s, leg]), axis=-1)
            depth = -f / g
            inside = ((depth > CLEARANCE_TOL) & (u[s] > SWING_END_TOL)
                      & (u[s] < 1 - SWING_END_TOL))
            if inside.any():
                m = int(np.argmax(np.where(inside, depth, -np.inf)))
                if warnings is not None:
                    warnings.append(
                        f"leg {leg + 1}: swing foot {depth[m] * 1e3:.2f} mm below the surface "
                        f"at t = {t[s][m]:.3f} s (raise gait.swing_height)")
    return feet, feet_d, feet_dd, contact


@dataclass(frozen=True)
class _FeetTables:
    """Per phase and leg, what :func:`feet_motion` needs from the gait (the same for a whole run):
    the foothold a stance foot stands on and, for a swing, its index into the swings' arrays."""
    footholds: np.ndarray       # (M, 3) every leg's footholds, leg after leg
    stand: np.ndarray           # (n_phases, L) row of ``footholds`` a foot not swinging is on
    swinging: np.ndarray        # (n_phases, L) bool: the leg swings in that phase
    swing: np.ndarray           # (n_phases, L) index into start/chord/lift (where swinging)
    start: np.ndarray           # (S, 3) P0 of every swing
    chord: np.ndarray           # (S, 3) P1 − P0
    lift: np.ndarray            # (S, 3) ê (_lift_direction)


def _feet_tables(gait: Gait, surface: Surface, inclination: float) -> _FeetTables:
    key = (surface, float(inclination), gait.n_phases, gait.n_legs)
    got = gait._tables.get(key)
    if got is not None and _same_arrays(got[0], gait.footholds) and \
            _same_arrays(got[1], gait.swings):
        return got[2]
    n, L = gait.n_phases, gait.n_legs
    k = np.arange(n)
    stand, swinging, swing = np.zeros((n, L), int), np.zeros((n, L), bool), np.zeros((n, L), int)
    start, chord, lift = [], [], []
    base = nswing = 0
    for leg in range(L):                # as feet_motion_reference, for every phase at once
        F, ks = gait.footholds[leg], gait.swings[leg]
        j = np.searchsorted(ks, k, side="right") - 1
        in_swing = (j >= 0) & (ks[np.maximum(j, 0)] == k) if len(ks) else np.zeros(n, bool)
        stand[:, leg] = base + np.where(in_swing, j, j + 1)
        swinging[:, leg] = in_swing
        swing[:, leg] = nswing + np.maximum(j, 0)
        if len(ks):
            P0, P1 = F[:-1], F[1:]
            start.append(P0)
            chord.append(P1 - P0)
            lift.append(_lift_direction(surface, P0, P1, inclination))
        base += len(F)
        nswing += len(ks)
    cat = lambda a: np.concatenate(a) if a else np.zeros((0, 3))  # noqa: E731
    tables = _FeetTables(np.concatenate(gait.footholds), stand, swinging, swing, cat(start),
                         cat(chord), cat(lift))
    # copies: a gait changed in place (its lists or their arrays) does not match them
    gait._tables[key] = ([np.array(F) for F in gait.footholds],
                         [np.array(k) for k in gait.swings], tables)
    return tables


def _same_arrays(kept, now) -> bool:
    return len(kept) == len(now) and all(np.array_equal(a, b) for a, b in zip(kept, now))


def feet_motion(gait: Gait, settings: GaitSettings, surface: Surface, t, warnings=None):
    """Feet positions, velocities, accelerations (N, 8, 3) and contact flags (N, 8) at times t.

    Stance feet stand still; a swing foot follows P(u) = P0 + u (P1 − P0) + 4 h_s u (1 − u) ê with
    u(t) the quintic rest-to-rest scaling over its phase.  A swing foot below the surface is a
    warning appended to the list ``warnings`` (if given; the gait itself is not changed).

    The same arithmetic as :func:`feet_motion_reference`, for all legs at once, from tables of
    the gait built once per run (:func:`_feet_tables`; tests/test_path_fast.py).
    """
    t = np.asarray(t, float)
    k, (u, ud, udd), (w, wd, wdd) = _phase_scaling(gait, t)
    tab = _feet_tables(gait, surface, settings.swing_inclination)
    N, L = len(t), gait.n_legs
    feet = tab.footholds[tab.stand[k]]
    feet_d, feet_dd = np.zeros((N, L, 3)), np.zeros((N, L, 3))
    in_swing = tab.swinging[k]
    contact = ~in_swing
    s, leg = np.nonzero(in_swing)            # sample by sample, legs in order within a sample
    if not len(s):
        return feet, feet_d, feet_dd, contact
    h = settings.swing_height
    js = tab.swing[k[s], leg]
    chord, E = tab.chord[js], tab.lift[js]
    P = tab.start[js] + u[s, None] * chord + h * w[s, None] * E
    feet[s, leg] = P
    feet_d[s, leg] = ud[s, None] * chord + h * wd[s, None] * E
    feet_dd[s, leg] = udd[s, None] * chord + h * wdd[s, None] * E
    # clearance: the swing foot stays on the robot's side of the surface
    f = surface.value(P) * surface.side
    grad = [surface.f.diff(v).value_at(P[:, 0], P[:, 1], P[:, 2]) for v in "xyz"]
    g = np.sqrt(grad[0] * grad[0] + grad[1] * grad[1] + grad[2] * grad[2])
    depth = -f / g
    us = u[s]
    inside = (depth > CLEARANCE_TOL) & (us > SWING_END_TOL) & (us < 1 - SWING_END_TOL)
    if inside.any() and warnings is not None:
        ts = t[s]
        for one in np.unique(leg[inside]):   # the legs in order, as the reference warns
            mine = leg == one
            m = int(np.argmax(np.where(inside[mine], depth[mine], -np.inf)))
            warnings.append(f"leg {one + 1}: swing foot {depth[mine][m] * 1e3:.2f} mm below the "
                            f"surface at t = {ts[mine][m]:.3f} s (raise gait.swing_height)")
    return feet, feet_d, feet_dd, contact
