"""``tetherperch config``: the resolved Scenario as TOML, and the presets it starts from.

``config show`` prints the Scenario that ``--preset``, ``--config`` and ``--set`` resolve to
(the one every other command would run on) as a TOML file that ``--config`` reads back to
the same Scenario: every field is written, each float as its shortest exact repr, each flag
as true or false, each line with the field's unit and bounds as a comment. ``--out
FILE.toml`` writes it (atomically) instead. ``config presets`` lists the shipped presets
with their one-line descriptions. ``--json`` gives the same as one JSON object.
docs/config.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from importlib import resources
from pathlib import Path
from typing import Any

from tetherperch.commands._output import print_json
from tetherperch.config import ALIASES, Scenario, available_presets
from tetherperch.errors import UserError

__all__ = [
    "ACTIONS",
    "add_arguments",
    "field_comment",
    "preset_descriptions",
    "run",
    "scenario_toml",
    "toml_value",
    "write_out_file",
]

ACTIONS: tuple[str, ...] = ("show", "presets")


# ---------------------------------------------------------------------------- TOML


def _toml_string(text: str) -> str:
    """A TOML basic string: quotes and backslashes escaped, every non-printable character
    (controls, line separators) as ``\\uXXXX``/``\\UXXXXXXXX`` so the value stays one line."""
    out = []
    for c in text:
        if c in '"\\':
            out.append("\\" + c)
        elif c.isprintable():
            out.append(c)
        else:
            out.append(f"\\u{ord(c):04X}" if ord(c) <= 0xFFFF else f"\\U{ord(c):08X}")
    return '"' + "".join(out) + '"'


def toml_value(value: Any) -> str:
    """One Scenario value as TOML: a flag as true or false, a float by its repr (exact:
    tomllib reads the same double back), an integer in decimal, a name as a basic string.

    Raises:
        TypeError: a type no Scenario field has (None, containers).
    """
    if isinstance(value, bool):  # before int: a bool is an int to Python, not to TOML
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # finite after validation: '1e-05', '0.036', '-3.0'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return _toml_string(value)
    raise TypeError(f"not a Scenario value: {value!r}")


def _number(x: float) -> str:
    """``x`` short (``1e+06``) where that is exact, else its repr (pi / 2 in full)."""
    short = f"{x:g}"
    return short if float(short) == x else repr(x)


def field_comment(f: dataclasses.Field) -> str:
    """The unit and bounds of a Scenario field, from its metadata: ``m; > 0, <= 1``."""
    md = f.metadata
    if "bool" in md:
        return "true or false"
    if "choices" in md:
        return "one of " + ", ".join(md["choices"])
    words = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
    bounds = [f"{w} {_number(md[k])}" for k, w in words.items() if md.get(k) is not None]
    head = "integer" if md.get("int") else md.get("unit", "")
    return "; ".join(p for p in (head, ", ".join(bounds)) if p)


def _alias_comments(section: str, obj: Any) -> list[str]:
    """Comment lines naming the other names of this section's fields (branch.diameter_m)."""
    lines = []
    for alias, (target, factor) in ALIASES.items():
        a_section, a_name = alias.split(".", 1)
        if a_section != section:
            continue
        t_name = target.split(".", 1)[1]
        value = getattr(obj, t_name) / factor
        lines.append(
            f"# {a_name} = {toml_value(value)}: another name for {1.0 / factor:g} x {t_name}; "
            "give one of the two"
        )
    return lines


def scenario_toml(sc: Scenario, source: str = "") -> str:
    """``sc`` as a TOML file that ``load_scenario(config=...)`` reads back to an equal
    Scenario on any preset (every field is written); ``source``: a comment line on where it
    came from."""
    lines = [
        f"# The resolved tetherperch Scenario {_toml_string(sc.name)}"
        + (f" ({source})" if source else "")
        + ".",
        "# Every field is given, so `--config THIS.toml` rebuilds it on any preset.",
        "# Comments: the unit, then the bounds each value must keep (docs/config.md).",
        f"name = {toml_value(sc.name)}",
    ]
    for section in (f.name for f in dataclasses.fields(sc) if f.name != "name"):
        obj = getattr(sc, section)
        rows = [
            (f"{f.name} = {toml_value(getattr(obj, f.name))}", f) for f in dataclasses.fields(obj)
        ]
        width = max(len(text) for text, _ in rows)
        lines += ["", f"[{section}]"]
        for text, f in rows:
            comment = field_comment(f)
            lines.append(f"{text:<{width}}  # {comment}" if comment else text)
        lines += _alias_comments(section, obj)
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- presets


def preset_descriptions() -> dict[str, str]:
    """Each shipped preset's name -> its one-line description (the file's first comment)."""
    root = resources.files("tetherperch") / "presets"
    out = {}
    for name in available_presets():
        text = (root / f"{name}.toml").read_text(encoding="utf-8")
        first = next((ln for ln in text.splitlines() if ln.lstrip().startswith("#")), "")
        out[name] = first.lstrip().lstrip("#").strip()
    return out


# ---------------------------------------------------------------------------- files


def write_out_file(path_text: str, text: str, suffix: str, option: str = "--out") -> Path:
    """Write ``text`` to the file ``path_text`` atomically (tetherperch.io), or raise
    UserError in one line with nothing written (``io.check_out_file``, or a place that
    takes no file)."""
    from tetherperch.io import check_out_file, write_text_atomic

    path = check_out_file(path_text, suffix, option)
    try:
        write_text_atomic(path, text)
    except OSError as exc:
        raise UserError(
            f"{option} {path_text!r}: cannot write ({exc.strerror or exc.__class__.__name__}); "
            "expected a writable file path"
        ) from None
    return path


# ---------------------------------------------------------------------------- command


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``config``."""
    p.add_argument(
        "action",
        nargs="?",
        default="show",
        choices=ACTIONS,
        help="show: the resolved Scenario as TOML (default); presets: the presets",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument(
        "--out", metavar="FILE.toml", help="show: write the TOML to FILE.toml instead of stdout"
    )


def _source(args: argparse.Namespace) -> str:
    """Where the Scenario came from, for the file's first comment (the preset's name only:
    a path or a --set text could hold anything)."""
    extra = [w for w, on in (("--config", args.config), ("--set", args.sets)) if on]
    return f"preset {args.preset}" + "".join(f", then {w}" for w in extra)


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Print or write the resolved Scenario, or list the presets."""
    if args.action == "presets":
        if args.out is not None:
            raise UserError(f"--out {args.out!r}: only with config show; expected no --out")
        presets = preset_descriptions()
        if args.json:
            print_json({"presets": [{"name": k, "description": v} for k, v in presets.items()]})
        else:
            width = max(len(k) for k in presets)
            for k, v in presets.items():
                sys.stdout.write(f"{k:<{width}}  {v}\n")
        return 0
    text = scenario_toml(sc, _source(args))
    if args.out is not None:
        path = write_out_file(args.out, text, ".toml")
        if args.json:
            print_json({"config": str(path), "name": sc.name})
        else:
            sys.stderr.write(f"tetherperch config: wrote {path}\n")
        return 0
    if args.json:
        print_json({"name": sc.name, **sc.to_dict()})
    else:
        sys.stdout.write(text)
    return 0
