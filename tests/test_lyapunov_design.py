"""Tests of flnn_sym/design/lyapunov_design.py: A, B (flnn_sym.scenario.state_matrices), P of
the error system (9), the residual check of solve_lyapunov, and the cache policy (read-only
arrays, one clear_caches)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from tolerances import NUMERIC_RTOL

from flnn_sym.caches import clear_caches, registered_caches
from flnn_sym.design import lyapunov_design as ld
from flnn_sym.scenario import LYAP_RTOL, Gains, state_matrices


@pytest.mark.fast
def test_state_matrices_are_those_of_eq9():
    A, B = state_matrices(Gains(kp=4.0, kv=16.0))
    assert np.array_equal(A, [[0, 0, 1, 0], [0, 0, 0, 1], [-4, 0, -16, 0], [0, -4, 0, -16]])
    assert np.array_equal(B, [[0, 0], [0, 0], [1, 0], [0, 1]])


def test_solve_lyapunov_rejects_a_non_hurwitz_A():
    A, _ = state_matrices(Gains(kp=4.0, kv=-16.0))
    with pytest.raises(ValueError, match="not positive definite"):
        ld.solve_lyapunov(A, 10.0 * np.eye(4))


def test_solve_lyapunov_solves_the_equation(paper_scenario):
    A, _ = state_matrices(paper_scenario.gains)
    Q = paper_scenario.matrix("theorem1.Q")
    P = ld.solve_lyapunov(A, Q)
    assert np.linalg.norm(A.T @ P + P @ A + Q) <= NUMERIC_RTOL * np.linalg.norm(Q)


def test_design_numbers_are_those_of_P(paper_scenario):
    design = ld.lyapunov_design(paper_scenario)
    eig = np.linalg.eigvalsh(design.P)
    assert design.lam_min_P == pytest.approx(eig[0], rel=NUMERIC_RTOL)
    assert design.lam_max_P == pytest.approx(eig[-1], rel=NUMERIC_RTOL)
    assert design.PB_norm == pytest.approx(np.linalg.norm(design.P @ design.B), rel=NUMERIC_RTOL)
    assert design.residual <= LYAP_RTOL
    assert np.all(design.eig_A.real < 0)


def test_cached_design_arrays_are_read_only(paper_scenario):
    """lyapunov_design(sc).P[0, 0] += 1 changed P for every later caller."""
    design = ld.lyapunov_design(paper_scenario)
    before = design.P.copy()
    for name in ("A", "B", "Q", "P", "eig_A"):
        array = getattr(design, name)
        with pytest.raises(ValueError, match="read-only"):
            array[0] += 1
    assert np.array_equal(ld.lyapunov_design(paper_scenario).P, before)
    replaced = dataclasses.replace(design, P=before.copy())
    with pytest.raises(ValueError, match="read-only"):
        replaced.P[0, 0] = 0.0
    assert before.flags.writeable  # the caller's own array is copied, not frozen


def test_a_Q_override_is_not_frozen_by_the_design(paper_scenario):
    Q = 2.0 * paper_scenario.matrix("theorem1.Q")
    design = ld.lyapunov_design(paper_scenario, Q=Q)
    assert Q.flags.writeable and not design.Q.flags.writeable
    assert np.array_equal(design.Q, Q)


def test_clear_caches_empties_every_registered_cache(paper_scenario):
    import flnn_sym
    from flnn_sym import trajectory
    from flnn_sym.certify import inertia
    from flnn_sym.design import controller
    from flnn_sym.model import paper as dynamics

    ld.lyapunov_design(paper_scenario)
    controller.controller_functions("ct", paper_scenario.flnn, paper_scenario.trajectory)
    expected = {ld._cached_design, controller.controller_functions, dynamics.model_functions,
                inertia.inertia_bounds, inertia.bound_functions,
                trajectory.trajectory_function, trajectory.trajectory_expressions}
    assert expected <= set(registered_caches())
    assert ld._cached_design.cache_info().currsize > 0
    assert controller.controller_functions.cache_info().currsize > 0
    flnn_sym.clear_caches()
    assert flnn_sym.clear_caches is clear_caches
    assert all(f.cache_info().currsize == 0 for f in registered_caches())
    assert ld.lyapunov_design(paper_scenario).residual <= LYAP_RTOL  # rebuilt on demand


@pytest.mark.fast
def test_disk_cache_dir_follows_the_variable(tmp_path, monkeypatch):
    from flnn_sym.caches import disk_cache_dir

    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    assert disk_cache_dir("tune") == tmp_path / "tune" and disk_cache_dir("") == tmp_path
    for off in ("off", "OFF", " off "):
        monkeypatch.setenv("FLNN_SYM_CACHE_DIR", off)
        assert disk_cache_dir("proofs") is None
    monkeypatch.delenv("FLNN_SYM_CACHE_DIR")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert disk_cache_dir("csim") == tmp_path / "home" / ".cache" / "flnn_sym" / "csim"
