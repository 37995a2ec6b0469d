"""The parameter reference, ``docs/parameters.md``, generated from the parameter dataclasses.

Every user parameter of stackplan is a field of a frozen dataclass whose ``metadata={"help":
...}`` is also the command line's help text, so the reference is written from the classes
themselves: their names, types, defaults and help texts. ``tests/test_docs.py`` regenerates it
in memory and fails when the file in ``docs/`` is out of date. Run::

    python -m stackplan.docgen            # rewrites docs/parameters.md (from the repository root)
    python -m stackplan.docgen --check    # exit 1 if it is out of date
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import inspect
import sys
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

from stackplan.errors import ParameterError
from stackplan.fileio import atomic_write_text

#: Where ``main`` writes the reference by default (relative to the repository root).
DEFAULT_OUT = Path("docs") / "parameters.md"

#: The command that regenerates the reference; named in the test's failure message.
COMMAND = "python -m stackplan.docgen"


@dataclass(frozen=True)
class Section:
    """One parameter class in the reference.

    Attributes
    ----------
    path : str
        The class as ``"module:ClassName"``.
    title : str
        The section heading.
    where : str
        How a user sets these parameters (command line, Python, sweep configuration).
    """

    path: str
    title: str
    where: str

    def cls(self) -> type:
        module, _, name = self.path.partition(":")
        return getattr(importlib.import_module(module), name)


#: The parameter classes, in the order a user meets them: objects, planning, verification,
#: pictures.
SECTIONS: tuple[Section, ...] = (
    Section(
        "stackplan.preprocess:PreprocessParams",
        "Preprocessing",
        "`stackplan preprocess SCAN --FIELD-NAME VALUE` (underscores as dashes, e.g. "
        "`--min-size-m 0.03`); Python: `stackplan.preprocess.preprocess_scan(scan, out, "
        "PreprocessParams(...))`.",
    ),
    Section(
        "stackplan.geometry.decompose:DecompositionParams",
        "Convex decomposition",
        "`stackplan preprocess SCAN --param KEY=VALUE` (`--decomposer` for `decomposer`); "
        "Python: `PreprocessParams(decomposition=DecompositionParams(...))`. The coarse parts make "
        "`convex.urdf` (fast collision), the fine parts `full.urdf` (precise collision).",
    ),
    Section(
        "stackplan.preprocess:ReconstructionParams",
        "Point clouds",
        "`stackplan preprocess SCAN --param KEY=VALUE`, used only when the scan is bare points; "
        "Python: `PreprocessParams(reconstruction=ReconstructionParams(...))`.",
    ),
    Section(
        "stackplan.geometry.rocks:SceneParams",
        "Generated scans: the scene",
        "`stackplan rocks OUT --FIELD-NAME VALUE` (e.g. `--count 10 --ground`).",
    ),
    Section(
        "stackplan.geometry.rocks:RockParams",
        "Generated scans: rock shapes",
        "`stackplan rocks OUT --FIELD-NAME VALUE`.",
    ),
    Section(
        "stackplan.planning.contact:ContactParams",
        "The `contact` planner (default)",
        "`stackplan plan OBJECTS --param KEY=VALUE` (repeatable, e.g. `--param finalists=8`); "
        'a sweep\'s `parameters = {...}`; Python: `run_planner(..., parameters={"finalists": '
        "8})`.",
    ),
    Section(
        "stackplan.planning.paper:PaperParams",
        "The `greedy` planner (the paper's)",
        "`stackplan plan OBJECTS --planner greedy --param KEY=VALUE` (`--samples N` for "
        "`n_samples`); a sweep's `parameters = {...}`; Python: `run_planner(..., "
        'planner="greedy", parameters={...})`. How each maps to the paper: '
        "[paper-interpretation.md](paper-interpretation.md).",
    ),
    Section(
        "stackplan.physics.world:SimParams",
        "Physics world",
        "`stackplan plan OBJECTS --sim KEY=VALUE`; a sweep's `[simulation]` table; Python: "
        "`run_planner(..., simulation=SimParams(...))`. Recorded in the plan file, and "
        "`verify` builds the tower with the plan's values.",
    ),
    Section(
        "stackplan.physics.build:BuildParams",
        "Tower build and verification",
        "`stackplan verify PLAN --FIELD-NAME VALUE`; a sweep's `[verify]` table; Python: "
        "`verify_plan(plan, objects, BuildParams(...), rng=seed)`. What they mean: "
        "[verify.md](verify.md).",
    ),
    Section(
        "stackplan.export.mjcf:MujocoParams",
        "MuJoCo: exported scenes and the second judge",
        "`stackplan export PLAN --out scene.xml --mujoco KEY=VALUE` and "
        "`stackplan verify PLAN --engine mujoco --mujoco KEY=VALUE`. Why the defaults: "
        "[exports.md](exports.md).",
    ),
    Section(
        "stackplan.execute:ExecuteParams",
        "Simulated execution",
        "`stackplan execute PLAN --FIELD-NAME VALUE`; Python: "
        "`stackplan.execute.execute_plan(plan, objects, ExecuteParams(...))`. What it reports: "
        "[execute.md](execute.md).",
    ),
    Section(
        "stackplan.render:RenderParams",
        "Pictures",
        "`stackplan render PLAN --FIELD-NAME VALUE`.",
    ),
)

_HEADER = f"""\
# Parameter reference

Every parameter of stackplan, with its default and meaning. This page is generated from the
parameter classes' own help texts (the command line's `--help` prints the same texts); do not
edit it by hand, run `{COMMAND}` from the repository root instead.
"""


def _type_name(kind: Any) -> str:
    """A short, readable name of a field's type (``"full" | "convex"``, ``int or None``)."""
    if get_origin(kind) is Literal:
        return " \\| ".join(f'"{a}"' if isinstance(a, str) else repr(a) for a in get_args(kind))
    args = get_args(kind)
    if args and type(None) in args:
        inner = [a for a in args if a is not type(None)]
        return " or ".join(_type_name(a) for a in inner) + " or None"
    return getattr(kind, "__name__", str(kind))


def _default(field: dataclasses.Field) -> str:
    if field.default is not dataclasses.MISSING:
        value = field.default
        return f'`"{value}"`' if isinstance(value, str) else f"`{value!r}`"
    if field.default_factory is not dataclasses.MISSING:
        return "see below"
    return "required"


def _summary(cls: type) -> str:
    """The first paragraph of the class docstring, on one line."""
    doc = inspect.getdoc(cls) or ""
    return " ".join(doc.split("\n\n")[0].split()).replace("``", "`")


def fields_table(cls: type) -> list[str]:
    """The Markdown table of ``cls``'s fields: name, type, default, help text.

    Raises
    ------
    ParameterError
        When a field that is not a nested parameter class has no help text: every user
        parameter must say what it means.
    """
    hints = typing.get_type_hints(cls)
    lines = ["| parameter | type | default | meaning |", "|---|---|---|---|"]
    for field in dataclasses.fields(cls):
        kind = hints[field.name]
        if dataclasses.is_dataclass(kind):
            continue  # a nested parameter class has its own section
        help_text = field.metadata.get("help")
        if not help_text:
            raise ParameterError(f"{cls.__name__}.{field.name} has no help text in its metadata")
        meaning = help_text.replace("|", "\\|")
        lines.append(f"| `{field.name}` | {_type_name(kind)} | {_default(field)} | {meaning} |")
    return lines


def section_markdown(section: Section) -> str:
    """One class as a heading, what it is, how it is set, and the table of its fields."""
    cls = section.cls()
    lines = [
        f"## {section.title}",
        "",
        f"`{cls.__module__}.{cls.__name__}`: {_summary(cls)}",
        "",
        f"Set with: {section.where}",
        "",
        *fields_table(cls),
    ]
    return "\n".join(lines) + "\n"


def render(sections: tuple[Section, ...] = SECTIONS) -> str:
    """The whole reference as Markdown."""
    return "\n".join([_HEADER, *(section_markdown(s) for s in sections)])


def main(argv: list[str] | None = None) -> int:
    """Write the reference (``--check``: only say whether the file is up to date)."""
    parser = argparse.ArgumentParser(
        prog=COMMAND, description="Write docs/parameters.md from the parameter classes."
    )
    parser.add_argument(
        "out", nargs="?", type=Path, default=DEFAULT_OUT, help=f"(default: {DEFAULT_OUT})"
    )
    parser.add_argument("--check", action="store_true", help="exit 1 if OUT is out of date")
    args = parser.parse_args(argv)
    text = render()
    current = args.out.read_text(encoding="utf-8") if args.out.is_file() else None
    if args.check:
        if current != text:
            print(f"{args.out} is out of date; run: {COMMAND}", file=sys.stderr)
            return 1
        print(f"{args.out} is up to date")
        return 0
    if current == text:
        print(f"{args.out} is up to date")
    else:
        atomic_write_text(args.out, text)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
