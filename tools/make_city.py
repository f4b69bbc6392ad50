"""Write the bundled example city (``missions/data/city.geojson`` and ``city.toml``).

A seeded, made-up town of 36 blocks (a 6 x 6 grid of 40 m blocks and 20 m streets near
Zurich), each block one building of 12-45 m (a few L-shaped, one with a courtyard), and
a no-fly polygon (a hospital helipad, ground to 120 m) over two blocks. The TOML is what
``uavplan import city.geojson --out city.toml`` makes of it.

Run: ``.venv/bin/python tools/make_city.py`` (same output every run).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pymap3d
import tomli_w

from missions import geojson

ORIGIN = (47.3960, 8.5480)  # lat, lon of the grid's south-west corner
BLOCK, STREET, N = 40.0, 20.0, 6
DATA = Path(__file__).resolve().parents[1] / "missions" / "data"


def _lonlat(xy: np.ndarray) -> list[list[float]]:
    lat, lon, _ = pymap3d.enu2geodetic(xy[:, 0], xy[:, 1], 0.0, *ORIGIN, 0.0)
    ring = [[round(float(lo), 8), round(float(la), 8)] for la, lo in zip(lat, lon, strict=True)]
    return ring + ring[:1]


def main() -> None:
    rng = np.random.default_rng(22)
    feats = []
    zone_blocks = {(3, 2), (4, 2)}
    for i in range(N):
        for j in range(N):
            if (i, j) in zone_blocks:
                continue
            x0, y0 = i * (BLOCK + STREET), j * (BLOCK + STREET)
            inset = rng.uniform(2, 6, 4)
            x1, y1 = x0 + BLOCK - inset[1], y0 + BLOCK - inset[3]
            x0, y0 = x0 + inset[0], y0 + inset[2]
            kind = rng.choice(["box", "box", "L", "court"], p=[0.5, 0.2, 0.2, 0.1])
            if kind == "L":
                mx, my = (x0 + x1) / 2, (y0 + y1) / 2
                ext = np.array([[x0, y0], [x1, y0], [x1, my], [mx, my], [mx, y1], [x0, y1]])
                holes = []
            else:
                ext = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
                holes = []
                if kind == "court":
                    c = np.array([[x0 + 10, y0 + 10], [x0 + 10, y1 - 10], [x1 - 10, y1 - 10], [x1 - 10, y0 + 10]])
                    holes = [_lonlat(c)]
            props = {"name": f"block {chr(65 + i)}{j + 1}", "height": round(float(rng.uniform(12, 45)), 1)}
            feats.append({"type": "Feature", "properties": props,
                          "geometry": {"type": "Polygon", "coordinates": [_lonlat(ext), *holes]}})
    x0, y0 = 3 * (BLOCK + STREET), 2 * (BLOCK + STREET)
    zone = np.array([[x0 - 5, y0 - 5], [x0 + 2 * BLOCK + STREET + 5, y0 - 5],
                     [x0 + 2 * BLOCK + STREET + 5, y0 + BLOCK + 5], [x0 + BLOCK, y0 + BLOCK + 15],
                     [x0 - 5, y0 + BLOCK + 5]])
    feats.append({"type": "Feature", "properties": {"name": "hospital helipad", "layer": "no_fly",
                                                    "zmax": 120},
                  "geometry": {"type": "Polygon", "coordinates": [_lonlat(zone)]}})
    text = json.dumps({"type": "FeatureCollection", "features": feats}, indent=1) + "\n"
    (DATA / "city.geojson").write_text(text)
    doc = geojson.loads(text, geojson.ImportOptions(name="city", home_alt_m=410.0))
    doc["description"] = ("Example city: 34 buildings (12-45 m) on a 6 x 6 grid of 20 m streets and a "
                          "no-fly polygon over a hospital helipad; WGS84, altitudes above ground "
                          "(tools/make_city.py)")
    (DATA / "city.toml").write_text(tomli_w.dumps(doc))


if __name__ == "__main__":
    main()
