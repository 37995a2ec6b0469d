"""Preprocessing benchmarks (a script, not a test): prints tables.

    python benchmarks/preprocess_bench.py decomposers   # V-HACD vs CoACD on the demo rocks
    python benchmarks/preprocess_bench.py scene30       # a 30-rock generated scene, all cores
    python benchmarks/preprocess_bench.py large         # 2 M-point scan, 1 M-face mesh, memory
    python benchmarks/preprocess_bench.py all

Each large case runs in its own process so its peak resident memory (``ru_maxrss`` of the
process and of its worker processes) is its own.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from importlib import resources
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from stackplan.geometry.decompose import DecompositionParams, decompose
from stackplan.geometry.massprops import principal_frame
from stackplan.geometry.rocks import SceneParams, scene_file_bytes
from stackplan.geometry.scanio import read_scan
from stackplan.geometry.split import ground_component, split_components
from stackplan.preprocess import PreprocessParams, preprocess_scan

#: The synthetic rock scene shipped for this benchmark (see src/stackplan/data/README.md).
DEMO_ROCKS = Path(str(resources.files("stackplan") / "data" / "demo_rocks.obj"))

DECOMPOSERS = {
    "coacd t=0.03 (full default)": DecompositionParams(decomposer="coacd"),
    "coacd t=0.05": DecompositionParams(decomposer="coacd", coacd_fine_threshold=0.05),
    "coacd t=0.1 (convex default)": DecompositionParams(
        decomposer="coacd", coacd_fine_threshold=0.1
    ),
    "vhacd 8 hulls": DecompositionParams(decomposer="vhacd", vhacd_fine_hulls=8),
    "vhacd 16 hulls": DecompositionParams(decomposer="vhacd", vhacd_fine_hulls=16),
    "vhacd 32 hulls": DecompositionParams(decomposer="vhacd", vhacd_fine_hulls=32),
    "convex hull": None,
}


def _inside_parts(points: np.ndarray, parts: list[trimesh.Trimesh]) -> np.ndarray:
    inside = np.zeros(len(points), dtype=bool)
    for part in parts:
        equations = ConvexHull(part.vertices).equations
        inside |= np.all(points @ equations[:, :3].T + equations[:, 3] <= 1e-9, axis=1)
    return inside


class VolumeProbe:
    """Uniform samples of a box around a mesh (its hull's bounds, padded 5 %), with their
    inside/outside status, shared by every decomposition of that mesh."""

    def __init__(self, mesh: trimesh.Trimesh, rng: np.random.Generator, count: int = 100_000):
        lo, hi = mesh.bounds
        pad = 0.05 * (hi - lo)
        self.lo, self.hi = lo - pad, hi + pad
        self.points = rng.uniform(self.lo, self.hi, size=(count, 3))
        self.in_mesh = np.concatenate(
            [mesh.contains(chunk) for chunk in np.array_split(self.points, 10)]
        )
        self.cell = float(np.prod(self.hi - self.lo)) / count / mesh.volume

    def errors(self, parts: list[trimesh.Trimesh]) -> tuple[float, float]:
        """(volume of parts XOR mesh, volume of the parts' union), relative to the mesh volume;
        parts reaching outside the padded box are clipped by it (counted as a lower bound)."""
        in_parts = _inside_parts(self.points, parts)
        return (
            float(np.count_nonzero(self.in_mesh ^ in_parts) * self.cell),
            float(np.count_nonzero(in_parts) * self.cell),
        )


def demo_rocks() -> list[trimesh.Trimesh]:
    scan = read_scan(DEMO_ROCKS)
    parts = split_components(scan.mesh())
    ground = ground_component(parts)
    rocks = [p for i, p in enumerate(parts) if i != ground]
    return [principal_frame(r, 2650.0)[0] for r in rocks]


def bench_decomposers() -> list[dict]:
    rocks = demo_rocks()
    rng = np.random.default_rng(0)
    probes = [VolumeProbe(rock, rng) for rock in rocks]
    rows = []
    for name, params in DECOMPOSERS.items():
        seconds, counts, sym, union = [], [], [], []
        for rock, probe in zip(rocks, probes, strict=True):
            start = time.perf_counter()
            if params is None:
                parts = [rock.convex_hull]
            else:
                parts = decompose(rock, params, level="fine")
            seconds.append(time.perf_counter() - start)
            counts.append(len(parts))
            s, u = probe.errors(parts)
            sym.append(s)
            union.append(u)
        rows.append(
            {
                "method": name,
                "seconds_mean": float(np.mean(seconds)),
                "seconds_max": float(np.max(seconds)),
                "parts_mean": float(np.mean(counts)),
                "parts_range": f"{min(counts)}-{max(counts)}",
                "sym_diff_mean_pct": 100 * float(np.mean(sym)),
                "sym_diff_max_pct": 100 * float(np.max(sym)),
                "union_over_mesh_pct": 100 * float(np.mean(union)),
            }
        )
    print(f"V-HACD vs CoACD on the {len(rocks)} demo rocks (fine level, one process)")
    print(
        "| method | time mean / max (s) | parts mean (range) | volume error mean / max (%) "
        "| parts' union / mesh volume (%) |"
    )
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['method']} | {r['seconds_mean']:.2f} / {r['seconds_max']:.2f} "
            f"| {r['parts_mean']:.1f} ({r['parts_range']}) "
            f"| {r['sym_diff_mean_pct']:.2f} / {r['sym_diff_max_pct']:.2f} "
            f"| {r['union_over_mesh_pct']:.1f} |"
        )
    print("volume error = volume of (parts XOR mesh) / mesh volume, 100 000 samples per rock")
    return rows


def _tree_rss_mb(root: int) -> tuple[float, float]:
    """Resident memory of process ``root`` alone and with all its descendants now, MB."""
    parents: dict[int, int] = {}
    rss: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(entry)] = int(fields[1])
        rss[int(entry)] = int(fields[21]) * resource.getpagesize()
    members, frontier = {root}, [root]
    while frontier:
        pid = frontier.pop()
        for child, parent in parents.items():
            if parent == pid and child not in members:
                members.add(child)
                frontier.append(child)
    return rss.get(root, 0) / 2**20, sum(rss.get(pid, 0) for pid in members) / 2**20


class PeakMemory:
    """Samples the resident memory of this process tree every 0.2 s in a thread."""

    def __init__(self) -> None:
        self.peak_mb = 0.0
        self.main_peak_mb = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            main, tree = _tree_rss_mb(os.getpid())
            self.main_peak_mb = max(self.main_peak_mb, main)
            self.peak_mb = max(self.peak_mb, tree)
            self._stop.wait(0.2)

    def __enter__(self) -> PeakMemory:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def make_case(case: str, folder: Path) -> None:
    """Write the input scan of ``case`` and its size (``size.json``) into ``folder``."""
    from stackplan.geometry.rocks import RockParams

    if case == "scene30":
        spec, suffix = SceneParams(count=30, ground=True), ".obj"
    elif case == "points2m":
        spec, suffix = SceneParams(count=10, ground=True, points=2_000_000), ".ply"
    elif case == "faces1m":
        spec, suffix = SceneParams(count=13, ground=True), ".obj"
    else:
        raise SystemExit(f"unknown case {case!r}")
    rock_params = RockParams(subdivisions=6) if case == "faces1m" else RockParams()
    scan = folder / f"scene{suffix}"
    scan.write_bytes(scene_file_bytes(spec, seed=1, suffix=suffix, rock_params=rock_params))
    loaded = read_scan(scan)
    size = {
        "scan": str(scan),
        "vertices": len(loaded.vertices),
        "faces": 0 if loaded.faces is None else len(loaded.faces),
        "file_mb": scan.stat().st_size / 2**20,
    }
    (folder / "size.json").write_text(json.dumps(size))


def run_case(case: str, folder: Path) -> dict:
    """Preprocess the scan :func:`make_case` wrote, in this fresh process; time and memory."""
    size = json.loads((folder / "size.json").read_text())
    start = time.perf_counter()
    with PeakMemory() as tree:
        result = preprocess_scan(
            size["scan"], folder / "objects", PreprocessParams(), cache_dir=folder / "cache"
        )
    seconds = time.perf_counter() - start
    return {
        "case": case,
        **size,
        "objects": len(result.objects),
        "dropped": len(result.dropped),
        "preprocess_s": seconds,
        "peak_rss_main_mb": tree.main_peak_mb,
        "peak_rss_tree_mb": tree.peak_mb,
        "cores": os.cpu_count(),
        "load_average": os.getloadavg()[0],
    }


def in_subprocess(case: str) -> dict:
    folder = Path(tempfile.mkdtemp(prefix=f"stackplan-bench-{case}-"))
    for step in ("_make", "_case"):
        out = subprocess.run(
            [sys.executable, __file__, step, case, str(folder)],
            check=True,
            capture_output=True,
            text=True,
        )
    return json.loads(out.stdout.strip().splitlines()[-1])


def print_cases(rows: list[dict]) -> None:
    print("| case | input | objects | preprocess (s) | peak RSS main / all processes (MB) | load |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        what = f"{r['vertices']:,} points" if not r["faces"] else f"{r['faces']:,} faces"
        print(
            f"| {r['case']} | {what} ({r['file_mb']:.0f} MB) | {r['objects']} "
            f"| {r['preprocess_s']:.1f} | {r['peak_rss_main_mb']:.0f} / "
            f"{r['peak_rss_tree_mb']:.0f} | {r['load_average']:.1f} |"
        )
    print(
        f"cores: {rows[0]['cores']}; peak resident memory of the preprocessing process and of "
        "the sum over it and its workers, sampled every 0.2 s from /proc; load = 1-minute "
        "load average at the end"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "what", choices=["decomposers", "scene30", "large", "all", "_make", "_case"]
    )
    parser.add_argument("case", nargs="?")
    parser.add_argument("folder", nargs="?", type=Path)
    args = parser.parse_args()
    if args.what == "_make":
        make_case(args.case, args.folder)
        return
    if args.what == "_case":
        print(json.dumps(run_case(args.case, args.folder)))
        return
    if args.what in ("decomposers", "all"):
        bench_decomposers()
    cases = {"scene30": ["scene30"], "large": ["points2m", "faces1m"]}
    cases["all"] = cases["scene30"] + cases["large"]
    if args.what in cases:
        print_cases([in_subprocess(case) for case in cases[args.what]])


if __name__ == "__main__":
    main()
