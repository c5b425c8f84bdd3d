"""The errors octopod reports to its users (``interfaces.md``, "Command line").

:class:`InputError` and its subclasses are bad input: the command line prints the message alone and
exits with status 2.  Anything else is a bug and exits 1.
"""

from __future__ import annotations

import math

__all__ = ["one_line", "has_control", "InputError", "ModelError", "ScenarioError",
           "ExpressionError", "ReachError", "SingularityError", "PathError", "reach_hint",
           "Interrupted", "SIGNALS", "raise_lost_interrupt"]


class Interrupted(KeyboardInterrupt):
    """A signal (SIGINT, SIGTERM, SIGHUP) turned into an interruption of the main process by the
    command (``cli._on_signal``, issue 9); ``args[0]`` is the signal's number (the command's
    status is 128 + it)."""


#: the signals the command turned into an :class:`Interrupted` while it runs, in order (one
#: SIGTERM or SIGHUP at most: a second must not interrupt the cleanup); read after a fork
#: (:func:`raise_lost_interrupt`)
SIGNALS = []


def raise_lost_interrupt(seen: int):
    """Raise the :class:`Interrupted` of a signal received since ``len(SIGNALS)`` was ``seen``
    (call it right after a fork, with the count taken before it).  Code after a fork runs with
    such a signal only if its interruption was lost: a signal that arrives during ``fork``
    interrupts the first Python code to run after it, the fork's own at-fork callbacks
    (logging's lock release), where CPython reports an exception as unraisable and drops it
    (found under load: a Ctrl-C 0.3 s into a run was lost and the run went on to status 0)."""
    if len(SIGNALS) > seen:
        raise Interrupted(SIGNALS[seen])


class InputError(Exception):
    """Bad input: names the file, the key, the value and the reason (exit status 2)."""

    def __init__(self, reason: str, *, file=None, key=None, value=None):
        self.file, self.key, self.value, self.reason = file, key, value, reason
        parts = []
        if file is not None:
            parts.append(_printable(str(file)))
        if key is not None:
            parts.append(f"key '{key}'" if _printable(str(key)) == str(key) else f"key {key!r}")
        if value is not None:
            v = _one_line_repr(value)
            parts.append(f"value {v if len(v) < 80 else v[:77] + '...'}")
        head = ": ".join(parts[:1]) + (", " if len(parts) > 1 else "") + ", ".join(parts[1:])
        # one line whatever the reason holds (a control character shown escaped, as the
        # command line shows it: :func:`one_line`)
        super().__init__(one_line(f"{head}: {reason}" if parts else reason))

    def __reduce__(self):
        # pickles (from a worker process) as the same class with the same fields and message
        return (_rebuild, (type(self), self.args, dict(self.__dict__)))

    def naming(self, file):
        """This error, naming ``file`` when it names none yet (type and fields kept)."""
        if self.file is None and file is not None:
            self.file = file
            msg = str(self)
            sep = ", " if msg.startswith("key '") else ": "
            self.args = (f"{_printable(str(file))}{sep}{msg}",)
        return self


def _one_line_repr(value) -> str:
    """``repr(value)`` on one line: a repr that spans lines (a NumPy array's, one row a line;
    audit 7b) with each line break and the indentation after it as one space (a string's repr
    never spans lines: its own newlines are escaped)."""
    v = repr(value)
    return " ".join(v.split()) if "\n" in v or "\r" in v else v


def has_control(text: str) -> bool:
    """Whether ``text`` holds an ASCII control character (a newline, a tab, DEL ...): a name
    or path with one is refused (it would print over lines) or shown quoted."""
    return any(ord(c) < 32 or ord(c) == 127 for c in text)


def _printable(text):
    """A file name as the one-line message shows it: quoted if it holds control characters."""
    return repr(text) if has_control(text) else text


def one_line(text: str) -> str:
    """``text`` on one line: control characters (a newline in a key, a file name or an echoed
    expression) shown escaped, so that an error is always a single line."""
    return "".join(c if c.isprintable() or c == " " else repr(c)[1:-1] for c in text)


def _rebuild(cls, args, state):
    """An error of class ``cls`` with message ``args`` and attributes ``state``, without calling
    its ``__init__`` (whose arguments differ between the subclasses)."""
    e = Exception.__new__(cls)
    Exception.__init__(e, *args)
    e.__dict__.update(state)
    return e


class ModelError(InputError):
    """A robot file that does not describe a valid robot."""


class ScenarioError(InputError):
    """A scenario file that is not valid."""


class ExpressionError(ScenarioError):
    """A scenario expression that is not plain arithmetic."""


class PathError(ScenarioError):
    """A path that cannot be followed (off the surface, degenerate normal, no module-2 pose)."""


class ReachError(InputError):
    """A foot target that a leg cannot reach: names the leg, the sample and time, the sub-chain and
    the distance by which it is out of reach (kinematics.md)."""

    def __init__(self, reason, *, leg, sample, subchain, distance, time=None, file=None, key=None,
                 hint=None):
        self.leg, self.sample, self.subchain, self.distance, self.time = (
            leg, sample, subchain, distance, time)
        self.why = reason
        when = f"sample {sample}" + (f" (t = {time:.4f} s)" if time is not None else "")
        mm = distance * 1e3
        by = f"{mm:.3f}" if abs(mm) < 1e6 else f"{mm:.4g}"      # (a link of 1e300 m: 4 digits)
        if math.isinf(mm):
            # (a distance that overflowed: never "inf mm" for finite input, trust 11; the
            # scenario's lengths are bounded by the robot's span, so this is a last resort)
            by = "more than the largest number (1.8e308)"
        elif math.isnan(mm):
            by = "a distance that could not be computed (not a number)"
        super().__init__(f"leg {leg}, {when}: {subchain}: {reason} by {by} mm"
                         f"{REACH_HINT if hint is None else hint}", file=file, key=key)

    def advising(self, hint):
        """The same error (fields, file, key) with ``hint`` (:func:`reach_hint`) as its advice."""
        return ReachError(self.why, leg=self.leg, sample=self.sample, subchain=self.subchain,
                          distance=self.distance, time=self.time, file=self.file, key=self.key,
                          hint=hint)


def reach_hint(timing="distance", swing=False):
    """What a user can change when a foot is out of reach (scenario keys, interfaces.md): the
    key that sets how far the feet travel — ``gait.stride`` with distance timing,
    ``gait.period`` with time timing (where the stride is not used) —, ``gait.swing_height``
    first where the foot is in its swing, and the stance keys."""
    travel = ("shorten gait.period (each step then covers less ground; with gait.timing = "
              "\"time\" gait.stride is not used)" if timing == "time" else
              "shorten gait.stride (the feet travel less between footholds)")
    swing = ("lower gait.swing_height (the foot is in its swing there), " if swing else "")
    return (f"; to bring the foot within reach, {swing}{travel}, or move body.height, "
            "stance.long_reach and stance.short_reach toward the robot's own neutral stance (a "
            "lower body and a shorter reach for a stretched leg)")


#: the advice without knowing the gait (a foot in stance, distance timing)
REACH_HINT = reach_hint()


class SingularityError(InputError):
    """A configuration where joint rates are unbounded (a stretched or folded sub-chain)."""

    def __init__(self, reason, *, leg, sample, time=None):
        self.leg, self.sample, self.time = leg, sample, time
        when = f"sample {sample}" + (f" (t = {time:.4f} s)" if time is not None else "")
        super().__init__(f"leg {leg}, {when}: {reason}")
