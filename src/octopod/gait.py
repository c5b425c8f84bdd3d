"""The four-phase gait, footholds and swing paths (``trajectory.md``, "Gait", "Swing trajectory").

One leg of each module is in the air in every phase, so six of the eight feet are on the ground
at every sample.  A leg's swing lasts one phase; it lands on the surface below its neutral
position evaluated at the module pose of mid-stance, so that the stance is centred on it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .path import Surface, quintic

__all__ = ["GaitSettings", "Gait", "plan_gait", "feet_motion"]


@dataclass(frozen=True)
class GaitSettings:
    """The [gait] table of a scenario (defaults: data/default_scenario.toml)."""
    timing: str                         # "distance" or "time"
    stride: float                       # m of master-module travel per step (distance timing)
    period: float                       # s per step (time timing)
    order: tuple                        # four (leg of module 1, leg of module 2) pairs
    swing_height: float                 # m
    swing_inclination: float            # rad


@dataclass
class Gait:
    """Phase boundaries and, per leg, its footholds and swing phases."""
    phase_times: np.ndarray             # (n_phases + 1,)
    swing_phase: np.ndarray             # (8,) index 0..3 of the phase in which each leg swings
    footholds: list                     # per leg: (m_i + 1, 3) footholds, the first at t = 0
    swings: list                        # per leg: (m_i,) phase numbers of its swings
    warnings: list = field(default_factory=list)

    @property
    def n_phases(self):
        return len(self.phase_times) - 1

    def events(self):
        """Per leg, the (lift-off, touchdown) times of its swings."""
        T = self.phase_times
        return {leg + 1: [(float(T[k]), float(T[k + 1])) for k in self.swings[leg]]
                for leg in range(8)}


def phase_times(settings: GaitSettings, timing, duration: float) -> np.ndarray:
    """Phase boundaries: an integer number of phases, each a quarter stride of master travel
    (distance timing) or a quarter period (time timing), the quarter adjusted to fit the run."""
    if settings.timing == "distance":
        n = max(1, int(round(_phase_count(timing.length, settings.stride, "gait.stride",
                                          f"the path's {timing.length:.6g} m"))))
        return timing.time_of_distance(np.arange(n + 1) * timing.length / n)
    n = max(1, int(round(_phase_count(duration, settings.period, "gait.period",
                                      f"path.duration {duration:g} s"))))
    return np.arange(n + 1) * duration / n


def _phase_count(total, step, key, what):
    """total / (step / 4), checked against limits.MAX_PHASES before anything is allocated."""
    from .errors import ScenarioError
    from .limits import MAX_PHASES
    quarter = step / 4
    count = total / quarter if quarter > 0 else float("inf")
    if not count <= MAX_PHASES:
        raise ScenarioError(f"{what} in quarter steps of {step:g} is {count:.3g} gait phases, "
                            f"more than the limit of {MAX_PHASES}: increase {key}",
                            key=key, value=step)
    return count


def plan_gait(settings: GaitSettings, robot, surface: Surface, timing, duration: float,
              poses_at) -> Gait:
    """Footholds and swing phases of every leg. ``poses_at(t)`` gives module positions (n, 2, 3)
    and orientations (n, 2, 3, 3) at any times."""
    T = phase_times(settings, timing, duration)
    n = len(T) - 1
    swing_phase = np.zeros(8, int)
    for k, pair in enumerate(settings.order):
        for leg in pair:
            swing_phase[leg - 1] = k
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

    footholds, swings = [], []
    for leg in range(8):
        ks = np.arange(swing_phase[leg], n, 4)
        first = neutral_foothold(np.array([leg]), np.array([0.0]))
        land = neutral_foothold(np.full(len(ks), leg), time_at(ks + 2.5)) if len(ks) else \
            np.zeros((0, 3))
        footholds.append(np.concatenate([first, land]))
        swings.append(ks)
    return Gait(phase_times=T, swing_phase=swing_phase, footholds=footholds, swings=swings)


def _lift_direction(surface: Surface, P0, P1, inclination):
    """ê: the normal at the chord's midpoint, made perpendicular to the chord, rotated about the
    chord by the swing-plane inclination (trajectory.md)."""
    chord = P1 - P0
    length = np.linalg.norm(chord, axis=-1, keepdims=True)
    n = surface.normal(0.5 * (P0 + P1))
    c = np.where(length > 1e-12, chord / np.where(length > 1e-12, length, 1.0), 0.0)
    e = n - np.einsum("ni,ni->n", n, c)[:, None] * c
    e = e / np.linalg.norm(e, axis=-1, keepdims=True)
    return np.cos(inclination) * e + np.sin(inclination) * np.cross(c, e)


def feet_motion(gait: Gait, settings: GaitSettings, surface: Surface, t):
    """Feet positions, velocities, accelerations (N, 8, 3) and contact flags (N, 8) at times t.

    Stance feet stand still; a swing foot follows P(u) = P0 + u (P1 − P0) + 4 h_s u (1 − u) ê with
    u(t) the quintic rest-to-rest scaling over its phase.
    """
    t = np.asarray(t, float)
    T = gait.phase_times
    n = gait.n_phases
    k = np.clip(np.searchsorted(T, t, side="right") - 1, 0, n - 1)
    dt = T[k + 1] - T[k]
    tau = np.clip((t - T[k]) / dt, 0.0, 1.0)
    u, ud, udd = quintic(tau)
    ud, udd = ud / dt, udd / dt ** 2
    w, wd, wdd = 4 * u * (1 - u), 4 * ud * (1 - 2 * u), 4 * (udd * (1 - 2 * u) - 2 * ud * ud)
    N = len(t)
    feet, feet_d, feet_dd = np.zeros((N, 8, 3)), np.zeros((N, 8, 3)), np.zeros((N, 8, 3))
    contact = np.ones((N, 8), bool)
    h = settings.swing_height
    for leg in range(8):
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
            inside = (depth > 1e-9) & (u[s] > 1e-6) & (u[s] < 1 - 1e-6)
            if inside.any():
                m = int(np.argmax(np.where(inside, depth, -np.inf)))
                gait.warnings.append(
                    f"leg {leg + 1}: swing foot {depth[m] * 1e3:.2f} mm below the surface at "
                    f"t = {t[s][m]:.3f} s (raise gait.swing_height)")
    return feet, feet_d, feet_dd, contact
