"""Closed-form 3x3 symmetric algebra in plain floats, for the per-frame path.

The geometry's path fit (normal equations) and the improved filter's innovation covariance are
3x3 symmetric systems solved every frame; a general numpy solver call costs more than the
arithmetic itself there.
"""

from __future__ import annotations

__all__ = ["sym3_adjugate"]


def sym3_adjugate(
    a: float, b: float, c: float, d: float, e: float, f: float
) -> tuple[tuple[float, float, float, float, float, float], float]:
    """Adjugate and determinant of the symmetric matrix ``[[a, b, c], [b, d, e], [c, e, f]]``.

    Returns:
        ``((c00, c01, c02, c11, c12, c22), det)``: the adjugate's upper triangle (the inverse is
        the adjugate divided by ``det``) and the determinant.

    >>> sym3_adjugate(2.0, 0.0, 0.0, 3.0, 0.0, 4.0)
    ((12.0, 0.0, 0.0, 8.0, 0.0, 6.0), 24.0)
    """
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    return (c00, c01, c02, c11, c12, c22), a * c00 + b * c01 + c * c02
