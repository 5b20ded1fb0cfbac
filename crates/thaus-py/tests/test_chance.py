"""thaus.chance against the independent reference probabilities of data/chance/."""

import numpy as np
import pytest
from scipy.stats import norm

import thaus
from thaus import chance


@pytest.fixture(scope="module")
def reference(root):
    lines = (root / "data" / "chance" / "reference.csv").read_text().splitlines()
    lines = [l for l in lines if not l.startswith("#")]
    names = lines[0].split(",")
    data = np.array([[float(x) for x in l.split(",")] for l in lines[1:]])
    return {n: data[:, j] for j, n in enumerate(names)}


def covs(ref):
    c = np.empty((len(ref["p"]), 2, 2))
    c[:, 0, 0], c[:, 0, 1], c[:, 1, 0], c[:, 1, 1] = ref["sxx"], ref["sxy"], ref["sxy"], ref["syy"]
    return c


def test_collision_probability_matches_the_reference(reference):
    ref = reference
    off = np.stack([ref["dx"], ref["dy"]], axis=-1)
    p = chance.collision_probability(off, ref["r"], covs(ref))
    assert p.shape == (len(ref["p"]),)
    err = np.abs(p - ref["p"])
    # Every row to 1e-13; the library's documented largest difference from these values
    # is 7.2e-15 (crates/thaus-chance/src/lib.rs), within its 3e-14 error budget.
    assert err.max() <= 1e-13, (err.max(), int(err.argmax()))


def test_kappa_is_conservative_on_the_reference_grid(reference):
    """An offset outside the kappa ellipse has P <= delta: so every reference case whose
    probability exceeds delta lies inside it, d' cov^-1 d < kappa(delta)."""
    ref = reference
    c = covs(ref)
    off = np.stack([ref["dx"], ref["dy"]], axis=-1)
    maha = np.einsum("ni,nij,nj->n", off, np.linalg.inv(c), off)
    checked = outside = 0
    for k in range(len(ref["p"])):
        deltas = [1e-3, 1e-2, 0.1]
        if 1e-9 < ref["p"][k] < 0.45:
            deltas.append(ref["p"][k] * (1 - 1e-6))  # just below this case's probability
        for delta in deltas:
            try:
                kap = chance.kappa(delta, ref["r"][k], c[k])
            except ValueError as e:
                assert "certified" in str(e) or "range" in str(e), e
                outside += 1
                continue
            checked += 1
            if maha[k] >= kap:
                assert ref["p"][k] <= delta * (1 + 1e-9) + 1e-14, (k, delta, kap, maha[k], ref["p"][k])
    assert checked > 1000, (checked, outside)


def test_vectorised_over_leading_dimensions():
    cov = np.broadcast_to(np.diag([0.04, 0.09]), (3, 4, 2, 2))
    k = chance.kappa(0.01, 1.0, cov)
    assert k.shape == (3, 4) and np.all(k == k[0, 0])
    ks = chance.kappa([0.001, 0.01, 0.1], 1.0, np.diag([0.04, 0.09]))
    assert ks.shape == (3,) and ks[0] > ks[1] > ks[2]
    assert isinstance(chance.kappa(0.01, 1.0, np.diag([0.04, 0.09])), float)
    small = chance.kappa(0.01, 1.0, np.diag([0.04, 0.09]), source="small-object")
    assert small < chance.kappa(0.01, 1.0, np.diag([0.04, 0.09]))
    off = np.zeros((5, 2))
    off[:, 0] = np.linspace(0, 3, 5)
    p = chance.collision_probability(off, 1.0, np.eye(2) * 0.1)
    assert p.shape == (5,) and np.all(np.diff(p) < 0)


def test_tighten_is_eq_28():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(7, 2))
    l = rng.normal(size=(7, 2, 2))
    cov = l @ np.swapaxes(l, -1, -2)
    chi = rng.normal(size=7)
    want = chi - norm.ppf(0.99) * np.sqrt(np.einsum("ni,nij,nj->n", a, cov, a))
    np.testing.assert_allclose(chance.tighten(a, chi, cov, 0.99), want, rtol=1e-12, atol=1e-12)
    six = chance.tighten(np.eye(6)[0], 8.0, np.eye(6) * 0.04, beta=0.99)
    assert abs(six - (8.0 - norm.ppf(0.99) * 0.2)) < 1e-12


def test_bad_arguments():
    with pytest.raises(ValueError, match="delta"):
        chance.kappa(0.7, 1.0, np.eye(2))
    with pytest.raises(ValueError, match="cov"):
        chance.kappa(0.01, 1.0, np.eye(3))
    with pytest.raises(ValueError, match="radius"):
        chance.collision_probability([1.0, 0.0], -1.0, np.eye(2))
    with pytest.raises(TypeError, match="offset"):
        chance.collision_probability("far", 1.0, np.eye(2))
    with pytest.raises(ValueError, match="beta"):
        chance.tighten([1.0, 0.0], 1.0, np.eye(2), beta=1.5)
    with pytest.raises(ValueError, match="broadcast"):
        chance.kappa([0.01, 0.02], 1.0, np.broadcast_to(np.eye(2), (3, 2, 2)))
    with pytest.raises(ValueError, match="source"):
        chance.kappa(0.01, 1.0, np.eye(2), source="guess")
