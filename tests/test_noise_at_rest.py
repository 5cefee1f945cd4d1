"""The noise direction at rest (docs/design.md §7): P(h) against independent references.

References: the small-horizon limit P(h) ~ h^3 / 3 J M^-1 W M^-T J^T (C B = 0 and C A B = J M^-1, so
C e^(As) B = J M^-1 s + O(s^3)), a direct quadrature of the integrand, and eq. (2)'s u_max.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm

import dynshape as ds
from arms import QF_DEG
from dynshape.analysis import axis_angle, linearise, singular_directions
from dynshape.analysis.noise_at_rest import NoiseDirection, noise_direction
from dynshape.cli import main
from dynshape.errors import InvalidInputError
from dynshape.noise import GaussianWhiteNoise

QF = np.deg2rad(QF_DEG)
NOISE = GaussianWhiteNoise([16.0, 4.0, 1.0], period=1e-4)  # anisotropic: W is not a multiple of I


def _short_horizon_matrix(arm: ds.Arm, q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """J M^-1 W M^-T J^T (m, m), from the model directly."""
    jm = arm.jacobian(q) @ np.linalg.inv(arm.mass_matrix(q))
    return jm @ w @ jm.T


def _top_eigenvector(p: np.ndarray) -> np.ndarray:
    return np.linalg.eigh(p)[1][:, -1]


@pytest.fixture(scope="module")
def flat() -> ds.Arm:
    return ds.reference_arm()


@pytest.fixture(scope="module")
def vertical() -> ds.Arm:
    return ds.reference_arm(vertical=True)


def test_small_horizon_is_the_gravity_free_direction(flat):
    h = 1e-4
    w = np.diag(NOISE.intensity)
    k = _short_horizon_matrix(flat, QF, w)
    nd = noise_direction(flat, QF, h, noise=NOISE)
    assert isinstance(nd, NoiseDirection)
    assert float(axis_angle(_top_eigenvector(k), nd.direction)) < 1e-6
    np.testing.assert_allclose(nd.covariance, h**3 / 3 * k, rtol=1e-3, atol=0)
    assert np.isclose(np.linalg.norm(nd.direction), 1.0)
    assert nd.direction[np.argmax(np.abs(nd.direction))] > 0
    np.testing.assert_allclose(nd.std**2, np.linalg.eigvalsh(nd.covariance)[::-1], rtol=1e-12)
    assert nd.ratio == pytest.approx(nd.std[0] / nd.std[1])


def test_small_horizon_limit_holds_under_gravity_too(vertical):
    h = 1e-3
    nd = noise_direction(vertical, QF, h)  # W = identity
    k = _short_horizon_matrix(vertical, QF, np.eye(3))
    np.testing.assert_allclose(nd.covariance, h**3 / 3 * k, rtol=1e-3, atol=0)


def _quadrature(arm: ds.Arm, q: np.ndarray, h: float, w: np.ndarray) -> np.ndarray:
    lin = linearise(arm, q)

    def integrand(s: float) -> np.ndarray:
        cb = lin.C @ expm(lin.A * s) @ lin.B
        return cb @ w @ cb.T

    value, _ = quad_vec(integrand, 0.0, h, epsabs=0.0, epsrel=1e-12)
    return value


@pytest.mark.parametrize("q_deg", [QF_DEG, [-30.0, 100.0, 40.0]])
def test_covariance_matches_direct_quadrature_under_gravity(vertical, q_deg):
    q = np.deg2rad(q_deg)
    h = 0.3
    nd = noise_direction(vertical, q, h, noise=NOISE)
    ref = _quadrature(vertical, q, h, np.diag(NOISE.intensity))
    np.testing.assert_allclose(nd.covariance, ref, rtol=1e-8, atol=1e-8 * np.max(np.abs(ref)))


def test_noise_given_as_arrays_matches_the_noise_object(vertical):
    a = noise_direction(vertical, QF, 0.2, noise=NOISE)
    b = noise_direction(vertical, QF, 0.2, noise=NOISE.intensity)
    c = noise_direction(vertical, QF, 0.2, noise=np.diag(NOISE.intensity))
    np.testing.assert_allclose(b.covariance, a.covariance, rtol=1e-14)
    np.testing.assert_allclose(c.covariance, a.covariance, rtol=1e-14)


def test_under_gravity_u_max_and_the_noise_direction_differ(vertical, flat):
    h = 0.1
    nd = noise_direction(vertical, QF, h)
    u_max = singular_directions(vertical, QF).u_max
    assert float(axis_angle(u_max, nd.direction)) == pytest.approx(nd.angle_to_u_max, abs=1e-12)
    assert np.rad2deg(nd.angle_to_u_max) > 1.0
    # without gravity (W = identity) they agree for a small horizon: both are J M^-1's top axis
    nd0 = noise_direction(flat, QF, 1e-3)
    assert nd0.angle_to_u_max < 1e-6


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"horizon": -1.0}, "`horizon` must be > 0"),
        ({"horizon": float("nan")}, "`horizon` must be finite"),
        ({"q": [0.0, 0.0]}, "`q` needs 3 values"),
        ({"noise": np.ones(2)}, "`noise` must have shape (3)"),
        ({"noise": -np.ones(3)}, ">= 0"),
        ({"noise": np.ones((3, 2))}, "`noise` must have shape (3, 3)"),
        ({"noise": np.triu(np.ones((3, 3)))}, "symmetric"),
        ({"noise": -np.eye(3)}, "positive semi-definite"),
        ({"noise": GaussianWhiteNoise([1.0, 1.0])}, "`noise.intensity` needs 3 values"),
        ({"noise": "loud"}, "`noise` must be None"),
        ({"noise": np.zeros(3)}, "not at all"),
    ],
)
def test_bad_input_is_named(vertical, kwargs, match):
    args = {"q": QF, "horizon": 0.1} | kwargs
    with pytest.raises(InvalidInputError) as err:
        noise_direction(vertical, args["q"], args["horizon"], noise=args.get("noise"))
    assert match in str(err.value)


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_horizon_json(capsys):
    argv = ["singular", "--q-deg", *map(str, QF_DEG), "--gravity", "0", "-9.81", "0"]
    code, out, _ = _run(capsys, *argv, "--horizon", "0.1", "--noise-variance", "16", "--json")
    assert code == 0
    res = json.loads(out)["noise_direction"]
    assert set(res) == {"horizon_s", "direction", "std_m", "covariance_m2", "angle_to_u_max_deg"}
    assert res["horizon_s"] == 0.1
    for key in ("direction", "std_m", "covariance_m2", "angle_to_u_max_deg"):
        assert np.all(np.isfinite(res[key]))
    assert np.array(res["covariance_m2"]).shape == (2, 2)
    ref = noise_direction(ds.reference_arm(vertical=True), QF, 0.1, noise=GaussianWhiteNoise.isotropic(16, 3))
    np.testing.assert_allclose(res["direction"], ref.direction, rtol=1e-12)
    assert res["angle_to_u_max_deg"] > 1.0
    # without --horizon the output is as before
    code, out, _ = _run(capsys, *argv, "--json")
    assert code == 0 and "noise_direction" not in json.loads(out)


def test_cli_horizon_text(capsys):
    code, out, _ = _run(capsys, "singular", "--q-deg", *map(str, QF_DEG), "--horizon", "0.1")
    assert code == 0 and "noise dir" in out and "deg from u_max" in out
    code, plain, _ = _run(capsys, "singular", "--q-deg", *map(str, QF_DEG))
    assert code == 0 and "noise" not in plain and out.startswith(plain.rstrip("\n"))


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--horizon", "-1"], "--horizon"),
        (["--horizon", "0.1", "--noise-variance", "1", "2"], "--noise-variance"),
        (["--horizon", "0.1", "--noise-variance", "1", "--noise-period", "0"], "--noise-period"),
        (["--noise-variance", "1"], "need --horizon"),
    ],
)
def test_cli_bad_horizon_is_one_line_and_exit_2(capsys, extra, match):
    code, out, err = _run(capsys, "singular", "--q-deg", *map(str, QF_DEG), *extra)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and match in err and "Traceback" not in err
