"""Write a seeded synthetic kilometre-scale DEM (GeoTIFF) and a route scenario over it (issue 22).

    python tools/make_dem.py --out dem.tif --scenario route.toml          # 5,000 x 5,000 cells of 5 m
    uavplan plan route.toml --out p.json                                  # the terrain default planner

The raster is ``missions.synthetic_dem`` (fractal value noise, float32, uncompressed and
contiguous with GeoKeys, so the scenario loader memory-maps it): 25 million cells take
about 3 s and a 100 MB file. ``--scenario`` also writes a terrain scenario with a
straight-line route of ``--route-km`` (20 km) along the diagonal, start and goal
``--agl`` metres above the ground; it names the DEM relative to the scenario's directory
when it can. Both files are written atomically. Bad input: one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="GeoTIFF to write (.tif)")
    ap.add_argument("--scenario", default=None, help="also write a route scenario (.toml) over the DEM")
    ap.add_argument("--side", type=int, default=5000, help="cells per side (default 5000)")
    ap.add_argument("--cell", type=float, default=5.0, help="cell size in metres (default 5)")
    ap.add_argument("--relief", type=float, default=800.0, help="relief in metres (default 800)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the relief (default 0)")
    ap.add_argument("--route-km", type=float, default=20.0, help="route length in km (default 20)")
    ap.add_argument("--agl", type=float, default=150.0, help="start and goal height above ground (m)")
    args = ap.parse_args(argv)
    from groundstation.fileio import atomic_write_text
    from missions.synthetic_dem import SyntheticDem, route_scenario_toml, write_synthetic_dem

    try:
        s = SyntheticDem(side_cells=args.side, cell_m=args.cell, relief_m=args.relief, seed=args.seed)
        reach = 1000 * args.route_km / 2 / math.sqrt(2) + 1000.0  # route_scenario_toml's 1 km margin
        if args.scenario is not None and not reach <= s.extent_m / 2 - s.cell_m:
            raise ValueError(f"a {args.route_km:g} km route does not fit on a {s.extent_m / 1000:g} km square "
                             "with its 1 km margin; make --side or --cell larger")
        write_synthetic_dem(args.out, s)
        if args.scenario is not None:
            ref = os.path.relpath(Path(args.out).resolve(), Path(args.scenario).resolve().parent)
            text = route_scenario_toml(args.out, dem_ref=ref, route_m=1000 * args.route_km, agl_m=args.agl)
            atomic_write_text(args.scenario, text)
    except (ValueError, OSError) as e:
        sys.stderr.write(f"make_dem: {e}\n")
        return 2
    sys.stderr.write(f"{args.out}: {s.side_cells:,} x {s.side_cells:,} cells of {s.cell_m:g} m "
                     f"({s.extent_m / 1000:g} km square), seed {s.seed}\n")
    if args.scenario is not None:
        sys.stderr.write(f"{args.scenario}: {args.route_km:g} km route over it\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
