"""Chance constraints, vectorised over leading array dimensions.

Offsets are (..., 2) arrays and covariances (..., 2, 2) arrays; ``delta``, ``radius``,
``chi`` and the leading dimensions of every argument broadcast against each other, as in
NumPy. Each function returns an array of the broadcast leading shape (a float for scalar
arguments).
"""

from __future__ import annotations

import numpy as _np

from . import _thaus

__all__ = ["kappa", "collision_probability", "tighten"]


def _floats(name, x):
    try:
        return _np.asarray(x, dtype=_np.float64)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{name} = {x!r:.120}: expected an array of numbers ({e})") from None


def _trailing(name, a, shape):
    k = len(shape)
    if a.ndim < k or a.shape[a.ndim - k:] != shape:
        raise ValueError(
            f"{name}: expected an array of shape (..., {', '.join(map(str, shape))}), "
            f"got shape {a.shape}"
        )
    return a.shape[: a.ndim - k]


def _broadcast(named):
    """Broadcasts the leading shapes; ValueError naming the arguments otherwise."""
    try:
        return _np.broadcast_shapes(*(lead for _, lead in named))
    except ValueError:
        desc = ", ".join(f"{n} {lead}" for n, lead in named)
        raise ValueError(f"the leading dimensions do not broadcast: {desc}") from None


def _result(out, lead):
    out = out.reshape(lead)
    return float(out) if out.ndim == 0 else out


def kappa(delta, radius, cov, source="table"):
    """The collision kappa: an offset d with d' cov^-1 d >= kappa has P(collision) <= delta.

    ``source``: ``"table"`` (the exact, provably conservative table; refuses arguments
    outside the range on which it is certified), ``"small-object"`` (the small-object
    formula, not conservative once R/sigma > 0.5) or ``"exact"`` (a root search; slow).
    ``delta`` in (0, 0.5) and ``radius`` > 0 broadcast with ``cov`` (..., 2, 2).
    """
    d, r, c = _floats("delta", delta), _floats("radius", radius), _floats("cov", cov)
    lead = _broadcast([("delta", d.shape), ("radius", r.shape), ("cov", _trailing("cov", c, (2, 2)))])
    d = _np.broadcast_to(d, lead).ravel()
    r = _np.broadcast_to(r, lead).ravel()
    c = _np.broadcast_to(c, lead + (2, 2)).reshape(-1, 2, 2)
    return _result(_thaus._kappa(d, r, c, str(source)), lead)


def collision_probability(offset, radius, cov):
    """The exact P(|offset + e| <= radius), e ~ N(0, cov): the probability that two
    circular objects of combined radius ``radius`` overlap, for the offset of their mean
    positions (..., 2) and the sum of their position covariances (..., 2, 2)."""
    o, r, c = _floats("offset", offset), _floats("radius", radius), _floats("cov", cov)
    lead = _broadcast(
        [("offset", _trailing("offset", o, (2,))), ("radius", r.shape), ("cov", _trailing("cov", c, (2, 2)))]
    )
    o = _np.broadcast_to(o, lead + (2,)).reshape(-1, 2)
    r = _np.broadcast_to(r, lead).ravel()
    c = _np.broadcast_to(c, lead + (2, 2)).reshape(-1, 2, 2)
    return _result(_thaus._collision_probability(o, r, c), lead)


def tighten(alpha, chi, cov, beta=0.99):
    """The tightened bound chi - Phi^-1(beta) sqrt(alpha' cov alpha) of the linear chance
    constraint P(alpha' x <= chi) >= beta (paper eq. 28): alpha' mean <= tighten(...)
    is the constraint on the mean. ``alpha`` (..., n), ``chi`` (...), ``cov``
    (..., n, n), 1 <= n <= 6; ``beta`` in (0, 1)."""
    a, x, c = _floats("alpha", alpha), _floats("chi", chi), _floats("cov", cov)
    if a.ndim < 1:
        raise ValueError(f"alpha: expected an array of shape (..., n), got shape {a.shape}")
    n = a.shape[-1]
    lead = _broadcast(
        [("alpha", a.shape[:-1]), ("chi", x.shape), ("cov", _trailing("cov", c, (n, n)))]
    )
    a = _np.broadcast_to(a, lead + (n,)).reshape(-1, n)
    x = _np.broadcast_to(x, lead).ravel()
    c = _np.broadcast_to(c, lead + (n, n)).reshape(-1, n, n)
    try:
        beta = float(beta)
    except (TypeError, ValueError):
        raise TypeError(f"beta = {beta!r:.120}: expected a number in (0, 1)") from None
    return _result(_thaus._tighten(a, x, c, beta, n), lead)
