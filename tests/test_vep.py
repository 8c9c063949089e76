"""Maxwell viscoelasticity and Drucker-Prager plasticity (fdmm.elasticity, fdmm.plasticity, fdmm.rheology).

The model: homogeneous pure shear of a unit square (nondimensional, no gravity), the velocity
``vx = e x``, ``vy = -e y`` (``e = 1``) prescribed on all four sides, so that the strain rate is
``exx = 1`` everywhere whatever the viscosity; one material with ``eta = 1`` and ``G = 1``.

* Maxwell stress build-up (the issue's reference): ``tau_xx(t) = 2 eta e (1 - exp(-G t / eta))``.
  The backward-Euler update ``tau_n = chi tau_{n-1} + 2 eta_ve e`` with ``chi = eta / (eta + G dt)``
  is first order in ``dt``: the error at ``t = 1`` must halve with ``dt`` (observed order > 0.9).
* Relaxation: with the boundary velocity stopped the stress decays as ``exp(-G t / eta)``.
* Visco-elasto-plastic: von Mises ``C = 1``: the stress follows the Maxwell curve of the same steps
  exactly until it reaches ``C``, then stays at ``C`` within 1e-6; the plastic strain grows at
  ``e - C / (2 eta)`` (the viscous part of the strain rate is ``tau / (2 eta)``, the elastic part 0).
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from fdmm.config import load_model
from fdmm.elasticity import history_force, rotate
from fdmm.grid import Grid
from fdmm.plasticity import PhasePlasticity, return_map
from fdmm.stepping import Model

from model_texts import nondimensional_box


def pure_shear(dt: float, extra: str = "", steps: int = 10, nodes: int = 11, rate: float = 1.0,
               sides: dict | None = None) -> str:
    """The model file of the module notes, with ``extra`` lines in the material table (``sides``: the
    velocity of each side, ``{"left": "{kind = ...}", ...}``, instead of the pure shear at ``rate``)."""
    sides = sides or {
        "left": f'{{kind = "velocity", vx = {-0.5 * rate}, vy = "{-rate} * y"}}',
        "right": f'{{kind = "velocity", vx = {0.5 * rate}, vy = "{-rate} * y"}}',
        "bottom": f'{{kind = "velocity", vx = "{rate} * x", vy = {0.5 * rate}}}',
        "top": f'{{kind = "velocity", vx = "{rate} * x", vy = {-0.5 * rate}}}'}
    boundary = "\n".join(f"{side} = {sides[side]}" for side in ("left", "right", "bottom", "top"))
    return nondimensional_box(nodes, -0.5, 0.5) + f"""[materials.rock]
density = 1.0
viscosity = 1.0
shear_modulus = 1.0
{extra}
[boundary.velocity]
{boundary}
[markers]
per_cell = 4
[solver]
backend = "superlu"
[elasticity]
time_step = {dt}
[time]
steps = {steps}
max_dt = {dt}
courant = 1.0
"""


def build(text: str) -> Model:
    return Model(load_model(tomllib.loads(text)))


def history(model: Model, steps: int, field: str = "tau_xx") -> list[tuple[float, float, float]]:
    """``(time, mean, spread)`` of a marker field after each of ``steps`` steps."""
    out = []
    for _ in range(steps):
        model.advance()
        v = model.markers[field]
        out.append((model.time, float(v.mean()), float(np.ptp(v))))
    return out


def maxwell_exact(t: float) -> float:
    return 2.0 * (1.0 - math.exp(-t))


def test_maxwell_build_up_first_order_in_dt():
    errors = []
    for dt in (0.1, 0.05, 0.025):
        h = history(build(pure_shear(dt)), int(round(1.0 / dt)))
        t, mean, spread = h[-1]
        assert t == pytest.approx(1.0)
        assert spread < 1e-12  # homogeneous: every marker carries the same stress
        errors.append(abs(mean - maxwell_exact(t)))
        # The discrete recursion itself, step by step (chi and eta_ve of the module notes).
        chi, eta_ve, tau = 1.0 / (1.0 + dt), dt / (1.0 + dt), 0.0
        for _, m, _ in h:
            tau = chi * tau + 2.0 * eta_ve
            assert m == pytest.approx(tau, rel=1e-10)
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(o > 0.9 for o in orders), (errors, orders)


def test_stress_relaxes_when_the_flow_stops():
    dt = 0.05
    model = build(pure_shear(dt))
    history(model, 20)  # build up to tau_xx(1)
    tau0 = float(model.markers["tau_xx"].mean())
    stopped = build(pure_shear(dt, rate=0.0))
    stopped.markers = model.markers  # the stressed markers, now with the boundary at rest
    h = history(stopped, 20)
    # Backward Euler of d tau / dt = -G tau / eta: tau_n = tau0 / (1 + dt)^n; exp(-t) to first order.
    for n, (t, mean, _) in enumerate(h, start=1):
        assert mean == pytest.approx(tau0 / (1.0 + dt) ** n, rel=1e-9)
    assert abs(h[-1][1] - tau0 * math.exp(-1.0)) < 0.02 * tau0


def test_build_up_to_yield_stays_at_the_yield_stress():
    dt = 0.05
    plastic = build(pure_shear(dt, "plasticity = {cohesion = 1.0}"))
    elastic = build(pure_shear(dt))
    hp, he = history(plastic, 40), history(elastic, 40)
    reached = False
    for (t, p, _), (_, e, _) in zip(hp, he):
        if e < 1.0:
            assert p == pytest.approx(e, rel=1e-12)  # below yield: the Maxwell curve
        else:
            reached = True
            assert abs(p - 1.0) <= 1e-6  # above: the yield stress
    assert reached
    yielded = plastic.markers["yielding"]
    assert yielded.dtype == np.int8 and yielded.all()
    # Plastic strain: e - C / (2 eta) = 0.5 per unit time while yielding.
    strain = plastic.markers["plastic_strain"]
    assert np.ptp(strain) < 1e-12
    steps_yielding = sum(1 for _, e, _ in he if e >= 1.0)
    assert float(strain.mean()) == pytest.approx(0.5 * dt * steps_yielding, rel=0.05)


def test_regularised_yield_reaches_its_steady_stress():
    """With ``eta_vp`` the steady stress solves ``tau = C + 2 eta_vp (e - tau / (2 eta))`` (elastic rate 0)."""
    eta_vp = 0.1
    model = build(pure_shear(0.05, f"plasticity = {{cohesion = 1.0, regularisation = {eta_vp}}}", steps=80))
    h = history(model, 80)
    steady = (1.0 + 2.0 * eta_vp) / (1.0 + eta_vp)  # tau (1 + eta_vp / eta) = C + 2 eta_vp e
    assert h[-1][1] == pytest.approx(steady, rel=1e-4)


def test_drucker_prager_yield_stress_and_softening():
    from fdmm.config.rheology import PlasticityConfig

    cfg = PlasticityConfig(cohesion=2.0, friction=30.0, cohesion_softened=1.0, friction_softened=10.0,
                           softening_strain=(0.5, 1.5))
    pp = PhasePlasticity.from_configs([None, cfg])
    phase = np.array([1, 1, 1, 1, 0])
    strain = np.array([0.0, 1.0, 3.0, 1.0, 0.0])
    P = np.array([10.0, 10.0, 10.0, -5.0, 10.0])
    tau_y = pp.yield_stress(phase, strain, P)
    rad = math.radians
    assert tau_y[0] == pytest.approx(2.0 * math.cos(rad(30)) + 10.0 * math.sin(rad(30)), rel=1e-14)
    assert tau_y[1] == pytest.approx(1.5 * math.cos(rad(20)) + 10.0 * math.sin(rad(20)), rel=1e-14)
    assert tau_y[2] == pytest.approx(1.0 * math.cos(rad(10)) + 10.0 * math.sin(rad(10)), rel=1e-14)
    assert tau_y[3] == pytest.approx(1.5 * math.cos(rad(20)), rel=1e-14)  # tension: P taken as 0
    assert tau_y[4] == np.inf  # a phase without plasticity never yields
    assert pp.needs_pressure
    # Without softening the per-phase path gives the same numbers as the softening arithmetic.
    plain = PhasePlasticity.from_configs([None, PlasticityConfig(cohesion=2.0, friction=30.0)])
    assert pp.softens and not plain.softens
    tau_plain = plain.yield_stress(phase, strain, P)
    assert tau_plain[4] == np.inf and tau_plain[0] == pytest.approx(tau_y[0], rel=1e-15)
    assert tau_plain[3] == pytest.approx(2.0 * math.cos(rad(30)), rel=1e-15)
    assert np.array_equal(tau_plain[:4], np.full(4, 2.0 * math.cos(rad(30))) + np.maximum(P[:4], 0) * math.sin(rad(30)))


def test_return_map_limits_the_stress():
    eta_ve = np.array([1.0, 1.0, 2.0])
    e = np.array([1.0, 0.2, 1.0])
    tau_y = np.array([1.0, 1.0, 1.0])
    eta, yielding, rate = return_map(eta_ve, e, tau_y, np.zeros(3))
    assert yielding.tolist() == [True, False, True]
    assert 2 * eta[0] * e[0] == pytest.approx(1.0) and 2 * eta[2] * e[2] == pytest.approx(1.0)
    assert eta[1] == 1.0 and rate[1] == 0.0
    assert rate[0] == pytest.approx(1.0 - 1.0 / 2.0) and rate[2] == pytest.approx(1.0 - 1.0 / 4.0)


def test_rotation_keeps_the_invariant_and_composes():
    rng = np.random.default_rng(3)
    txx, txy = rng.normal(size=50), rng.normal(size=50)
    a, b = rotate(txx, txy, np.full(50, 0.3))
    assert np.allclose(a ** 2 + b ** 2, txx ** 2 + txy ** 2, rtol=1e-14)
    c, d = rotate(*rotate(txx, txy, np.full(50, 0.1)), np.full(50, 0.2))
    assert np.allclose(c, a, atol=1e-14) and np.allclose(d, b, atol=1e-14)
    # A quarter turn swaps the principal axes: tau_xx -> -tau_xx.
    e, f = rotate(np.ones(1), np.zeros(1), np.full(1, math.pi / 2))
    assert e[0] == pytest.approx(-1.0) and abs(f[0]) < 1e-15


def test_history_force_is_the_divergence_of_the_stress():
    g = Grid(9, 7, 0.0, 1.0, 0.0, 1.0)
    X, Y = np.meshgrid(g.xc, g.yc)
    sxx = X ** 2 + 3 * Y  # linear derivatives: the differences are exact
    XN, YN = np.meshgrid(g.xv, g.yv)
    sxy = 2 * XN * YN + 1.0
    fx, fy = history_force(g, sxx, sxy)
    xvx, yvx = np.meshgrid(g.xv, g.yc)
    assert np.allclose(fx[:, 1:-1], (2 * xvx + 2 * xvx)[:, 1:-1], atol=1e-12)  # d(x^2)/dx + d(2xy)/dy
    xvy, yvy = np.meshgrid(g.xc, g.yv)
    assert np.allclose(fy[1:-1, :], (2 * yvy - 3)[1:-1, :], atol=1e-12)      # d(2xy)/dx - d(sxx)/dy
    assert not fx[:, [0, -1]].any() and not fy[[0, -1], :].any()
    fx0, _ = history_force(g, sxx, sxy, {"bottom": True})
    assert not np.allclose(fx0[0, 1:-1], fx[0, 1:-1])  # a free-slip wall carries no shear stress


def test_a_visco_elasto_plastic_run_writes_its_fields_and_restarts_bit_for_bit(tmp_path):
    """The markers carry the stress and plastic strain; the checkpoint keeps the last step's strain rate
    (the first iterate of the next step), so a restarted run repeats the uninterrupted one exactly."""
    from fdmm.checkpoint import load_checkpoint
    import pyvista as pv

    from fdmm.runner import Runner

    text = pure_shear(0.05, "plasticity = {cohesion = 0.5, regularisation = 0.01}", steps=8) + """
[output]
every = 4
png = false
fields = ["eta_s", "plastic_strain", "yielding", "tau_II"]
checkpoint_every = 4
"""
    cfg = load_model(tomllib.loads(text))
    model = Model(cfg)
    one = Runner(model, tmp_path / "one").run(steps=8, quiet=True)
    first = Runner(Model(cfg), tmp_path / "two").run(steps=4, quiet=True)
    state = load_checkpoint(first.last_checkpoint)
    assert state.strain_rate_xx is not None and state.strain_rate_xy is not None
    assert {"tau_xx", "tau_xy", "plastic_strain", "yielding"} <= set(state.markers.fields)
    second = Runner.from_checkpoint(first.last_checkpoint).run(steps=4, quiet=True)
    keep = [k for k in one.rows[-1] if not k.startswith("t_")]
    assert [[r[k] for k in keep] for r in one.rows] == [[r[k] for k in keep] for r in second.rows]
    arrays = pv.read(tmp_path / "one" / "fields_000008.vti").cell_data
    stress = np.hypot(model.markers["tau_xx"], model.markers["tau_xy"])  # homogeneous
    assert np.allclose(arrays["tau_II"], stress.mean(), rtol=1e-12)
    assert 0.5 < stress.mean() < 0.5 + 2 * 0.01 * 1.5  # above yield by at most 2 eta_vp e_eff
    assert np.all(arrays["yielding"] == 1.0) and np.all(arrays["plastic_strain"] > 0)


def rigid_rotation(omega: float, dt: float, steps: int) -> str:
    """A unit square in rigid rotation ``vx = -omega y``, ``vy = omega x`` (prescribed on every side), stiff
    (``eta = 1e12``, ``G = 1``: the Maxwell decay ``exp(-G t / eta)`` is below 1e-11 over the run)."""
    vel = f'{{kind = "velocity", vx = "{-omega} * y", vy = "{omega} * x"}}'
    sides = dict.fromkeys(("left", "right", "bottom", "top"), vel)
    return pure_shear(dt, steps=steps, sides=sides).replace("viscosity = 1.0", "viscosity = 1e12")


def test_a_rigidly_rotating_stress_turns_with_the_material():
    """Jaumann: the stress turns with the material, ``tau_xx = cos(2 w t)``, ``tau_xy = sin(2 w t)`` from
    ``tau_xx = 1``, its invariant unchanged. The rotation of a step is the exact finite rotation by
    ``omega dt`` (fdmm.elasticity.rotate), and the grid's rotation rate is exact for a rigid rotation, so the
    error is round-off at every step size (a first-order update ``dt (W tau - tau W)`` would leave an error
    of order ``omega dt`` per unit time)."""
    omega = 0.5
    for dt in (0.2, 0.1):
        steps = int(round(1.0 / dt))
        model = build(rigid_rotation(omega, dt, steps))
        model.markers["tau_xx"][:] = 1.0
        for _ in range(steps):
            model.advance()
        t = model.time
        txx, txy = model.markers["tau_xx"], model.markers["tau_xy"]
        assert np.allclose(txx, math.cos(2 * omega * t), atol=1e-9), (dt, txx.min(), txx.max())
        assert np.allclose(txy, math.sin(2 * omega * t), atol=1e-9)
        assert np.allclose(np.hypot(txx, txy), 1.0, atol=1e-9)


def test_subgrid_stress_diffusion_relaxes_marker_noise_only():
    """``elasticity.stress_diffusion`` relaxes each marker towards the grid's stress: a uniform stress is
    untouched, marker-scale noise relaxes by ``1 - exp(-d dt G / eta)`` more per step (here ``d dt G / eta =
    0.05``: about 5 % of the noise's departure from the grid's stress)."""
    dt = 0.05
    rng = np.random.default_rng(0)
    spread = {}
    for d in (0.0, 1.0):
        text = pure_shear(dt, rate=0.0).replace("[time]", f"[time]").replace(
            "[elasticity]\n", f"[elasticity]\nstress_diffusion = {d}\n")
        model = build(text)
        noise = rng.normal(scale=0.1, size=len(model.markers))
        model.markers["tau_xx"][:] = 1.0 + noise
        model.advance()
        spread[d] = float(np.std(model.markers["tau_xx"] - model.markers["tau_xx"].mean()))
        uniform = build(text)
        uniform.markers["tau_xx"][:] = 1.0
        uniform.advance()
        assert np.allclose(uniform.markers["tau_xx"], 1.0 / (1.0 + dt), rtol=1e-12)  # relaxation only
    assert spread[1.0] < 0.99 * spread[0.0], spread


def test_maxwell_viscosity_of_viscous_markers_warns_nothing():
    """``Z = inf`` (no shear modulus) gives ``eta`` exactly, without an invalid-value warning: the
    former ``np.where`` formed ``inf / inf`` for every viscous marker of a plastic model."""
    import warnings

    from fdmm.elasticity import maxwell

    eta = np.array([1.0, 2.0, 3.0])
    Z = np.array([np.inf, 1.0, 3.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = maxwell(eta, Z)
        assert maxwell(eta, np.full(3, np.inf)).tolist() == eta.tolist()
    assert out[0] == 1.0 and out[1] == pytest.approx(2.0 / 3.0, rel=1e-15) and out[2] == pytest.approx(1.5, rel=1e-15)
