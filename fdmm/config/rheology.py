"""The model-file tables of visco-elasto-plastic rheology: a material's ``plasticity`` and ``[elasticity]``.

A material becomes viscoelastic with a ``shear_modulus`` (Pa) and plastic with a
``plasticity`` table (Drucker-Prager yield with softening, :mod:`fdmm.plasticity`). The
``[elasticity]`` table holds the elastic time step and the subgrid stress diffusion of the
whole model (:mod:`fdmm.elasticity`). docs/rheology.md states the equations.
"""

import math
from typing import Annotated, Any

from pydantic import BeforeValidator, Field, model_validator

from fdmm.config.errors import problem
from fdmm.config.values import Duration, Section, number_pair


class PlasticityConfig(Section):
    """``plasticity = {...}`` of a material: Drucker-Prager yield ``tau_y = C cos(phi) + P sin(phi)``.

    ``friction = 0`` is von Mises (``tau_y = C``). With ``softening_strain = [e0, e1]`` the
    cohesion and the friction angle go linearly from ``cohesion`` / ``friction`` at accumulated
    plastic strain ``e0`` to ``cohesion_softened`` / ``friction_softened`` at ``e1`` and stay
    there. ``regularisation`` is the viscosity of a viscoplastic element in series with the
    yield (Duretz et al. 2019): above yield ``tau_II = tau_y + 2 eta_vp e_pl``.
    """

    cohesion: float = Field(ge=0.0, description="Cohesion C (Pa in SI).")
    friction: float = Field(0.0, ge=0.0, lt=90.0, description="Friction angle phi in degrees (0: von Mises).")
    cohesion_softened: float | None = Field(None, ge=0.0, description=(
        "Cohesion at plastic strain softening_strain[1] and beyond; default: no cohesion softening."))
    friction_softened: float | None = Field(None, ge=0.0, lt=90.0, description=(
        "Friction angle (degrees) at plastic strain softening_strain[1] and beyond; default: no friction "
        "softening."))
    softening_strain: Annotated[tuple[float, float] | None, BeforeValidator(
        lambda v: v if v is None else number_pair("[e0, e1]")(v))] = Field(None, description=(
            "Accumulated plastic strain [e0, e1] over which the softening is linear."))
    regularisation: float = Field(0.0, ge=0.0, description=(
        "Viscoplastic regularisation viscosity eta_vp (Pa s in SI; 0: none)."))

    @model_validator(mode="after")
    def _softening(self) -> "PlasticityConfig":
        softened = self.cohesion_softened is not None or self.friction_softened is not None
        if softened and self.softening_strain is None:
            raise problem("cohesion_softened / friction_softened need softening_strain = [e0, e1], the plastic "
                          "strain range of the softening", "softening_strain")
        if self.softening_strain is not None:
            e0, e1 = self.softening_strain
            if not (0.0 <= e0 < e1 and math.isfinite(e1)):
                raise problem(f"must be [e0, e1] with 0 <= e0 < e1, got [{e0:g}, {e1:g}]", "softening_strain")
            if not softened:
                raise problem("softening_strain needs cohesion_softened and/or friction_softened",
                              "softening_strain")
        return self


class ElasticityConfig(Section):
    """``[elasticity]``: the elastic time step of the Maxwell materials (those with a ``shear_modulus``).

    The stress history enters each Stokes solve through ``Z = G dt_e`` (:mod:`fdmm.elasticity`).
    A time step shorter than ``dt_e`` (the Courant limit, the end time) takes the fraction
    ``dt / dt_e`` of the stress change (Gerya 2010, ch. 13).
    """

    time_step: Duration = Field(None, description=(
        "Elastic time step dt_e; default time.max_dt (one of the two is needed when a material has a "
        "shear_modulus). Every time step is at most dt_e."))
    stress_diffusion: float = Field(0.0, ge=0.0, le=1.0, description=(
        "Subgrid stress diffusion coefficient d (0: none): the markers' stresses relax towards the grid's "
        "by 1 - exp(-d dt / t_Maxwell) each step."))


def elastic_time_step(config: Any) -> float | None:
    """``elasticity.time_step``, else ``time.max_dt`` (``None``: neither is set)."""
    dt = config.elasticity.time_step
    return dt if dt is not None else config.time.max_dt


def check_elasticity(config: Any) -> None:
    """A model with a Maxwell material needs an elastic time step (raises a located problem)."""
    if any(m.shear_modulus is not None for m in config.materials) and elastic_time_step(config) is None:
        name = next(m.name for m in config.materials if m.shear_modulus is not None)
        raise problem(f"materials.{name}.shear_modulus makes the model viscoelastic: set elasticity.time_step "
                      "(the elastic time step dt_e) or time.max_dt", "elasticity.time_step")


__all__ = ["PlasticityConfig", "ElasticityConfig", "elastic_time_step", "check_elasticity"]
