"""The exception tree of kincal.

Every error a user can cause is a subclass of :class:`KincalError`. Messages are one line,
lower case: what was wrong, where (``file:line`` or a YAML key path, or the pose), and what is
accepted. The CLI prints ``kincal: error: <message>`` and exits 2; any other exception is a bug.
"""

from __future__ import annotations

import reprlib

_SHOWN = reprlib.Repr()
_SHOWN.maxstring, _SHOWN.maxother, _SHOWN.maxlist, _SHOWN.maxdict, _SHOWN.maxtuple, _SHOWN.maxlevel = 80, 80, 8, 6, 8, 3


_CONTROLS = {code: repr(chr(code))[1:-1] for code in (*range(0x20), *range(0x7F, 0xA0), 0x2028, 0x2029) if code != 0x09}


def one_line(text: str) -> str:
    """``text`` with every control character but the tab, and the line and paragraph separators, written as its escape.

    What is left prints as one line (``str.splitlines`` gives one part): ``a\\nb``, ``a\\x00b``.
    """
    return text.translate(_CONTROLS)


def shown(value: object) -> str:
    """A value as a one-line message shows it: its ``repr``, long strings and lists cut (``'xxx...xxx'``, ``[1, 2, ...]``)."""
    return _SHOWN.repr(value)


class KincalError(Exception):
    """Root of every error a user of kincal can cause.

    Args:
        message: the one-line message shown to the user.
        where: the file, key path, row or pose the error refers to (empty if none).
    """

    def __init__(self, message: str, where: str = "") -> None:
        self.message = one_line(message)  # a name read from a file may hold a line break
        self.where = one_line(where)
        super().__init__(f"{self.where}: {self.message}" if self.where else self.message)


class ConfigError(KincalError):
    """A YAML file (machine or experiment) has a missing, unknown or ill-typed key."""


class UnitError(ConfigError):
    """A quantity has a unit that is unknown, of the wrong kind, or an implausible magnitude."""


class MachineDefinitionError(KincalError):
    """A machine description (URDF + YAML) is malformed or inconsistent."""


class UnknownNameError(KincalError):
    """A joint, frame, machine, error source or instrument name does not exist.

    Args:
        kind: what kind of name it is (``joint``, ``frame``, ...).
        name: the unknown name.
        available: the names that do exist (listed in the message, the first 40; the closest ones,
            :func:`closest_names`, first as ``did you mean ...?``).
        where: the file and key where the name was written.
    """

    def __init__(self, kind: str, name: str, available: list[str] | tuple[str, ...], where: str = "") -> None:
        self.kind = kind
        self.name = name
        self.available = list(available)
        self.suggestions = closest_names(name, self.available)
        more = len(self.available) - 40
        shown = ", ".join(self.available[:40]) + (f", ... ({more} more)" if more > 0 else "")
        options = [_SHOWN.repr(s) for s in self.suggestions]
        mean = f" (did you mean {' or '.join([', '.join(options[:-1]), options[-1]] if len(options) > 1 else options)}?)" if options else ""
        super().__init__(f"unknown {kind} {_SHOWN.repr(name)}{mean}; available: {shown or '(none)'}", where)


def closest_names(name: object, available: list[str], count: int = 3) -> list[str]:
    """Up to ``count`` names of ``available`` a user most likely meant by ``name``.

    The names that contain it, or that it contains (``wrist_ft_tool`` -> ``wrist_ft_tool_link``),
    ignoring case, the shortest first; then :func:`difflib.get_close_matches` (a misspelling).
    """
    if not isinstance(name, str) or not name:
        return []
    import difflib

    lowered = name.lower()
    inside = sorted((a for a in available if a.lower() != lowered and (lowered in a.lower() or (len(a) >= 3 and a.lower() in lowered))),
                    key=lambda a: (abs(len(a) - len(name)), a))
    close = difflib.get_close_matches(name, available, n=count, cutoff=0.75)
    found = list(dict.fromkeys([*inside, *close]))[:count]
    return found if len(found) < len(available) else []  # every name alike (bb/A, bb/B, bb/C): the list says it


class PoseError(KincalError):
    """A pose where the kinematics cannot be evaluated.

    Args:
        message: what went wrong.
        pose: the offending tool pose or joint values (SI units).
        sample: index of the sample in its batch, when there is one.
    """

    def __init__(self, message: str, pose: object = None, sample: int | None = None, where: str = "") -> None:
        self.pose = pose
        self.sample = sample
        super().__init__(message, where)


class OutsideWorkspaceError(PoseError):
    """A commanded tool pose lies outside the machine's declared workspace box."""


class ConvergenceError(PoseError):
    """Newton's method did not converge: the pose is unreachable or the start guess is poor."""


class SingularPoseError(PoseError):
    """The pose is (near) singular: the condition number of the kinematic Jacobian is too high."""


class MeasurementFileError(KincalError):
    """A measurement file is malformed: missing column, non-numeric or NaN value, bad row count."""


class PluginError(KincalError):
    """A plugin is malformed: misspelt hook, duplicate name, broken instrument contract."""


class IdentifiabilityError(KincalError):
    """The measurements cannot identify what was asked: nothing observable, rank deficiency."""


class SolverError(KincalError):
    """A least-squares or nonlinear solver did not converge."""


class CompensationError(KincalError):
    """A compensation strategy or NC model names something the machine does not have."""


class DataCheckError(KincalError):
    """With ``--strict``: the readings do not fit the model (a unit mix-up, swapped columns, a residual far above the noise)."""
