"""``stackplan preprocess SCAN --out DIR``: a scan (or a folder of single-object files) in,
simulation-ready objects out."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from tqdm import tqdm

from stackplan.cli.common import add_dataclass_arguments, dataclass_from_args
from stackplan.geometry.decompose import DecompositionParams
from stackplan.geometry.objectfiles import NOT_LARGEST
from stackplan.preprocess import (
    PreprocessEvent,
    PreprocessParams,
    ReconstructionParams,
    preprocess_scan,
)

_NESTED = ("decomposition", "reconstruction")
_REASON_TEXT = {
    "below size threshold": "below the size threshold",
    NOT_LARGEST: "besides the largest component of their file",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "preprocess",
        help="turn a scan into simulation-ready objects",
        description=(
            "Read a scene scan (.obj mesh or vertices only, .ply, .stl), split it into objects "
            "(reconstructing surfaces from a point cloud), or read a folder of mesh files, one "
            "object each (its largest connected component, named by the file's stem, no "
            "ground removal); compute mass properties, decompose "
            "each object into convex parts and write an objects set: per object a folder with "
            "the full mesh, convex parts, convex.urdf, full.urdf and object.json, and a "
            "manifest objects.json."
        ),
    )
    parser.add_argument(
        "scan", type=Path, help="scene file (.obj, .ply or .stl), or a folder of one-object files"
    )
    parser.add_argument("--out", type=Path, required=True, help="objects set folder to write")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing DIR")
    parser.add_argument(
        "--workers", type=int, default=0, help="worker processes (default: 0 = all cores)"
    )
    parser.add_argument(
        "--cache", type=Path, default=None, help="per-object cache folder (default: ~/.cache)"
    )
    add_dataclass_arguments(parser.add_argument_group("pipeline"), PreprocessParams)
    add_dataclass_arguments(parser.add_argument_group("decomposition"), DecompositionParams)
    add_dataclass_arguments(parser.add_argument_group("point clouds"), ReconstructionParams)
    parser.set_defaults(func=run)


def params_from_args(args: argparse.Namespace) -> PreprocessParams:
    """The pipeline parameters given by the flags (dataclass defaults otherwise)."""
    decomposition = dataclass_from_args(DecompositionParams, args)
    reconstruction = dataclass_from_args(ReconstructionParams, args)
    top = dataclass_from_args(PreprocessParams, args)
    return dataclasses.replace(top, decomposition=decomposition, reconstruction=reconstruction)


def run(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    with tqdm(total=0, unit="object", desc="preprocess", file=sys.stderr, leave=False) as bar:

        def progress(event: PreprocessEvent) -> None:
            if event.stage == "objects":
                bar.total = event.total
                bar.n = event.done
                if event.object_id:
                    bar.set_postfix_str(event.object_id)
                bar.refresh()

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
    print(f"wrote {objects.root}: {len(objects)} objects from {args.scan}")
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
            print(f"  dropped: ground ({fragment.points} points, {fragment.size_m:.2f} m)")
    reasons = sorted({f.reason for f in result.dropped} - {"ground"})
    for reason in reasons:
        pieces = [f for f in result.dropped if f.reason == reason]
        largest = max(f.size_m for f in pieces)
        print(
            f"  dropped: {len(pieces)} pieces {_REASON_TEXT.get(reason, f'({reason})')} "
            f"(largest {100 * largest:.1f} cm; listed in objects.json)"
        )
    if result.reused:
        print(f"  {len(result.reused)} objects reused from the cache (unchanged input)")
    return 0
