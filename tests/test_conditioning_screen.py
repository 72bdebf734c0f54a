"""The conditioning screen of Newton's Jacobians: one inverse per ``SCREEN_STRIDE`` poses, a Neumann bound for the others."""

from __future__ import annotations

import numpy as np
import pytest

from kincal.errors import SingularPoseError
from kincal.model.kinematics import SCREEN_STRIDE, _inverse_bound


def _trajectory(count: int, size: int = 12, seed: int = 0) -> np.ndarray:
    """Jacobians varying smoothly along a path, ``J(t) = A + t B`` (t in [0, 1]), condition numbers of about 10-100."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((size, size)) + 4.0 * np.eye(size)
    b = 0.3 * rng.standard_normal((size, size))
    t = np.linspace(0.0, 1.0, count)[:, None, None]
    return a + t * b


def _with_condition(matrix: np.ndarray, condition: float) -> np.ndarray:
    """``matrix`` with its smallest singular value set so that ``σ_max / σ_min = condition``."""
    u, s, vt = np.linalg.svd(matrix)
    s[-1] = s[0] / condition
    return (u * s) @ vt


def test_the_bound_is_at_least_the_condition_number_and_inverts_one_pose_in_a_stride(monkeypatch):
    jacobian = _trajectory(1000)
    inverted = []
    original = np.linalg.inv

    def counting(a):
        inverted.append(len(a))
        return original(a)

    monkeypatch.setattr(np.linalg, "inv", counting)
    bound = _inverse_bound(jacobian)
    singular = np.linalg.svd(jacobian, compute_uv=False)
    exact = np.linalg.norm(jacobian, axis=(1, 2)) * np.linalg.norm(original(jacobian), axis=(1, 2))  # |J|_F |J^-1|_F
    assert np.all(bound >= singular[:, 0] / singular[:, -1])  # an upper bound of the condition number everywhere
    assert np.all(bound >= exact * (1 - 1e-12)) and np.all(bound <= 1.5 * exact)  # and close to the LU screen's
    assert sum(inverted) == -(-1000 // SCREEN_STRIDE)  # the references only


@pytest.mark.parametrize("sample", [37, 2 * SCREEN_STRIDE, 999])  # between references, a reference, the last pose (after the last reference)
def test_a_near_singular_pose_is_found_wherever_it_is(arm6r, sample):
    _, kinematics = arm6r
    jacobian = _trajectory(1000)
    kinematics._check_conditioning(jacobian, np.zeros((1000, 1)), "test")  # all well conditioned: nothing raised
    jacobian[sample] = _with_condition(jacobian[sample], 1e9)  # the threshold is 1e8
    with pytest.raises(SingularPoseError, match=rf"^sample {sample}: .* condition number 1e\+09 "):
        kinematics._check_conditioning(jacobian, np.zeros((1000, 1)), "test")


def test_an_exactly_singular_reference_falls_back_to_every_pose_its_own_inverse(arm6r):
    _, kinematics = arm6r
    jacobian = _trajectory(100)
    jacobian[SCREEN_STRIDE, :, 0] = 0.0  # a reference pose, rank deficient: its LU fails, and so the references' inverse
    with pytest.raises(SingularPoseError, match=rf"^sample {SCREEN_STRIDE}: "):
        kinematics._check_conditioning(jacobian, np.zeros((100, 1)), "test")
