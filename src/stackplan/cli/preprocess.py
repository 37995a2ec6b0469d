"""``stackplan preprocess SCAN --out DIR``: a scan (or a folder of single-object files) in,
simulation-ready objects out."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from stackplan.cli.common import (
    LazyBar,
    add_command,
    add_dataclass_arguments,
    dataclass_from_args,
    field_names,
    split_key_values,
)
from stackplan.geometry.decompose import DecompositionParams
from stackplan.geometry.objectfiles import NOT_LARGEST
from stackplan.preprocess import (
    PreprocessEvent,
    PreprocessParams,
    ReconstructionParams,
    preprocess_scan,
)
from stackplan.text import plural

#: The nested parameter classes that ``--param`` sets, by their field of PreprocessParams.
_NESTED = (("decomposition", DecompositionParams), ("reconstruction", ReconstructionParams))
_REASON_TEXT = {
    "below size threshold": "below the size threshold",
    NOT_LARGEST: "besides the largest component of their file",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(
        subparsers,
        "preprocess",
        help="turn a scan into simulation-ready objects",
        usage="%(prog)s [-h] SCAN --out DIR [options]",
        description=(
            "Split a scene scan (a mesh or a point cloud) into objects, or read a folder of "
            "mesh files, one object each; compute each object's mass properties and convex "
            "parts; write an objects set (a folder per object, objects.json)."
        ),
        epilog="Every parameter, its default and its meaning: docs/parameters.md.",
    )
    parser.add_argument(
        "scan",
        metavar="SCAN",
        type=Path,
        help="scene file (.obj, .ply, .stl) or a folder of object files",
    )
    parser.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="objects set folder to write"
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    parser.add_argument(
        "--workers", type=int, default=0, help="worker processes (default: 0 = all cores)"
    )
    parser.add_argument(
        "--cache", type=Path, default=None, help="per-object cache folder (default: ~/.cache)"
    )
    add_dataclass_arguments(parser.add_argument_group("pipeline"), PreprocessParams)
    more = parser.add_argument_group(
        "decomposition and point clouds",
        "Keys of --param: " + ", ".join(_param_keys()) + ".",
    )
    add_dataclass_arguments(  # the one choice of the decomposition that is a flag too
        more, DecompositionParams, exclude=set(field_names(DecompositionParams)) - {"decomposer"}
    )
    more.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a parameter (VALUE as JSON, else text), repeatable",
    )
    parser.set_defaults(func=run)


def _param_keys() -> list[str]:
    """The keys ``--help`` lists for ``--param`` (every field of the nested classes that has
    no flag of its own)."""
    return [k for _, cls in _NESTED for k in field_names(cls) if k != "decomposer"]


def params_from_args(args: argparse.Namespace) -> PreprocessParams:
    """The pipeline parameters given by the flags and ``--param`` (defaults otherwise)."""
    values = split_key_values(args.param, dict(_NESTED), flag="--param")
    top = dataclass_from_args(PreprocessParams, args)
    nested = {name: dataclass_from_args(cls, args, **values[name]) for name, cls in _NESTED}
    return dataclasses.replace(top, **nested)


def run(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    with LazyBar(unit="object", desc="preprocess") as bar:

        def progress(event: PreprocessEvent) -> None:
            if event.stage == "objects" and event.total:
                bar.show(event.done, event.total, event.object_id)

        result = preprocess_scan(
            args.scan,
            args.out,
            params,
            workers=args.workers,
            cache_dir=args.cache,
            overwrite=args.overwrite,
            progress=progress,
        )
    objects = result.objects
    print(f"wrote {objects.root}: {plural(len(objects), 'object')} from {args.scan}")
    for obj in objects:
        parts = obj.metadata.get("parts", {})
        size = " x ".join(f"{100 * e:.1f}" for e in sorted(obj.extents_m, reverse=True))
        print(
            f"  {obj.id}: {obj.mass_kg:.3f} kg, {size} cm, "
            f"{parts.get('convex', '?')} convex / {parts.get('fine', '?')} fine parts, "
            f"{obj.metadata.get('mass_properties_method', '?')}"
        )
    for fragment in result.dropped:
        if fragment.reason == "ground":
            print(
                f"  dropped: ground ({plural(fragment.points, 'point')}, {fragment.size_m:.2f} m)"
            )
    reasons = sorted({f.reason for f in result.dropped} - {"ground"})
    for reason in reasons:
        pieces = [f for f in result.dropped if f.reason == reason]
        largest = max(f.size_m for f in pieces)
        print(
            f"  dropped: {plural(len(pieces), 'piece')} "
            f"{_REASON_TEXT.get(reason, f'({reason})')} "
            f"(largest {100 * largest:.1f} cm; listed in objects.json)"
        )
    if result.reused:
        print(f"  {plural(len(result.reused), 'object')} reused from the cache (unchanged input)")
    return 0
