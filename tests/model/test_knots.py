"""The per-knot kernels: the compiled and the numpy backend agree, and both match Pinocchio and
finite differences."""

import numpy as np
import pytest

from juggle.model import codegen
from juggle.model.dynamics import Dynamics
from juggle.model.kinematics import Kinematics
from juggle.model.knots import EX, EY, EZ, TAU, XD, XDD, KnotModel, X
from tests.conftest import random_states


@pytest.fixture(scope="module")
def compiled(robot):
    return KnotModel(robot, "compiled")


@pytest.fixture(scope="module")
def numpy_knots(robot):
    return KnotModel(robot, "numpy")


def _states(robot, rng, n):
    return np.hstack(random_states(robot, rng, n))


def test_the_compiled_backend_is_built_and_agrees_with_numpy(robot, compiled, numpy_knots,
                                                             rng):
    assert compiled.backend == "compiled" and numpy_knots.backend == "numpy"
    s = _states(robot, rng, 21)  # more than one chunk of the Jacobian kernel
    vc, jc = compiled.jacobians(s)
    vn, jn = numpy_knots.jacobians(s)
    np.testing.assert_allclose(vc, vn, rtol=1e-11, atol=1e-10)
    np.testing.assert_allclose(jc, jn, rtol=1e-10, atol=1e-9)
    w = rng.normal(size=(21, 18))
    np.testing.assert_allclose(compiled.weighted_hessians(s, w),
                               numpy_knots.weighted_hessians(s, w), rtol=1e-10, atol=1e-8)
    many = _states(robot, rng, 150)  # more than two chunks of the values kernel
    np.testing.assert_allclose(compiled.values(many), numpy_knots.values(many), rtol=1e-11,
                               atol=1e-10)


def test_values_are_pinocchios(robot, compiled, rng):
    kin, dyn = Kinematics(robot), Dynamics(robot)
    s = _states(robot, rng, 5)
    v = compiled.values(s)
    for i in range(5):
        q, qd, qdd = s[i, :4], s[i, 4:8], s[i, 8:]
        st = kin.state(q, qd, qdd)
        np.testing.assert_allclose(v[i, X], st.x, atol=1e-12)
        np.testing.assert_allclose(v[i, XD], st.xd, atol=1e-12)
        np.testing.assert_allclose(v[i, XDD], st.xdd, atol=1e-10)
        rot = kin.pose(q).rotation
        np.testing.assert_allclose(np.stack([v[i, EX], v[i, EY], v[i, EZ]], axis=1), rot,
                                   atol=1e-12)
        np.testing.assert_allclose(v[i, TAU], dyn.inverse(q, qd, qdd), atol=1e-9)


def test_jacobian_and_weighted_hessian_match_finite_differences(robot, compiled, rng):
    s = _states(robot, rng, 1)[0]
    _, jac = compiled.jacobians(s[None])
    w = rng.normal(size=18)
    hess = compiled.weighted_hessians(s[None], w[None])[0]
    h = 1e-6
    fd_j = np.empty((22, 12))
    fd_h = np.empty((12, 12))
    for k in range(12):
        e = np.zeros(12)
        e[k] = h
        plus, minus = compiled.values((s + e)[None])[0], compiled.values((s - e)[None])[0]
        fd_j[:, k] = (plus - minus) / (2 * h)
        jp = compiled.jacobians((s + e)[None])[1][0]
        jm = compiled.jacobians((s - e)[None])[1][0]
        fd_h[:, k] = w @ ((jp - jm)[:18] / (2 * h))
    np.testing.assert_allclose(jac[0], fd_j, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(hess, fd_h, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(hess, hess.T, atol=1e-9)


def test_without_a_compiler_auto_falls_back_to_numpy(robot, monkeypatch, tmp_path):
    """No compiler: ``auto`` uses numpy and says why; ``compiled`` is an error naming it."""
    monkeypatch.setenv("JUGGLE_CACHE", str(tmp_path))  # nothing cached there
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    km = KnotModel(robot, "auto")
    assert km.backend == "numpy" and "no-such-compiler" in km.reason
    with pytest.raises(RuntimeError, match="compiled knot kernels unavailable"):
        KnotModel(robot, "compiled")
    monkeypatch.setenv("JUGGLE_NO_CODEGEN", "1")
    assert KnotModel(robot, "auto").reason == "JUGGLE_NO_CODEGEN is set"
    with pytest.raises(ValueError, match="backend 'fast'"):
        KnotModel(robot, "fast")


def test_a_library_in_the_cache_is_used_without_building(robot, compiled, monkeypatch):
    """A second model finds the compiled library: no compiler is needed any more."""
    monkeypatch.setenv("CC", "/no/such/compiler-either")
    assert codegen.compiler() == ["/no/such/compiler-either"]
    again = KnotModel(robot, "compiled")
    assert again.backend == "compiled"
