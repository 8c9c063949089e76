"""The reference part of ``docs/model-files.md``, generated from the schema.

:func:`reference_markdown` writes one table per section (keys, types, defaults,
allowed values and the descriptions of the schema's fields); the page holds it
between :data:`BEGIN` and :data:`END`. Regenerate with
``python -m fdmm.config.docs --write``; a test fails when page and schema differ.
"""

from __future__ import annotations

import argparse
import json
import re
import typing
from pathlib import Path

from annotated_types import Ge, Gt, Le, Lt
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from fdmm.boundary import ALIASES, KINDS
from fdmm.config.values import Choice, Doc
from fdmm.config.layout import SHAPES
from fdmm.config.model import RESERVED_NAMES, ModelConfig
from fdmm.config.paths import input_fields, is_model, unwrap
from fdmm.config.rheology import PlasticityConfig
from fdmm.config.sections import InterpolatorConfig, MaterialConfig
from fdmm.config.sides import TemperatureSideConfig, VelocitySideConfig

BEGIN = "<!-- reference: generated from the schema by `python -m fdmm.config.docs --write`; do not edit -->"
END = "<!-- end of the generated reference -->"
#: The page that holds the reference.
PAGE = Path(__file__).resolve().parents[2] / "docs" / "model-files.md"

_TYPES = {float: "number", int: "integer", bool: "boolean", str: "string"}
_BOUNDS = ((Gt, "gt", ">"), (Ge, "ge", ">="), (Lt, "lt", "<"), (Le, "le", "<="))


def _type(f: FieldInfo) -> str:
    docs = [m for m in f.metadata if isinstance(m, Doc)]
    if docs:
        return docs[0].type
    tp = unwrap(f.annotation)
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        return "array of strings" if args[-1] is Ellipsis and unwrap(args[0]) is str else \
            f"[{', '.join(_TYPES.get(unwrap(a), 'value') for a in args)}]"
    if typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    return _TYPES.get(tp, "value")


def _allowed(f: FieldInfo) -> str:
    out = []
    for m in f.metadata:
        if isinstance(m, Choice):
            out.append("one of " + ", ".join(f"`{c}`" for c in m.allowed()))
        for cls, attr, op in _BOUNDS:
            if isinstance(m, cls):
                out.append(f"{op} {getattr(m, attr):g}")
    kinds = (f.json_schema_extra or {}).get("choices") if isinstance(f.json_schema_extra, dict) else None
    if kinds:
        out.append("one of " + ", ".join(f"`{c}`" for c in KINDS[kinds]))
    return "; ".join(out)


def _default(f: FieldInfo) -> str:
    if f.is_required():
        return "required"
    d = f.default
    if d is PydanticUndefined or d is None or isinstance(d, (dict, tuple)) and not d:
        return ""
    return f"`{json.dumps(list(d) if isinstance(d, tuple) else d)}`"


def _table(model: type, skip: tuple[str, ...] = ()) -> list[str]:
    rows = ["| key | type | default | allowed | description |", "|---|---|---|---|---|"]
    for key, f in input_fields(model).items():
        if key not in skip:
            desc = (f.description or "").replace("|", "\\|")
            rows.append(f"| `{key}` | {_type(f)} | {_default(f)} | {_allowed(f)} | {desc} |")
    return rows


def _summary(cls: type) -> str:
    text = (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ").replace("``", "`")
    text = re.sub(r"^`\[+[A-Za-z_.]+\]+`: ", "", text)
    return text[:1].upper() + text[1:]


def _section(key: str, f: FieldInfo) -> list[str]:
    tp = unwrap(f.annotation)
    required = " Required." if f.is_required() else ""
    if key == "materials":
        return ["### `[materials.NAME]`", "", _summary(MaterialConfig) + " " + (f.description or "") +
                " Names use letters, digits, `_` and `-`.", "", *_table(MaterialConfig), "",
                "#### `plasticity = {...}`", "", _summary(PlasticityConfig), "", *_table(PlasticityConfig)]
    if key == "constants":
        return ["### `[constants]`", "", f"{f.description} Names are identifiers other than "
                f"{', '.join(f'`{n}`' for n in RESERVED_NAMES[:5])} and the function names."]
    if key == "layout":
        return _layout_section(f)
    if key == "boundary":
        return _boundary_section()
    lines = [f"### `[{key}]`", "", _summary(tp) + required, "", *_table(tp)]
    if tp is InterpolatorConfig:
        lines += ["", *_schemes()]
    return lines


def _layout_section(f: FieldInfo) -> list[str]:
    lines = ["### `[[layout]]`", "", f"{f.description} Each entry names its `shape` and `material`; "
             "boundaries belong to the shape.", "", "| `shape` | keys | description |", "|---|---|---|"]
    for name, cls in SHAPES.items():
        keys = ", ".join(f"`{k}`" + ("" if fi.is_required() else " (optional)")
                         for k, fi in input_fields(cls).items() if k not in ("shape", "material"))
        lines.append(f"| `\"{name}\"` | {keys or '(none)'} | {_summary(cls)} |")
    return lines


def _aliases(field_name: str) -> str:
    pairs = [f"`{a}` = `{kinds[field_name]}`" for a, kinds in ALIASES.items() if field_name in kinds]
    return ", ".join(pairs)


def _boundary_section() -> list[str]:
    lines = []
    for field_name, cls in (("velocity", VelocitySideConfig), ("temperature", TemperatureSideConfig)):
        lines += [f"### `[boundary.{field_name}]`", "",
                  f"`left`, `right`, `bottom`, `top`: each a kind name or a table. {_summary(cls)} "
                  f"Other spellings (also in the API, `fdmm.boundary.ALIASES`): {_aliases(field_name)}.", "",
                  *_table(cls), ""]
    return lines[:-1]


def _schemes() -> list[str]:
    from fdmm import interpolators  # the registry documents the schemes and their parameters

    lines = ["Any other key is a parameter of the scheme (built-in schemes):", "",
             "| scheme | parameter | default | allowed | description |", "|---|---|---|---|---|"]
    for d in interpolators.describe():
        if not str(d["origin"]).startswith("fdmm."):
            continue
        for p, info in d["parameter_info"].items():
            allowed = ", ".join(f"`{c}`" for c in info["choices"]) if info.get("choices") else info["type"]
            doc = str(info.get("doc", "")).replace("|", "\\|")
            lines.append(f"| `{d['name']}` | `{p}` | `{json.dumps(info['default'])}` | {allowed} | {doc} |")
    return lines


def reference_markdown() -> str:
    """The generated reference: one part per section of :class:`fdmm.config.ModelConfig`, in file order.

    Returns
    -------
    str
        Markdown, ending with a newline.
    """
    lines = ["## Sections", "", "Every section may be omitted except those marked required; a key left out "
             "takes its default (an empty default is explained in the description).", ""]
    for key, f in input_fields(ModelConfig).items():
        if is_model(unwrap(f.annotation)) or key in ("materials", "constants", "layout", "initial_temperature"):
            lines += [*_section(key, f), ""]
    return "\n".join(lines).rstrip() + "\n"


def page_reference(text: str) -> str:
    """The reference part of a page's text (between :data:`BEGIN` and :data:`END`)."""
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip("\n") + "\n"


def write(page: Path = PAGE) -> None:
    """Replace the reference part of ``page`` by :func:`reference_markdown`."""
    text = page.read_text(encoding="utf-8")
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    page.write_text(f"{head}{BEGIN}\n\n{reference_markdown()}\n{END}{tail}", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    """``python -m fdmm.config.docs [--write]``: print the reference, or write it into the page."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"update {PAGE.name} in place")
    args = parser.parse_args(argv)
    if args.write:
        write()
    else:
        print(reference_markdown(), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
