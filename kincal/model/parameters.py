"""Parameters: the unknowns of a calibration (error sources and error-function coefficients).

Every unknown, whether a machine ES, one coefficient of a machine EF, or an instrument's own
ES (the ball bar's length error), is one :class:`Parameter`: a named, toleranced scalar in SI
units. The vector ``e`` of a calibration is the parameters in order.
"""

from __future__ import annotations

from dataclasses import dataclass

from kincal.files.units import SI_UNIT

TRANSLATIONS = ("tx", "ty", "tz")
ROTATIONS = ("rx", "ry", "rz")
COMPONENTS = (*TRANSLATIONS, *ROTATIONS, "offset")


@dataclass(frozen=True)
class Parameter:
    """One scalar unknown of a calibration.

    Attributes:
        name: unique name, used in files and on the command line.
        index: the number in the machine's (or instrument's) ES table.
        kind: ``length`` (m), ``angle`` (rad) or ``ratio`` (dimensionless).
        tolerance: maximum expected magnitude, SI.
        source: ``machine``, or the name of the instrument set that owns it.
        preferred: keep it when a correlated cluster is reduced.
        nc: the numerical control's kinematic model contains it.
        meaning: a physical description for reports.
        variable_kind: for an EF coefficient, the kind of its variable ``x`` (``length`` for a
            prismatic joint, ``angle`` for a revolute one); empty for an ES.
        power: for an EF coefficient ``c_k`` of ``(x - x0)^k``, ``k``: the value is per unit of
            ``x^k`` (0 for an ES, and for a Fourier coefficient, whose ``cos(k x)`` has no unit).
    """

    name: str
    index: int
    kind: str
    tolerance: float
    source: str = "machine"
    preferred: bool = False
    nc: bool = False
    meaning: str = ""
    variable_kind: str = ""
    power: int = 0

    @property
    def unit(self) -> str:
        """The SI unit of the value: ``m``, ``rad`` or ``1``; for an EF coefficient, per unit of ``x^k``.

        ``unit(kind) / unit(x)^k``, never reduced, so the numerator always names the kind:
        ``m/m`` (a lead error), ``m/m^2`` (a quadratic straightness), ``rad/m`` (a pitch per metre
        of travel), ``rad/m^2``, ``m/rad``, ``rad/rad``.
        """
        unit = SI_UNIT[self.kind]
        if not self.power:
            return unit
        per = SI_UNIT[self.variable_kind]
        return f"{unit}/{per}" + (f"^{self.power}" if self.power > 1 else "")


def component_kind(component: str, joint_type: str) -> str:
    """The kind of quantity of a joint-frame component.

    ``tx ty tz`` are lengths, ``rx ry rz`` angles; ``offset`` is a length for a prismatic
    joint and an angle for a revolute one.
    """
    if component in TRANSLATIONS:
        return "length"
    if component in ROTATIONS:
        return "angle"
    return "length" if joint_type == "prismatic" else "angle"
