"""The model-file schema: every problem at once, registry choices, boundary kinds, old files, --set paths."""

import pathlib

import pytest

from fdmm.boundary import (ALIASES, KINDS, BoundaryConditionError, SideBC, TemperatureBC, accepted_names,
                           normalise_kind)
from fdmm.config import ConfigError, ModelConfig, apply_overrides, builtin_models, load_model
from fdmm.config.paths import input_fields, is_model, unwrap
from model_texts import MANTLE_ONLY

DATA = pathlib.Path(__file__).resolve().parent / "data" / "model_toml_v0_1"



def test_misspelt_scheme_parameter_and_material_key_in_one_error():
    text = MANTLE_ONLY + """
[materials.block]
density = 3400
viscosity = 1e22
viscosty = 1e22

[interpolator]
name = "sph-cubc"
h_factr = 0.5
"""
    with pytest.raises(ConfigError) as info:
        load_model(text)
    errors = info.value.errors
    assert len(errors) == 3, errors
    assert str(info.value).startswith("model <text> has 3 errors:")
    by_path = {e.split(": ", 1)[0]: e for e in errors}
    assert "did you mean 'sph-cubic'?" in by_path["interpolator.name"]
    # the parameters are checked against the scheme the name was closest to
    assert "did you mean 'h_factor'?" in by_path["interpolator.h_factr"]
    assert "'sph-cubic'" in by_path["interpolator.h_factr"]
    assert "did you mean 'viscosity'?" in by_path["materials.block.viscosty"]


def test_registry_errors_are_collected_with_the_others():
    text = MANTLE_ONLY.replace("nx = 11", "nx = 1") + '\n[interpolator]\nname = "mic"\nstencil = "9-cell"\n'
    with pytest.raises(ConfigError) as info:
        load_model(text)
    assert len(info.value.errors) == 2
    assert any(e.startswith("domain.nx:") for e in info.value.errors)
    assert any(e.startswith("interpolator.stencil:") and "'9-cell'" in e for e in info.value.errors)


def _file_side(field, name):
    """A model file with ``name`` on the top side of ``field``; the kind it reads, or None if refused."""
    if field == "velocity":
        side = f'"{name}"'
    else:
        kind = normalise_kind("temperature", name)
        side = f'"{name}"' if kind == "insulating" else f'{{kind = "{name}", value = 300}}'
    try:
        cfg = load_model(MANTLE_ONLY + f"\n[boundary.{field}]\ntop = {side}\n")
    except ConfigError:
        return None
    return getattr(cfg.boundary, field)["top"].kind


def _api_side(field, name):
    try:
        if field == "velocity":
            return SideBC(name).kind
        kind = normalise_kind("temperature", name)
        return TemperatureBC(name, 0.0 if kind == "insulating" else 300.0).kind
    except BoundaryConditionError:
        return None


NAMES = sorted({n for f in KINDS for n in accepted_names(f)} | {"slip", "fixd", "Dirichlet", "no-slip"})


@pytest.mark.parametrize("field", list(KINDS))
@pytest.mark.parametrize("name", NAMES)
def test_boundary_kinds_are_the_same_in_files_and_the_api(field, name):
    api = _api_side(field, name)
    assert _file_side(field, name) == api
    assert (api is not None) == (normalise_kind(field, name) is not None)


def test_dirichlet_means_a_prescribed_value_for_both_fields():
    assert ALIASES["dirichlet"] == {"velocity": "velocity", "temperature": "fixed"}
    assert _file_side("temperature", "dirichlet") == "fixed" == _api_side("temperature", "dirichlet")
    assert _file_side("velocity", "dirichlet") == "velocity" == _api_side("velocity", "dirichlet")


# The built-in models that v0.1 wrote out (later models, e.g. shear-band, have no v0.1 file).
V0_1_MODELS = sorted(p.stem for p in DATA.glob("*.toml"))


def test_v0_1_models_are_still_built_in():
    assert len(V0_1_MODELS) == 7 and set(V0_1_MODELS) <= set(builtin_models())


@pytest.mark.parametrize("name", V0_1_MODELS)
def test_model_toml_written_by_v0_1_still_loads(name):
    old = load_model((DATA / f"{name}.toml").read_text())
    cfg = load_model(name)
    assert old.to_dict() == cfg.to_dict()
    assert load_model(cfg.to_dict()) == cfg and load_model(cfg.to_toml()) == cfg


def _settable_paths(tp, prefix):
    """Every key path of the fixed tables of the schema (not the per-file names: materials, constants)."""
    node = unwrap(tp)
    if not is_model(node):
        return
    for key, field in input_fields(node).items():
        path = f"{prefix}.{key}" if prefix else key
        below = unwrap(field.annotation)
        if is_model(below):
            yield from _settable_paths(below, path)
        elif (field.json_schema_extra or {}).get("any_key"):  # a table of free keys (solver.petsc)
            yield f"{path}.any_option_name"
        elif prefix:
            yield path


PATHS = sorted(_settable_paths(ModelConfig, ""))


def test_every_key_of_the_schema_can_be_set():
    raw = load_model("falling-block").to_dict()
    assert "time.steps" in PATHS and "boundary.temperature.top.value" in PATHS and "markers.seed" in PATHS
    for path in PATHS:
        out = apply_overrides(raw, [f"{path}=1"])
        node = out
        for part in path.split("."):
            node = node[part]
        assert node == 1, path


def test_bad_override_paths_list_the_schema_keys():
    with pytest.raises(ConfigError) as info:
        apply_overrides({}, ["markers.per_cel=9"])
    msg = str(info.value)
    assert "did you mean 'per_cell'?" in msg and "allowed: per_cell, layout, seed" in msg


def test_reference_docs_match_the_schema():
    from fdmm.config import docs

    page = docs.page_reference(docs.PAGE.read_text(encoding="utf-8"))
    assert page == docs.reference_markdown(), \
        "docs/model-files.md is out of date: run python -m fdmm.config.docs --write"
    assert "### `[markers]`" in page and "| `per_cell` | integer | `16` | >= 1 |" in page


def test_a_model_path_may_contain_toml_characters(tmp_path):
    path = tmp_path / "run[a=1].toml"
    path.write_text((DATA / "falling-block.toml").read_text())
    cfg = load_model(str(path))
    assert cfg.source == str(path) and cfg.model.name == "falling-block"
    assert load_model('model.name = "x"\n[domain]\nx1 = 1.0\ny1 = 1.0\nnx = 3\nny = 3\n'
                      '[materials.a]\ndensity = 1.0\nviscosity = 1.0\n[time]\nsteps = 1').model.name == "x"
