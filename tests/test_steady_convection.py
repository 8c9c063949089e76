"""The grid-only steady convection reference (:mod:`fdmm.verification.steady_convection`).

Reference values: Blankenbach et al. (1989), best estimates of case 1a (Nu = 4.884409,
vrms = 42.864947) and case 2a (Nu = 10.0660, vrms = 480.4334).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdmm.grid import Grid
from fdmm.stokes import StokesSolver
from fdmm.boundary import VelocityBCs
from fdmm.verification.steady_convection import (BLANKENBACH_1A, BLANKENBACH_2A, SteadyConvectionError,
                                                 advection_matrix, steady_1a, steady_2a, viscosities)


@pytest.mark.parametrize("scheme", ["central", "fourth"])
def test_advection_matrix_conserves_and_keeps_a_uniform_field(scheme):
    g = Grid(9, 9)
    rng = np.random.default_rng(3)
    sol = StokesSolver(g, VelocityBCs(), backend="superlu").solve(
        np.ones(g.shape("nodes")), np.ones(g.shape("centres")), rho_vy=rng.normal(size=g.shape("vy")))
    C = advection_matrix(g, sol.vx, sol.vy, scheme)
    n = C.shape[0]
    assert np.abs(np.ones(n) @ C).max() < 1e-14  # what leaves one cell enters its neighbour
    # a uniform field has no net outflow where the discrete divergence vanishes (the Stokes flow's)
    assert np.abs(C @ np.ones(n)).max() < 1e-9 * np.abs(sol.vx).max()
    assert np.abs(C @ rng.normal(size=n)).max() > 1e-3 * np.abs(sol.vx).max()  # and it does advect


def test_below_critical_rayleigh_number_is_conduction():
    s = steady_1a(17, rayleigh=100.0)  # critical: 657.5 (free slip, unit box)
    assert s.nu_top == pytest.approx(1.0, abs=1e-9) and s.nu_bottom == pytest.approx(1.0, abs=1e-9)
    assert s.vrms < 1e-8


def test_blankenbach_1a_converges_at_second_order():
    ref = BLANKENBACH_1A
    errs = {}
    for n in (17, 33):
        s = steady_1a(n)
        assert s.nu_top == pytest.approx(s.nu_bottom, rel=1e-9)  # steady: what enters leaves
        errs[n] = (s.nu_top / ref["nu"] - 1.0, s.vrms / ref["vrms"] - 1.0)
    for k, name in enumerate(("Nu", "vrms")):
        order = math.log2(errs[17][k] / errs[33][k])
        assert 1.8 < order < 2.2, (name, errs, order)
        assert errs[33][k] < 0  # both low at these resolutions (measured -0.66 % and -0.37 % at 33)


def test_no_convergence_is_reported():
    with pytest.raises(SteadyConvectionError, match=r"no convergence in 2 Picard iterations"):
        steady_1a(9, max_iterations=2)


def test_fourth_order_faces_leave_the_stokes_and_conduction_share():
    """Fourth-order advective faces halve the error at 33 nodes (measured -0.341 % against -0.656 % in Nu):
    what is left there is the Stokes and conduction operators' share, which the marker runs also carry."""
    central, fourth = steady_1a(33), steady_1a(33, advection="fourth")
    ref = BLANKENBACH_1A["nu"]
    assert abs(fourth.nu_top / ref - 1) < 0.6 * abs(central.nu_top / ref - 1)
    with pytest.raises(ValueError, match="central, fourth"):
        advection_matrix(Grid(5, 5), np.zeros((4, 5)), np.zeros((5, 4)), "upwind")


def test_viscosities_follow_the_temperature():
    T = np.array([[0.9, 0.7], [0.3, 0.1]])
    eta_s, eta_n = viscosities(T, 1000.0)
    np.testing.assert_allclose(eta_n, 1000.0 ** -T)
    np.testing.assert_allclose(eta_s[0], 1e-3)  # the hot bottom wall
    np.testing.assert_allclose(eta_s[-1], 1.0)  # the cold top
    assert eta_s[1, 1] == pytest.approx(1000.0 ** -T.mean())  # inside: the geometric mean of the four cells
    assert eta_s[1, 0] == pytest.approx(1000.0 ** -0.6)  # a side wall: the two cells beside it


def test_blankenbach_2a_converges_at_second_order():
    """Measured: Nu +8.13 % / +1.83 % / +0.44 %, vrms -11.6 % / -2.65 % / -0.63 % at 33 / 65 / 129 nodes."""
    ref = BLANKENBACH_2A
    errs = {}
    for n in (33, 65):
        s = steady_2a(n)
        assert s.nu_top == pytest.approx(s.nu_bottom, rel=1e-9)
        errs[n] = (s.nu_top / ref["nu"] - 1.0, s.vrms / ref["vrms"] - 1.0)
    for k, name in enumerate(("Nu", "vrms")):
        order = math.log2(errs[33][k] / errs[65][k])
        assert 1.8 < order < 2.4, (name, errs, order)
    assert errs[65][0] > 0 > errs[65][1] and abs(errs[65][0]) < 0.03 and abs(errs[65][1]) < 0.03


def test_the_command_prints_each_case(capsys):
    from fdmm.verification.steady_convection import main

    assert main(["--nodes", "17", "--advection", "central", "--case", "1a", "1b"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[1:]]
    assert [r[:3] for r in rows] == [["1a", "central", "17"], ["1b", "central", "17"]]
    # Ra 1e5 against 1e4: Nu about twice (the references: 10.53 / 4.88), vrms 4.5 times (193.2 / 42.86)
    assert float(rows[1][4]) > 1.8 * float(rows[0][4]) and float(rows[1][10]) > 4.0 * float(rows[0][10])
