"""Truncated Taylor series ("jets") in time, vectorised over a grid of instants.

A `Jet` holds normalised Taylor coefficients c[j] = f^(j)(t) / j! for j = 0..K, each an array over
the sampling grid. Arithmetic follows the usual recurrences (Cauchy products, division, square root,
sine and cosine, atan2). Taking a derivative shortens a jet by one; `padded` extends it with zeros,
which is the truncation the steady formation accepts (exact wherever headings turn at constant
rates, as on lines and circles). No step size is involved, so derivatives do not amplify rounding
the way repeated finite differences do through a deep chain of followers.
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
ORDER = 4


class Jet:
    __slots__ = ("c",)

    def __init__(self, c: FloatArray) -> None:
        self.c = c

    @staticmethod
    def constant(value: float, like: Jet) -> Jet:
        c = np.zeros_like(like.c)
        c[0] = value
        return Jet(c)

    @property
    def order(self) -> int:
        return int(self.c.shape[0]) - 1

    def __add__(self, other: Jet | float) -> Jet:
        if isinstance(other, Jet):
            return Jet(self.c + other.c)
        c = self.c.copy()
        c[0] = c[0] + other
        return Jet(c)

    __radd__ = __add__

    def __neg__(self) -> Jet:
        return Jet(-self.c)

    def __sub__(self, other: Jet | float) -> Jet:
        return self + (-other)

    def __rsub__(self, other: float) -> Jet:
        return (-self) + other

    def __mul__(self, other: Jet | float) -> Jet:
        if not isinstance(other, Jet):
            return Jet(self.c * other)
        a, b = self.c, other.c
        out = np.zeros_like(a)
        for n in range(a.shape[0]):
            out[n] = sum(a[j] * b[n - j] for j in range(n + 1))
        return Jet(out)

    __rmul__ = __mul__

    def __truediv__(self, other: Jet | float) -> Jet:
        if not isinstance(other, Jet):
            return Jet(self.c / other)
        a, b = self.c, other.c
        q = np.zeros_like(a)
        for n in range(a.shape[0]):
            q[n] = (a[n] - sum(b[j] * q[n - j] for j in range(1, n + 1))) / b[0]
        return Jet(q)

    def sqrt(self) -> Jet:
        a = self.c
        s = np.zeros_like(a)
        s[0] = np.sqrt(a[0])
        for n in range(1, a.shape[0]):
            s[n] = (a[n] - sum(s[j] * s[n - j] for j in range(1, n))) / (2.0 * s[0])
        return Jet(s)

    def sin_cos(self) -> tuple[Jet, Jet]:
        u = self.c
        s = np.zeros_like(u)
        c = np.zeros_like(u)
        s[0], c[0] = np.sin(u[0]), np.cos(u[0])
        for n in range(1, u.shape[0]):
            s[n] = sum(j * u[j] * c[n - j] for j in range(1, n + 1)) / n
            c[n] = -sum(j * u[j] * s[n - j] for j in range(1, n + 1)) / n
        return Jet(s), Jet(c)

    def derivative(self) -> Jet:
        k = np.arange(1, self.c.shape[0], dtype=float)[:, None]
        return Jet(self.c[1:] * k)

    def integral(self, start: FloatArray) -> Jet:
        k = np.arange(1, self.c.shape[0] + 1, dtype=float)[:, None]
        return Jet(np.concatenate([start[None, :], self.c / k]))

    def padded(self, order: int) -> Jet:
        if self.order >= order:
            return Jet(self.c[: order + 1])
        extra = np.zeros((order - self.order, *self.c.shape[1:]))
        return Jet(np.concatenate([self.c, extra]))

    @property
    def value(self) -> FloatArray:
        return cast(FloatArray, self.c[0])

    @property
    def rate(self) -> FloatArray:
        return cast(FloatArray, self.c[1])

    @property
    def acceleration(self) -> FloatArray:
        return cast(FloatArray, 2.0 * self.c[2])


def from_derivatives(*derivatives: FloatArray, order: int = ORDER) -> Jet:
    """A jet from f, f', f'', ... (missing higher derivatives are zero)."""
    c = np.zeros((order + 1, *np.shape(derivatives[0])))
    for j, d in enumerate(derivatives[: order + 1]):
        c[j] = np.asarray(d) / math.factorial(j)
    return Jet(c)


def atan2(y: Jet, x: Jet) -> Jet:
    """theta = atan2(y, x) as a jet of the same order, from theta' = (x y' - y x') / (x^2 + y^2)."""
    rate = (x.padded(x.order - 1) * y.derivative() - y.padded(y.order - 1) * x.derivative()) / (
        x.padded(x.order - 1) * x.padded(x.order - 1) + y.padded(y.order - 1) * y.padded(y.order - 1)
    )
    return rate.integral(np.unwrap(np.arctan2(y.value, x.value)))
