"""Polar curves ``r = f(φ)`` with exact derivatives, for the references.

A curve is any object with ``f``, ``df``, ``ddf`` of φ [rad] returning
metres (and ideally ``d3f``, else `third_derivative` differences ``ddf``),
plus ``evaluate(phi)`` on arrays and a ``text`` form. Here: the paper's rose
curves (`rose`, `limacon`, `circle`), the centred `ellipse`, and
`curve_from_text` for a user's expression (parsed safely, differentiated
symbolically by `omni_polar_control.core.reference.expression`).
"""

import math
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import require_finite, require_range


@dataclass(frozen=True)
class Rose:
    """``r = a cos(k φ) + b`` [m] (the paper's rose curves)."""

    a: float
    b: float
    k: float

    def f(self, phi):
        """Return f(φ) [m]."""
        return self.a * math.cos(self.k * phi) + self.b

    def df(self, phi):
        """Return f′(φ) [m/rad]."""
        return -self.a * self.k * math.sin(self.k * phi)

    def ddf(self, phi):
        """Return f″(φ) [m/rad²]."""
        return -self.a * self.k**2 * math.cos(self.k * phi)

    def d3f(self, phi):
        """Return f‴(φ) [m/rad³]."""
        return self.a * self.k**3 * math.sin(self.k * phi)

    def evaluate(self, phi):
        """Return ``(f, f', f'')`` as arrays for an array of angles [rad]."""
        kp = self.k * np.asarray(phi, dtype=float)
        c, s = np.cos(kp), np.sin(kp)
        return self.a * c + self.b, -self.a * self.k * s, -self.a * self.k**2 * c

    @property
    def text(self):
        """The curve as an expression of ``phi``."""
        return f"{self.a:g}*cos({self.k:g}*phi) + {self.b:g}"


def rose(a, b, k):
    """Return the rose ``r = a cos(k φ) + b`` [m]."""
    return Rose(require_finite("a", a), require_finite("b", b), require_finite("k", k))


def limacon(a, b):
    """Return the limaçon of Pascal ``r = a + b cos φ`` [m]."""
    return Rose(require_finite("b", b), require_finite("a", a), 1.0)


def circle(radius):
    """Return the circle ``r = radius`` [m] about the pole."""
    return Rose(0.0, require_range("radius", radius, 0.0, low_open=True), 0.0)


@dataclass(frozen=True)
class Ellipse:
    """Centred ellipse ``1/r² = cos²φ / r1² + sin²φ / r2²`` (semi-axes r1 on x, r2 on y).

    Written as ``r = g^(-1/2)`` with ``g = A + B cos 2φ``,
    ``A = (1/r1² + 1/r2²)/2``, ``B = (1/r1² − 1/r2²)/2`` (the paper's form).
    """

    r1: float
    r2: float

    def _g(self, phi):
        a = 0.5 * (1.0 / self.r1**2 + 1.0 / self.r2**2)
        b = 0.5 * (1.0 / self.r1**2 - 1.0 / self.r2**2)
        c, s = math.cos(2.0 * phi), math.sin(2.0 * phi)
        return a + b * c, -2.0 * b * s, -4.0 * b * c, 8.0 * b * s

    def f(self, phi):
        """Return f(φ) [m]."""
        return self._g(phi)[0] ** -0.5

    def df(self, phi):
        """Return f′(φ) [m/rad]."""
        g, g1, _, _ = self._g(phi)
        return -0.5 * g**-1.5 * g1

    def ddf(self, phi):
        """Return f″(φ) [m/rad²]."""
        g, g1, g2, _ = self._g(phi)
        return 0.75 * g**-2.5 * g1**2 - 0.5 * g**-1.5 * g2

    def d3f(self, phi):
        """Return f‴(φ) [m/rad³]."""
        g, g1, g2, g3 = self._g(phi)
        return -1.875 * g**-3.5 * g1**3 + 2.25 * g**-2.5 * g1 * g2 - 0.5 * g**-1.5 * g3

    def evaluate(self, phi):
        """Return ``(f, f', f'')`` as arrays for an array of angles [rad]."""
        phi = np.asarray(phi, dtype=float)
        a = 0.5 * (1.0 / self.r1**2 + 1.0 / self.r2**2)
        b = 0.5 * (1.0 / self.r1**2 - 1.0 / self.r2**2)
        c, s = np.cos(2.0 * phi), np.sin(2.0 * phi)
        g, g1, g2 = a + b * c, -2.0 * b * s, -4.0 * b * c
        return g**-0.5, -0.5 * g**-1.5 * g1, 0.75 * g**-2.5 * g1**2 - 0.5 * g**-1.5 * g2

    @property
    def text(self):
        """The curve as an expression of ``phi``."""
        return f"1/sqrt(cos(phi)^2/{self.r1:g}^2 + sin(phi)^2/{self.r2:g}^2)"


def ellipse(r1, r2):
    """Return the centred ellipse with semi-axes ``r1`` (along x) and ``r2`` (along y) [m]."""
    return Ellipse(
        require_range("r1", r1, 0.0, low_open=True), require_range("r2", r2, 0.0, low_open=True)
    )


def curve_from_text(text):
    """Return a curve parsed safely from ``text`` (see `expression.parse_curve`)."""
    from omni_polar_control.core.reference.expression import parse_curve

    return parse_curve(text)


def third_derivative(curve, phi, h=1e-4):
    """Return ``f‴(φ)`` [m/rad³] of any curve.

    The curve's own ``d3f`` when it has one, else a central difference of
    its ``ddf`` with step ``h`` [rad] (the tangent heading's ``θ̈_d`` needs it).
    """
    d3 = getattr(curve, "d3f", None)
    if d3 is not None:
        return d3(phi)
    return (curve.ddf(phi + h) - curve.ddf(phi - h)) / (2.0 * h)
