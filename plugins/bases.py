"""Built-in error-function bases: polynomial (linear axes) and Fourier (rotary axes)."""

from __future__ import annotations

from typing import Any

import casadi as ca

from kincal.plugin import ConfigError, ErrorFunctionBasis, hookimpl, key_path, shown


MAX_TERMS = 10
"""The highest polynomial degree or Fourier order: beyond it ``(x - x0)^k`` or ``cos(k x)`` only
fits noise, and each term is a parameter of every fit."""


def _whole_number(options: dict[str, Any], key: str, default: int, minimum: int, where: str) -> int:
    value = options.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not minimum <= value <= MAX_TERMS:
        raise ConfigError(f"'{key}' must be a whole number from {minimum} to {MAX_TERMS}, got {shown(value)}", key_path(where, key))
    return value


class Polynomial(ErrorFunctionBasis):
    """``d(x) = sum_{k=k0..degree} c_k (x - x0)^k``; ``k0 = 0``, or 1 with ``constant: false``.

    The paper's ball-screw error ``a x + b`` is degree 1: ``c1`` the lead error, ``c0`` the offset.
    """

    name = "polynomial"
    options = ("degree", "x0", "constant")

    def __init__(self, options: dict[str, Any], where: str, half_range: float) -> None:
        super().__init__(options, where, half_range)
        self.degree = _whole_number(options, "degree", 1, 0, where)
        x0 = options.get("x0", 0.0)
        if isinstance(x0, bool) or not isinstance(x0, (int, float)):
            raise ConfigError(f"'x0' must be a number (m or rad), got {x0!r}", key_path(where, "x0"))
        self.x0 = float(x0)
        constant = options.get("constant", True)
        if not isinstance(constant, bool):
            raise ConfigError(f"'constant' must be true or false, got {constant!r}", key_path(where, "constant"))
        self.first = 0 if constant else 1
        if self.first > self.degree:
            raise ConfigError("a polynomial with 'constant: false' needs degree >= 1", key_path(where, "degree"))

    def suffixes(self) -> list[str]:
        return [f"c{k}" for k in range(self.first, self.degree + 1)]

    def functions(self, x: ca.SX) -> list[ca.SX]:
        return [(x - self.x0) ** k for k in range(self.first, self.degree + 1)]

    def coefficient_scale(self, k: int) -> float:
        return 1.0 / self.half_range ** (self.first + k)

    def unit_power(self, k: int) -> int:
        """``c_k`` multiplies ``(x - x0)^k``: it is per unit of ``x^k`` (``m/m`` for a lead error)."""
        return self.first + k


class Fourier(ErrorFunctionBasis):
    """``d(x) = sum_{k=1..order} a_k cos(k x) + b_k sin(k x)`` (plus ``a_0`` with ``constant: true``).

    The once-per-revolution terms ``a_1, b_1`` of a rotary axis are its eccentricity.
    """

    name = "fourier"
    options = ("order", "constant")

    def __init__(self, options: dict[str, Any], where: str, half_range: float) -> None:
        super().__init__(options, where, half_range)
        self.order = _whole_number(options, "order", 1, 1, where)
        constant = options.get("constant", False)
        if not isinstance(constant, bool):
            raise ConfigError(f"'constant' must be true or false, got {constant!r}", key_path(where, "constant"))
        self.constant = constant

    def suffixes(self) -> list[str]:
        names = ["a0"] if self.constant else []
        for k in range(1, self.order + 1):
            names += [f"a{k}", f"b{k}"]
        return names

    def functions(self, x: ca.SX) -> list[ca.SX]:
        terms = [ca.SX(1.0)] if self.constant else []
        for k in range(1, self.order + 1):
            terms += [ca.cos(k * x), ca.sin(k * x)]
        return terms

    def coefficient_scale(self, k: int) -> float:
        return 1.0


@hookimpl
def kincal_error_function_bases() -> list[type[ErrorFunctionBasis]]:
    return [Polynomial, Fourier]
