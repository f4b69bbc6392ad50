"""Seeded random cylinder fields at Env 3's density (issue 22: planning at city scale).

:func:`random_field` draws ``n`` cylinders the way a new user tries a large world:
Env 3's obstacles (its 12 radius/height pairs, drawn with replacement) spread over a
square whose side keeps Env 3's density (12 cylinders per 200 m x 200 m, so
``side = 200 sqrt(n / 12)`` m: 577 m for 100, 1,826 m for 1,000, 5,774 m for 10,000),
with start and goal in opposite corners at Env 3's offsets (``(10, 10, 10)`` and
``(side - 10, side - 10, 15)``) and Env 3's altitude range (0-100 m).

Choices the issue leaves open (all arguments of :func:`random_field`):

* Cylinders do not overlap: each keeps ``min_gap_m`` (1 m) from every other, so the
  field is separate buildings, as Env 3's are (its narrowest gap is 8 m), rather than
  merged blobs. Centres are drawn uniformly and rejected when too close (at most
  ``max_tries`` draws per cylinder); at Env 3's density under 4% of the area is
  covered, so rejections are rare.
* Start and goal keep ``endpoint_clear_m`` (15 m) horizontally from every wall, so a
  plan is never impossible by construction at the endpoints.

Same ``rng`` state, same field. The result is a plain :class:`~planners.scenario.Scenario`;
``missions.scenarios.dumps`` writes it in the bundled scenario format
(``tools/make_field.py`` does both).
"""

from __future__ import annotations

import math

import numpy as np

from planners.scenario import Bounds, Cylinder, Home, Scenario

#: Env 3 (paper, as printed in ``missions/data/env3.toml``): (radius, height) pairs.
ENV3_CYLINDERS: tuple[tuple[float, float], ...] = (
    (6, 60), (6, 50), (7, 60), (6, 53), (6, 35), (6, 20), (6, 28), (6, 40), (6, 90), (8, 55),
    (5, 30), (7, 69))
#: Env 3's density: 12 cylinders on 200 m x 200 m.
ENV3_AREA_PER_CYLINDER_M2 = 200.0 * 200.0 / 12
#: PX4 SITL default home (Zurich), as the bundled Env 1-4.
DEFAULT_HOME = Home(lat=47.397742, lon=8.545594, alt=488.0)


def field_side_m(n: int) -> float:
    """Side (m) of the square holding ``n`` cylinders at Env 3's density."""
    return math.sqrt(n * ENV3_AREA_PER_CYLINDER_M2)


def random_field(n: int, *, rng: np.random.Generator, min_gap_m: float = 1.0,
                 endpoint_clear_m: float = 15.0, max_tries: int = 100,
                 name: str | None = None) -> Scenario:
    """A random obstacle field of ``n`` cylinders at Env 3's density (see the module docstring).

    Raises ``ValueError`` for ``n < 1``, negative gaps, or when a cylinder cannot be
    placed in ``max_tries`` draws (only with gaps far wider than the defaults).
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if min_gap_m < 0 or endpoint_clear_m < 0 or max_tries < 1:
        raise ValueError("min_gap_m and endpoint_clear_m must be >= 0 and max_tries >= 1")
    side = field_side_m(n)
    start = (10.0, 10.0, 10.0)
    goal = (side - 10.0, side - 10.0, 15.0)
    kinds = np.array(ENV3_CYLINDERS, dtype=float)[rng.integers(0, len(ENV3_CYLINDERS), n)]
    r_max = float(kinds[:, 0].max())
    cell = 2 * r_max + min_gap_m  # a spatial hash: only the 9 neighbouring cells can conflict
    grid: dict[tuple[int, int], list[int]] = {}
    centers = np.zeros((n, 2))
    ends = np.array([start[:2], goal[:2]])
    for i, (radius, _h) in enumerate(kinds):
        for _ in range(max_tries):
            c = rng.uniform(radius, side - radius, 2)
            if (np.hypot(*(ends - c).T) - radius < endpoint_clear_m).any():
                continue
            gx, gy = int(c[0] // cell), int(c[1] // cell)
            near = [j for dx in (-1, 0, 1) for dy in (-1, 0, 1) for j in grid.get((gx + dx, gy + dy), ())]
            if near and (np.hypot(*(centers[near] - c).T) - kinds[near, 0] - radius < min_gap_m).any():
                continue
            centers[i] = c
            grid.setdefault((gx, gy), []).append(i)
            break
        else:
            raise ValueError(f"could not place cylinder {i} of {n} in {max_tries} draws")
    obstacles = tuple(Cylinder(center=(round(float(x), 2), round(float(y), 2)), radius=float(r),
                               height=float(h))
                      for (x, y), (r, h) in zip(centers, kinds, strict=True))
    side_r = round(side, 2)
    return Scenario(
        name=name or f"field{n}", kind="obstacles",
        description=(f"Random field: {n} cylinders at Env 3's density (Env 3's radii and heights) "
                     f"on {side_r:g} m x {side_r:g} m, start and goal in opposite corners "
                     "(missions.random_field)."),
        bounds=Bounds(x=(0.0, side_r), y=(0.0, side_r), z=(0.0, 100.0)),
        start=start, goal=(round(goal[0], 2), round(goal[1], 2), goal[2]), home=DEFAULT_HOME,
        obstacles=obstacles)


__all__ = ["ENV3_CYLINDERS", "field_side_m", "random_field"]
