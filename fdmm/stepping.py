"""One time step of a marker model (the paper's Section 2.2, steps 1-11).

Data flow of :meth:`Model.advance`::

    markers --properties (fdmm.materials)--> per-marker density, viscosity, ...
              (T, the previous step's pressure and, for creep laws, its e_II at the markers)
    markers --interpolator.to_grid--> eta_s (nodes), eta_n (centres), rho (vx, vy points),
                                     rho Cp, k, H, T (centres; thermal models)
    grid fields --stokes--> vx, vy, p
    (creep laws) Picard iterations (fdmm.nonlinear): e_II (and P) of the iterate -> markers' viscosity
              -> eta_s, eta_n -> nonlinear residual; solve again until it is below nonlinear.rtol / atol
    vx, vy --invariants (fdmm.invariants)--> e_II at the centres (creep laws: the next step's first iterate)
    dt = min(Courant limit, max_dt, time left)
    (thermal) heating terms -> energy solve -> dT on the grid; if max |dT| exceeds the
              allowed change, dt is cut in proportion and the energy step repeated
    dT --interpolator.to_markers--> markers' T (+ optional subgrid diffusion, fdmm.subgrid)
    (thermal) diagnostics: Nusselt numbers, heat content, heating, heat flow per side
    vx, vy --advection (RK4)--> marker positions; population control

In the paper's numbering (Section 2.2): the heating terms are step 4, the Courant step 6,
the implicit energy solve with the temperature-change limit steps 5 and 7, and the
interpolation of the change to the markers step 8 (docs/thermal.md). A free surface
(:mod:`fdmm.free_surface`) plans the step's dt before the solves and moves after the markers.

Nothing here prints, plots or writes files: the runner (:mod:`fdmm.runner`) does that.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from fdmm import interpolators
from fdmm import subgrid, threads
from fdmm.advection import MarkerAdvector, courant_dt
from fdmm.config import ModelConfig, initial_temperature, layout_phase
from fdmm.config.evaluated import check_layout_predicates, check_temperature_boundary, check_velocity_boundary
from fdmm.free_surface import FreeSurface
from fdmm.fields import OPTIONAL_SOURCES, GridFields, interpolated_fields
from fdmm.invariants import Invariants, invariants
from fdmm.markers import Markers
from fdmm.materials import MaterialTable, check_viscosity_span, limit_viscosity
from fdmm.memory import check_fits
from fdmm.newton import iterate
from fdmm.nonlinear import PicardResult
from fdmm.population import control_population
from fdmm.pressure import lithostatic_pressure, total_pressure
from fdmm.rheology import Rheology, start_rates
from fdmm.stokes import StokesSolution, StokesSolver

#: Columns of ``diagnostics.csv``, in order.
DIAGNOSTIC_COLUMNS = [
    "step", "time", "dt", "vrms", "vmax", "markers", "markers_added", "markers_removed", "stokes_residual",
    "t_properties", "t_to_grid", "t_solve", "t_energy", "t_to_markers", "t_advect", "t_population", "t_output",
    "repeats", "T_mean", "T_max_change", "heat_content", "nu_top", "nu_bottom",
    "dt_courant", "heating", "heat_flow_left", "heat_flow_right", "heat_flow_bottom", "heat_flow_top",
    "heat_content_start", "subgrid_max_change", "steady_change", "eta_cut_min", "eta_cut_max",
    "nonlinear_iterations", "nonlinear_residual", "nonlinear_unconverged", "nonlinear_inner",
    "topography_max", "topography_min", "topography_mean", "surface_eroded", "surface_deposited",
    "stokes_iterations", "markers_added_support", "support_fallback", "increment_defect",
]
#: Most repeats of a step's energy solve with a proportionally smaller ``dt``.
MAX_REPEATS = 20
#: A largest velocity below this fraction of the model's velocity scale is round-off: the model is at rest.
#: (A uniform-density falling block: round-off 1e-23 m/s against a scale of 8e-6 m/s, 1e-18 of it; the
#: sinking block with a 3 % density contrast moves at 1e-4 of it.)
AT_REST = 1e-10


@dataclass
class EnergyStep:
    """The accepted energy solve of a step (see :meth:`Model._energy`).

    Attributes
    ----------
    result : fdmm.energy.EnergyResult
    dt : float
        The step used (the Courant step, cut if the temperature change was too large).
    repeats : int
        How many times the solve was repeated with a smaller ``dt``.
    heating : float
        Total heat production ``sum(H) dx dy`` during the step (W per unit depth in SI).
    """

    result: Any
    dt: float
    repeats: int
    heating: float


@dataclass
class StepResult:
    """Diagnostics of one step (one row of ``diagnostics.csv``), its Stokes solution and grid fields.

    ``nonlinear`` holds the step's nonlinear iterations (:class:`fdmm.nonlinear.PicardResult`: the
    residual history, ``residuals``); ``None`` for a snapshot.
    """

    row: dict
    solution: StokesSolution
    fields: GridFields
    nonlinear: PicardResult | None = None


class Model:
    """A marker model built from a validated model file, advanced one step at a time.

    Parameters
    ----------
    config : ModelConfig
        The validated model (:func:`fdmm.config.load_model`).
    markers : Markers, optional
        Start from these markers (a restart); default: seed them from the model file.
    rng_state : dict, optional
        State of the population-control random generator (a restart).
    """

    def __init__(self, config: ModelConfig, markers: Markers | None = None, rng_state: dict | None = None):
        self.config = config
        check_fits(config, markers)  # refuse a model too large for memory before allocating it
        self.grid = config.grid()
        #: The numba and MKL thread counts this model set (by its size unless asked; :mod:`fdmm.threads`).
        self.threads = threads.configure((self.grid.nx - 1) * (self.grid.ny - 1))
        self.materials = MaterialTable.from_config(config)
        self.interpolator = interpolators.create(config.interpolator.name, dict(config.interpolator.params))
        self.averaging = config.interpolator.viscosity_averaging
        self.thermal = bool(config.physics.energy)
        self.time = 0.0
        self.step = 0
        mc = config.markers
        self.min_per_cell, self.max_per_cell = mc.limits
        self.rng = np.random.default_rng(mc.seed + 7919)
        if rng_state is not None:
            self.rng.bit_generator.state = rng_state
        check_velocity_boundary(config, self.grid, 0.0)
        if self.thermal:
            check_temperature_boundary(config, self.grid, 0.0)
        if markers is None:
            markers = Markers.seed(self.grid, mc.per_cell, mc.layout, mc.seed)
            check_layout_predicates(config, markers.x, markers.y)
            phase = layout_phase(config, markers.x, markers.y)
            markers.add_field("phase", dtype=np.int32, values=phase)
            if self.thermal or self.materials.needs_temperature():
                markers.add_field("T", values=initial_temperature(config, markers.x, markers.y, phase))
        self.markers = markers
        self.markers.sort(self.grid)
        #: The total pressure of the last step's Stokes solve at the cell centres (:mod:`fdmm.pressure`),
        #: which pressure-dependent laws take at the next step; ``None`` before the first step (and after
        #: a restart from a checkpoint without it): the lithostatic pressure is taken then. Kept (and
        #: checkpointed) only when a law needs it.
        self.pressure: np.ndarray | None = None
        self.needs_pressure = self.materials.needs_pressure()
        #: The strain-rate invariant ``e_II`` of the last step's Stokes solve at the cell centres
        #: (:mod:`fdmm.invariants`), which the creep laws take at the next step; ``None`` before the
        #: first step (the laws take their ``e_ref`` then) and in models without a creep law.
        self.strain_rate: np.ndarray | None = None
        self.needs_strain_rate = self.materials.needs_strain_rate()
        #: Elasticity and plasticity (:mod:`fdmm.rheology`), ``None`` in a viscous model; its first
        #: iterate takes the last step's strain rate ``(exx - eyy)/2`` and ``exy`` at the centres.
        self.rheology = Rheology.from_config(config)
        self.strain_rate_xx: np.ndarray | None = None
        self.strain_rate_xy: np.ndarray | None = None
        if self.rheology is not None:
            self.rheology.add_marker_fields(markers)
            self.needs_pressure = self.needs_pressure or self.rheology.needs_pressure
        #: Whether a step iterates: its system depends on its solution (creep laws, plasticity).
        self.iterates = self.needs_strain_rate or (self.rheology is not None and self.rheology.plastic)
        self.stokes = StokesSolver(self.grid, config.velocity_bcs(0.0), backend=config.solver.backend,
                                   tolerance=config.solver.tolerance, solver_options=config.solver.petsc)
        #: The free surface (sticky air, FSSA, the tracked surface; :mod:`fdmm.free_surface`), or None.
        self.free_surface = None if config.free_surface is None else FreeSurface(config, self.grid)
        #: Markers raised to ``physics.eta_min`` and lowered to ``physics.eta_max`` by the last evaluation.
        self.viscosity_cut = [0, 0]
        self.advector = MarkerAdvector(self.grid, "rk4")
        self.energy = None
        self.heating_terms: list = []
        if self.thermal:
            from fdmm.energy import EnergySolver

            self.energy = EnergySolver(self.grid, config.temperature_bcs(0.0), config.solver.backend, config.time.energy_theta)
            self.heating_terms = self._heating_terms()
            self.nusselt_k_ref = self._nusselt_k_ref()
        #: Every input the heating terms declare, and the optional centre fields that takes
        #: (:func:`fdmm.fields.interpolated_fields`).
        self.heating_requires = frozenset(r for t in self.heating_terms for r in t.requires)
        self.heating_fields = interpolated_fields(self.heating_requires)

    def refill_markers(self, min_per_cell: int | None = None):
        """Apply population control once, outside a step (a restart on another grid).

        A checkpoint continued on a finer grid carries the coarse run's markers, so the
        new cells hold fewer than ``min_per_cell``; this fills them (new markers copy the
        nearest marker's fields, :mod:`fdmm.population`) and thins over-full cells, before
        the first step interpolates to the grid.

        Parameters
        ----------
        min_per_cell : int, optional
            Fill to this many markers per cell this once (e.g. ``markers.per_cell`` to
            re-seed densely); default the model's own minimum. Later steps keep the
            model's limits.

        Returns
        -------
        fdmm.population.PopulationReport
        """
        lo = self.min_per_cell if min_per_cell is None else int(min_per_cell)
        report = control_population(self.markers, self.grid, lo, max(lo, self.max_per_cell), self.rng,
                                    self.config.markers.outside, self.interpolator)
        self.markers.sort(self.grid)
        return report

    # ------------------------------------------------------------------ pieces
    def _heating_terms(self) -> list:
        from fdmm.heating import AdiabaticHeating, Radiogenic, ShearHeating

        ph = self.config.physics
        terms = []
        if ph.radiogenic_heating:
            terms.append(Radiogenic())
        if ph.shear_heating:
            terms.append(ShearHeating(self.config.velocity_bcs(self.time)))
        if ph.adiabatic_heating:
            terms.append(AdiabaticHeating(ph.adiabatic_form if ph.adiabatic_form == "hydrostatic" else "pressure",
                                          gravity=ph.gravity))
        return terms

    def _nusselt_k_ref(self) -> float | None:
        """Reference conductivity of the Nusselt numbers (None: no fixed top and bottom temperatures).

        The mean of the background material's conductivity over the temperature range,
        ``(1/dT) int_Ttop^Tbottom k(T) dT`` (Gauss-Legendre, 16 points): the purely
        conductive steady state of a layer with that ``k(T)`` carries exactly the flux
        ``k_ref dT / H``, so it has ``Nu = 1`` also when ``k`` depends on temperature.
        """
        bc = self.config.boundary.temperature
        if bc["top"].kind != "fixed" or bc["bottom"].kind != "fixed":
            return None
        g = self.grid
        t_top = float(np.mean(bc["top"].values(g.xc, np.full(g.nx - 1, g.y1))))
        t_bot = float(np.mean(bc["bottom"].values(g.xc, np.full(g.nx - 1, g.y0))))
        law = self.config.material(self.config.model.background).conductivity
        z, w = np.polynomial.legendre.leggauss(16)
        T = 0.5 * (t_top + t_bot) + 0.5 * (t_bot - t_top) * z
        return float(0.5 * np.sum(w * law.evaluate(T)))

    def reset_solver_analysis(self) -> None:
        """Make the next Stokes and energy solves redo the symbolic analysis.

        Called at every checkpoint, so that a restarted run (which necessarily starts with
        a fresh analysis) and an uninterrupted run factorise identically: restarts repeat
        bit for bit.
        """
        self.stokes.reset_analysis()
        if self.energy is not None:
            self.energy.reset_analysis()

    def marker_properties(self) -> dict[str, np.ndarray]:
        """Evaluate the material laws on the markers."""
        props = ["density", "viscosity"]
        if self.thermal:
            props += ["conductivity", "heat_capacity", "radiogenic_heat", "expansivity"]
        T = self.markers.fields.get("T")
        P = self.marker_pressure() if self.needs_pressure else None
        E = self.marker_strain_rate() if self.needs_strain_rate and self.rheology is None else None
        out = self.materials.evaluate(self.markers.fields["phase"], T, P, properties=props, e_II=E)
        out["viscosity"] = self.limited_viscosity(out["viscosity"])
        return out

    def limited_viscosity(self, eta: np.ndarray) -> np.ndarray:
        """The markers' viscosity ``eta`` with the cut-offs applied (counted in :attr:`viscosity_cut`) and
        its span checked (:meth:`check_viscosity_span`)."""
        ph = self.config.physics
        eta, *self.viscosity_cut = limit_viscosity(eta, ph.eta_min, ph.eta_max)
        self.check_viscosity_span(eta)
        return eta

    def check_viscosity_span(self, eta: np.ndarray) -> None:
        """Refuse markers' viscosities that span more than ``1/eps`` (:func:`fdmm.materials.check_viscosity_span`)."""
        check_viscosity_span(eta, self.materials.names, self.markers.fields["phase"], self.config.units.si)

    def marker_pressure(self, grid_p: np.ndarray | None = None) -> np.ndarray:
        """The pressure the material laws take at the markers (Pa in SI models).

        ``grid_p`` (at the cell centres; default: the total pressure of the previous step's Stokes
        solve, :attr:`pressure`), interpolated to the markers' present positions by the model's
        interpolator (``to_markers``; ``mic``: bilinear from the centres, Gerya 2010); before the
        first step, or after a restart from a checkpoint that holds no pressure, the lithostatic
        pressure of the markers' density (:func:`fdmm.pressure.lithostatic_pressure`).
        """
        g, m = self.grid, self.markers
        grid_p = self.pressure if grid_p is None else grid_p
        if grid_p is None:
            rho = self.materials.evaluate_property("density", m.fields["phase"], m.fields.get("T"))
            grid_p = lithostatic_pressure(g, self.interpolator.to_grid(m, rho, g, "vy"),
                                          self.config.physics.gravity[1])
        return self.interpolator.to_markers(grid_p, g, "centres", m)

    def marker_strain_rate(self, grid_e: np.ndarray | None = None) -> np.ndarray | None:
        """The strain-rate invariant the creep laws take at the markers (1/s in SI models), or ``None``.

        ``grid_e`` (at the cell centres; default: the invariant ``e_II`` of the previous step's
        Stokes solve, :attr:`strain_rate`), interpolated to the markers' present positions by the
        model's interpolator (``to_markers``, as :meth:`marker_pressure`) and kept ``>= 0``.
        ``None`` before the first solve: the laws take their reference strain rate ``e_ref``
        (:mod:`fdmm.creep`). The default is the first Picard iterate of a step;
        :func:`fdmm.nonlinear.picard` iterates from it.
        """
        grid_e = self.strain_rate if grid_e is None else grid_e
        if grid_e is None:
            return None
        return np.maximum(self.interpolator.to_markers(grid_e, self.grid, "centres", self.markers), 0.0)

    def marker_viscosity(self, strain_rate: np.ndarray, pressure: np.ndarray | None = None) -> np.ndarray:
        """The markers' viscosity at the grid strain rate ``strain_rate`` (and ``pressure``), both at the centres.

        One Picard iteration's evaluation (:mod:`fdmm.nonlinear`): ``e_II`` and the total pressure of
        an iterate interpolated to the markers as :meth:`marker_strain_rate` and :meth:`marker_pressure`
        do, the viscosity laws, the cut-offs and the span check of :meth:`marker_properties`.
        ``pressure`` is needed when a law depends on it.
        """
        m = self.markers
        P = self.marker_pressure(pressure) if self.needs_pressure else None
        eta = self.materials.evaluate(m.fields["phase"], m.fields.get("T"), P, properties=["viscosity"],
                                      e_II=self.marker_strain_rate(strain_rate))["viscosity"]
        return self.limited_viscosity(eta)

    def iterate_fields(self, fields: GridFields, sol: StokesSolution) -> tuple[np.ndarray, GridFields, Any]:
        """The markers' viscosity at a Stokes iterate ``sol`` and ``fields`` with it (one nonlinear iteration).

        Returns the markers' viscosity, the grid fields with it (and, in elastic models, the history
        force) and the rheology's :class:`fdmm.rheology.Evaluation` (``None`` in a viscous model).
        """
        p = self.pressures(fields, sol)[0] if self.needs_pressure else None
        if self.rheology is not None:
            ev = self.rheology.evaluate_solution(self, sol, p)
            return ev.eta, self.rheology.grid_fields(self, ev, fields), ev
        eta = self.marker_viscosity(self.invariants(sol).e_II_centres, p)
        eta_s, eta_n = self.viscosity_fields(eta)
        return eta, replace(fields, eta_s=eta_s, eta_n=eta_n), None

    def viscosity_fields(self, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The markers' viscosity ``eta`` interpolated to the nodes (``eta_s``) and the centres (``eta_n``)."""
        g, m, it = self.grid, self.markers, self.interpolator
        return it.to_grid(m, eta, g, "nodes", self.averaging), it.to_grid(m, eta, g, "centres", self.averaging)

    def invariants(self, sol: StokesSolution, fields: GridFields | None = None) -> Invariants:
        """The strain-rate (and, with ``fields``, stress) invariants of a Stokes solution.

        ``exy`` on the boundary nodes takes the model's velocity boundary conditions
        (:func:`fdmm.invariants.invariants`).
        """
        eta_n, eta_s = (None, None) if fields is None else (fields.eta_n, fields.eta_s)
        return invariants(self.grid, sol.vx, sol.vy, eta_n, eta_s, velocity_bcs=self.stokes.assembler.bcs)

    def pressures(self, fields: GridFields, sol: StokesSolution) -> tuple[np.ndarray, np.ndarray]:
        """The total pressure (referenced to the top surface) and the lithostatic pressure of a solve.

        See :func:`fdmm.pressure.total_pressure` (an open top's solve is already absolute); the dynamic
        pressure is their difference.
        """
        return total_pressure(self.grid, sol.p, fields.rho_vy, self.config.physics.gravity[1],
                              self.stokes.assembler.open_top)

    def grid_fields(self, props: dict[str, np.ndarray], ev=None) -> GridFields:
        """Interpolate marker properties to the grid points that need them (the marker -> grid stage).

        The Stokes inputs always; for thermal models the temperature, ``rho Cp`` and ``k``, and
        the centre fields the heating terms declare they need (:attr:`heating_fields`): each
        interpolation is a pass over every marker. ``ev``: the rheology's evaluation
        (:class:`fdmm.rheology.Evaluation`), whose history force elastic models add.
        """
        g, m, it = self.grid, self.markers, self.interpolator
        eta_s, eta_n = self.viscosity_fields(props["viscosity"])
        out = GridFields(
            eta_s=eta_s, eta_n=eta_n,
            rho_vx=it.to_grid(m, props["density"], g, "vx"),
            rho_vy=it.to_grid(m, props["density"], g, "vy"),
        )
        if self.free_surface is not None:  # the density near the surface from its geometry
            self.free_surface.sharpen(self, props["density"], out)
        if self.thermal:
            out.T = it.to_grid(m, "T", g, "centres")
            out.rhocp = it.to_grid(m, self.materials.rho_cp(m.fields["phase"], props), g, "centres")
            out.k = it.to_grid(m, props["conductivity"], g, "centres")
            for name in self.heating_fields:
                setattr(out, name, it.to_grid(m, props[OPTIONAL_SOURCES[name]], g, "centres"))
        return out if ev is None else self.rheology.grid_fields(self, ev, out)

    def solve_stokes(self, fields: GridFields, system=None) -> StokesSolution:
        """The Stokes solution for the grid fields ``fields`` (with the model's gravity); ``system``: their
        system when it is already assembled (:meth:`fdmm.stokes.StokesSolver.solve`)."""
        return self.stokes.solve(fields.eta_s, fields.eta_n, fields.rho_vx, fields.rho_vy,
                                 self.config.physics.gravity, fields.fx, fields.fy, system=system)

    def time_step(self, sol: StokesSolution, end_time: float | None, fields: GridFields | None = None) -> float:
        """The step: the Courant limit, capped by ``max_dt`` and by the time left.

        A flow slower than :data:`AT_REST` times the model's velocity scale (:meth:`velocity_scale`)
        in a density field without lateral variation (:meth:`density_layered`) is round-off of a
        model at rest, not motion: its Courant limit is ignored. (A lateral density variation
        always drives flow, however slow: with a weak zone 1e12 times less viscous than the rest,
        the true flow is below the threshold of the scale, which uses the least viscosity.) A model at
        rest then steps by ``max_dt``, the time left, or, for thermal models, the diffusion
        time of a cell (``min(dx, dy)^2 min(rho Cp) / max(k)``, needs ``fields``); with none of
        these no step can be chosen and the error says so.
        """
        tc = self.config.time
        at_rest = (fields is not None and sol.vmax() <= AT_REST * self.velocity_scale(fields)
                   and self.density_layered(fields))
        dt = np.inf if at_rest else courant_dt(self.grid, sol.vx, sol.vy, tc.courant)
        if at_rest and self.thermal and fields.rhocp is not None:
            g = self.grid
            dt = min(g.dx, g.dy) ** 2 * float(np.min(fields.rhocp)) / float(np.max(fields.k))
        if tc.max_dt is not None:
            dt = min(dt, tc.max_dt)
        if end_time is not None:
            dt = min(dt, max(end_time - self.time, 0.0))
        if not np.isfinite(dt):
            raise RuntimeError(f"the model is at rest (largest velocity {sol.vmax():.3g}, round-off below "
                               f"{AT_REST:g} x its velocity scale) and neither time.max_dt nor an end time "
                               "bounds the step: set time.max_dt or time.end_time")
        return float(dt)

    def density_layered(self, fields: GridFields) -> bool:
        """Whether the density is the same along every row (to 1e-12 of its largest value) under vertical gravity.

        Such a density is in hydrostatic balance in a closed box: it drives no flow. With a
        gravity that is not vertical the test is not made (True).
        """
        if self.config.physics.gravity[0] != 0.0:
            return True
        rho = (fields.rho_vx, fields.rho_vy)
        top = max(float(np.max(np.abs(r))) for r in rho)
        spread = max(float(np.max(np.ptp(r, axis=1))) for r in rho)
        return spread <= 1e-12 * top

    def velocity_scale(self, fields: GridFields) -> float:
        """The Stokes velocity scale ``max|rho| |g| L^2 / min(eta)`` of the grid fields (``L``: the box's longer side).

        The largest velocity the model's forces could drive; a direct solve's round-off is a
        tiny fraction of it even where the flow is zero.
        """
        g = self.grid
        rho = max(float(np.max(np.abs(fields.rho_vx))), float(np.max(np.abs(fields.rho_vy))))
        eta = min(float(np.min(fields.eta_s)), float(np.min(fields.eta_n)))
        length = max(g.x1 - g.x0, g.y1 - g.y0)
        return rho * float(np.hypot(*self.config.physics.gravity)) * length ** 2 / eta

    def _energy(self, fields: GridFields, sol: StokesSolution, dt: float) -> EnergyStep:
        """Energy step with the temperature-change limit.

        The heating terms are evaluated once, with the fields of the start of the
        step. If the largest grid temperature change of the solve exceeds
        ``time.max_temperature_change``, ``dt`` is multiplied by
        ``0.95 * limit / change`` and the solve repeated (at most
        :data:`MAX_REPEATS` times; the implicit change grows monotonically and
        sub-linearly with ``dt``, so one repeat nearly always suffices).
        """
        from fdmm.heating import total_heating

        inputs = {"stokes": sol, **fields.heating_inputs(self.heating_requires)}
        if "P" in self.heating_requires:
            inputs["P"] = self.pressures(fields, sol)[0]  # the Stokes pressure is the total one
        H = total_heating(self.heating_terms, inputs, self.grid) if self.heating_terms else 0.0
        heating = float(np.sum(np.broadcast_to(H, self.grid.shape("centres"))) * self.grid.dx * self.grid.dy)
        limit = self.config.time.max_temperature_change
        repeats = 0
        while True:
            res = self.energy.step(fields.T, dt, fields.rhocp, fields.k, H)
            change = float(np.abs(res.dT).max())
            if limit is None or change <= limit * (1 + 1e-12) or repeats >= MAX_REPEATS:
                return EnergyStep(res, dt, repeats, heating)
            dt *= 0.95 * limit / change  # proportional cut, with a small margin
            repeats += 1

    def snapshot(self) -> StepResult:
        """The grid fields and Stokes solution of the current state, without advancing.

        The one way to look at a model's state on the grid: the runner's output of a run's
        final state, the report and the benchmarks use it. ``fields.T_new`` is the current
        temperature (no energy step is taken).
        """
        props = self.marker_properties()
        fields = self.grid_fields(props, None if self.rheology is None else self.rheology.first_iterate(self, props))
        sol = self.solve_stokes(fields)
        if self.thermal:
            fields.T_new = fields.T
        return StepResult({"step": self.step, "time": self.time}, sol, fields)

    def _thermal_diagnostics(self, fields: GridFields, estep: EnergyStep) -> dict[str, float]:
        """Temperature, heat and Nusselt-number columns of a step's diagnostics row."""
        from fdmm.heat_flow import heat_content, nusselt

        res, g = estep.result, self.grid
        row = {"repeats": estep.repeats, "T_mean": float(res.T.mean()),
               "T_max_change": float(np.abs(res.dT).max()),
               "heat_content": heat_content(res.T, fields.rhocp, g),
               "heat_content_start": heat_content(fields.T, fields.rhocp, g),
               "heating": estep.heating}
        for side, q in res.heat_flow.items():
            row[f"heat_flow_{side}"] = q
        if self.nusselt_k_ref is not None:  # the step's own (theta-weighted) boundary flux, as heat_flow_<side>
            nu, th = lambda T, s: nusselt(T, fields.k, self.energy.bcs, g, side=s, k_ref=self.nusselt_k_ref), self.energy.theta
            for side in ("top", "bottom"):  # the start-of-step flux only where theta < 1 weights it in
                row[f"nu_{side}"] = nu(res.T, side) if th == 1.0 else th * nu(res.T, side) + (1.0 - th) * nu(fields.T, side)
        return row

    def _stokes_step(self, fields: GridFields, props: dict) -> tuple[StokesSolution, GridFields, PicardResult]:
        """The step's Stokes solve, iterated to its own viscosity where it depends on the solution."""
        if self.config.boundary.velocity_time_dependent:
            check_velocity_boundary(self.config, self.grid, self.time)
            self.stokes.set_bcs(self.config.velocity_bcs(self.time))
        sol = self.solve_stokes(fields)
        nonlinear = PicardResult(sol, fields, None, [sol.residual], [math.nan])
        if self.iterates:  # the system depends on its solution: iterate to its own viscosity
            nonlinear = iterate(self, fields, sol)  # nonlinear.method: Picard or Newton
            sol, fields = nonlinear.solution, nonlinear.fields
            props["viscosity"] = nonlinear.viscosity
        return sol, fields, nonlinear

    # -------------------------------------------------------------------- step
    def advance(self, end_time: float | None = None) -> StepResult:
        """Advance the model by one time step.

        Parameters
        ----------
        end_time : float, optional
            Do not step past this model time.

        Returns
        -------
        StepResult
        """
        c0 = time.perf_counter()
        if self.free_surface is not None:  # the stabilisation of the step's solves needs its dt
            self.free_surface.plan(self.stokes, self.time, end_time)
        props = self.marker_properties()
        ev = None if self.rheology is None else self.rheology.first_iterate(self, props)
        c1 = time.perf_counter()
        fields = self.grid_fields(props, ev)
        c2 = time.perf_counter()
        sol, fields, nonlinear = self._stokes_step(fields, props)
        c3 = time.perf_counter()
        dt = self.time_step(sol, end_time, fields)
        if self.rheology is not None and self.rheology.elastic:
            dt = min(dt, self.rheology.dt_e)
        dt = dt if self.free_surface is None else self.free_surface.limit(dt)
        row: dict[str, Any] = {"repeats": 0, "dt_courant": dt}
        if self.thermal:
            if self.config.boundary.temperature_time_dependent:
                check_temperature_boundary(self.config, self.grid, self.time)
                self.energy.bcs = self.config.temperature_bcs(self.time)
            estep = self._energy(fields, sol, dt)
            res, dt = estep.result, estep.dt
        c4 = time.perf_counter()
        if self.thermal:
            row.update(subgrid.markers_temperature_step(self, fields, props, res, dt))
            fields.T_new = res.T
            row.update(self._thermal_diagnostics(fields, estep))
        if self.rheology is not None:  # the markers' stress and plastic strain of the step
            self.rheology.finish_step(self, nonlinear.evaluation, sol, fields, dt)
        c5 = time.perf_counter()
        self.advector.advect(sol.vx, sol.vy, self.markers.x, self.markers.y, dt)
        self.markers.moved()
        c6 = time.perf_counter()
        pop = control_population(self.markers, self.grid, self.min_per_cell, self.max_per_cell, self.rng,
                                 self.config.markers.outside, self.interpolator)
        self.markers.sort(self.grid)
        if self.free_surface is not None:  # the surface moves with the markers; erosion, sedimentation
            self.free_surface.finish(sol, self.markers, dt)
            row.update(self.free_surface.row())
        c7 = time.perf_counter()
        # What the next step's laws take, set only now: a step that fails leaves the model as it was.
        if self.needs_pressure:
            self.pressure = self.pressures(fields, sol)[0]
        if self.needs_strain_rate and self.rheology is None:
            self.strain_rate = self.invariants(sol).e_II_centres
        if self.rheology is not None:
            self.strain_rate_xx, self.strain_rate_xy = start_rates(sol, self)
        self.time += dt
        self.step += 1
        row.update({
            "step": self.step, "time": self.time, "dt": dt, "vrms": sol.vrms(), "vmax": sol.vmax(),
            "markers": len(self.markers), "markers_added": pop.added, "markers_removed": pop.removed,
            "markers_added_support": pop.added_support, "support_fallback": pop.support_fallback,
            "stokes_residual": sol.residual, "stokes_iterations": sol.info.get("iterations"), "t_properties": c1 - c0, "t_to_grid": c2 - c1, "t_solve": c3 - c2,
            "t_energy": c4 - c3, "t_to_markers": c5 - c4, "t_advect": c6 - c5, "t_population": c7 - c6,
            "nonlinear_iterations": nonlinear.iterations, "nonlinear_residual": nonlinear.residuals[-1],
            "nonlinear_unconverged": int(not nonlinear.converged), "nonlinear_inner": nonlinear.inner_iterations,
        })
        ph = self.config.physics
        if ph.eta_min is not None or ph.eta_max is not None:  # the columns stay empty without cut-offs
            row["eta_cut_min"], row["eta_cut_max"] = self.viscosity_cut
        return StepResult(row, sol, fields, nonlinear)
