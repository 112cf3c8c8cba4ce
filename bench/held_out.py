#!/usr/bin/env python3
"""Draws crossing scenarios over the real tiles in ../shared/terrain, outside the project.

The search's measures (issue 17: every seed feasible with one J, seconds a plan) are checked on
cases no setting was tuned on. This draws them reproducibly: the draw's seed fixes every case.
Case k has three vehicles for even k and four for odd k (`--vehicles N`: N in every case); the
tiles take turns. Each vehicle
crosses a circle of radius R (6500-9000 ft; at most 7500 and 6500 ft on the two small tiles)
to the far side, its line shifted by up to 1500 ft, so every route passes near the middle.
Model, K (0.3-0.6), h_scale (500 or 1000 ft) and speeds (100-140 ft/s) are drawn; W is the
paper's 810000 and h_ref the region's lowest height.

Usage, from the project root (python3 only, no packages):
  bench/held_out.py SEED OUT_DIR [COUNT=10] [--vehicles N]
  for f in OUT_DIR/*.toml; do ./target/release/noe plan $f --quiet --seed 1 --out /tmp/x-$(basename $f .toml); done
"""

import argparse
import math
import os
import random

# Tile (under the terrain folder), the local origin's latitude and longitude ranges (None:
# near the small tile's south-west corner, below), the grid spacing in ft.
TILES = [
    ("srtm/N44W072.hgt", (44.05, 44.75), (-71.95, -71.35), 150.0),
    ("srtm/N00E010.hgt", (0.05, 0.75), (10.05, 10.75), 150.0),
    ("srtm/N00E011.hgt", (0.05, 0.75), (11.05, 11.75), 150.0),
    ("asc/jacksboro_fault_dem.asc", None, None, 150.0),
    ("geotiff/pysheds_dem.tif", None, None, 100.0),
]


def draw(seed, out, count, terrain, vehicles_each=None):
    rng = random.Random(seed)
    os.makedirs(out, exist_ok=True)
    for k in range(count):
        tile, lat, lon, spacing = TILES[(k + seed) % len(TILES)]
        n = vehicles_each or (3 if k % 2 == 0 else 4)
        radius = rng.uniform(6500, 9000)
        if tile.startswith("asc"):
            origin = (36.25 + rng.uniform(0.0, 0.03), -84.30 + rng.uniform(0.0, 0.03))
            radius = min(radius, 7500)
        elif tile.startswith("geotiff"):
            origin = (32.55 + rng.uniform(0.0, 0.01), -97.45 + rng.uniform(0.0, 0.01))
            radius = min(radius, 6500)
        else:
            origin = (rng.uniform(*lat), rng.uniform(*lon))
        model = rng.choice(["simplified", "ltp"])
        k_mask = round(rng.uniform(0.3, 0.6), 2)
        h_scale = rng.choice([500.0, 1000.0])
        first = rng.uniform(0, math.pi)
        vehicles = []
        for i in range(n):
            angle = first + i * math.pi / n + rng.uniform(-0.15, 0.15)
            shift = (rng.uniform(-1500, 1500), rng.uniform(-1500, 1500))
            dx, dy = radius * math.cos(angle), radius * math.sin(angle)
            start = (radius + shift[0] + dx, radius + shift[1] + dy)
            target = (radius - shift[0] - dx, radius - shift[1] - dy)
            vehicles.append((start, target, round(rng.uniform(100, 140))))
        name = f"h{seed}-{k:02d}"
        lines = [
            f'name = "{name}"',
            f'description = "held out (bench/held_out.py {seed}): {n} aircraft crossing over {tile}"',
            'units = "ft"',
            f'model = "{model}"',
            'form = "costate"',
            "[cost]",
            f"K = {k_mask}",
            "W = 810000.0",
            'h_ref = "min"',
            f"h_scale = {h_scale}",
            "[integration]",
            "dt = 0.02",
            "t_max = 400.0",
            "[requirements]",
            "min_separation = 30.0",
            "miss = 1.0",
            "[terrain]",
            'kind = "file"',
            f'file = "{os.path.join(terrain, tile)}"',
            f"origin = [{origin[0]:.4f}, {origin[1]:.4f}]",
            f"spacing = {spacing}",
            "margin = 4000.0",
        ]
        if tile.startswith("asc"):
            lines.append('crs = "EPSG:4326"')
        for i, (start, target, speed) in enumerate(vehicles):
            lines += [
                "[[vehicles]]",
                f'name = "{i + 1}"',
                f"start = [{start[0]:.0f}, {start[1]:.0f}]",
                f"target = [{target[0]:.0f}, {target[1]:.0f}]",
                f"speed = {speed}.0",
            ]
        with open(os.path.join(out, f"{name}.toml"), "w") as f:
            f.write("\n".join(lines) + "\n")
        print(f"{name}: {n} vehicles over {tile}, {model}, K {k_mask}, h_scale {h_scale:.0f} ft")


if __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("seed", type=int, help="the draw's seed: the same seed, the same cases")
    ap.add_argument("out", help="folder for the TOMLs (made if missing)")
    ap.add_argument("count", type=int, nargs="?", default=10)
    ap.add_argument("--terrain", default=os.path.normpath(os.path.join(here, "../../shared/terrain")),
                    help="the shared terrain folder (default: ../shared/terrain beside the project)")
    ap.add_argument("--vehicles", type=int, choices=range(1, 9), metavar="N",
                    help="vehicles in every case (1-8; default: 3 and 4 in turn)")
    a = ap.parse_args()
    draw(a.seed, a.out, a.count, os.path.abspath(a.terrain), a.vehicles)
