"""Resource limits the planners need, checked before any array is allocated.

Every planner's work grows with the product of a few sizes: the swarm (``pop_size``),
the waypoints per path, the samples per leg, the obstacles. Each size has a named limit
here, and :func:`check_work` estimates one evaluation's size from a scenario and a
parameter object and refuses (``ValueError`` naming the limit) what exceeds one. The
limits the planners do not need (file size, nesting depth, mission items, workers) are
in :mod:`missions.limits`, which re-exports these; the README's "Limits" section lists
them all.

The numbers are far above anything the paper or a vehicle uses and far below what would
exhaust a workstation: each is sized so that one evaluation stays under about 1 GB.
"""

from __future__ import annotations

import math
from typing import Any

#: Cylinders + radars + moving obstacles in one scenario. Env 3 (the densest of the paper)
#: has 25; each obstacle costs a few hundred bytes of scenario and, per evaluation, one
#: distance per sample (the clearance is computed in chunks, see ``planners.geometry``).
MAX_OBSTACLES = 10_000
#: Waypoints in one path (a path file, a planner's ``n_waypoints``). The paper uses 10;
#: a MAVLink mission holds at most 65,535 items, and a path longer than this is not a
#: plan but a recording.
MAX_WAYPOINTS = 10_000
#: Swarm or population size (``pop_size``). The paper: 30 (CEC2017) and 50 (maps).
MAX_POPULATION = 100_000
#: Points sampled in one evaluation of a swarm: ``pop_size x (legs x samples per leg + 1)``.
#: 4 million points are 96 MB of coordinates; the cost terms need a few such arrays.
MAX_SAMPLES_PER_EVALUATION = 4_000_000
#: Sample-obstacle distances in one evaluation (``samples x obstacles``): 400 million is
#: about a second of work per evaluation on one core; more would make a plan of 300
#: iterations take hours.
MAX_DISTANCES_PER_EVALUATION = 400_000_000
#: Most steps an FPAPF/APF rollout's per-metre budget grants (``Termination.budget``):
#: twice the ~2,900 steps FPAPF takes on the scale benchmark's longest route (8 km across
#: 10,000 cylinders); a hostile 1e7 m route stops on its step budget in seconds instead of
#: asking 2.8e7 steps and running for hours.
MAX_ROLLOUT_STEPS = 6_000


class LimitError(ValueError):
    """An input beyond a named resource limit (bad input: exit 2, one line)."""


def check_count(n: int, limit: int, what: str, why: str = "") -> None:
    """``n`` items of ``what`` against ``limit`` (LimitError naming both)."""
    if n > limit:
        raise LimitError(f"{n:,} {what}, more than the {limit:,} allowed" + (f" ({why})" if why else ""))


def obstacle_count(scenario: Any) -> int:
    """Obstacles every sample is measured against: cylinders, radars, moving obstacles,
    prisms and no-fly zones (the polygon solids of ``planners.prisms``; timed zones are
    the world's future, which the planners do not read)."""
    return (len(scenario.obstacles) + len(scenario.radars) + len(scenario.moving_obstacles)
            + len(getattr(scenario, "prisms", ())) + len(getattr(scenario, "no_fly_zones", ())))


def check_work(scenario: Any, params: Any) -> None:
    """Refuse a planning run whose evaluation would exceed a limit, before it starts.

    ``params`` is any planner's parameter object (or None: the planner's defaults, which
    are within every limit); the sizes it names (``pop_size``, ``n_waypoints``,
    ``samples_per_leg``) are checked, and so is their product with the scenario's
    obstacles.
    """
    from planners.geometry import samples_per_leg

    check_count(obstacle_count(scenario), MAX_OBSTACLES, "obstacles in the scenario")
    if params is None:
        return
    pop = getattr(params, "pop_size", None)
    waypoints = getattr(params, "n_waypoints", None)
    if isinstance(pop, int):
        check_count(pop, MAX_POPULATION, "particles (--pop)")
    if isinstance(waypoints, int):
        check_count(waypoints, MAX_WAYPOINTS, "waypoints per path (--waypoints)")
    if not (isinstance(pop, int) and isinstance(waypoints, int)):
        return
    k = getattr(params, "samples_per_leg", None)
    k = k if isinstance(k, int) and k > 0 else samples_per_leg(scenario)
    samples = max(pop, 1) * ((max(waypoints, 0) + 1) * k + 1)
    check_count(samples, MAX_SAMPLES_PER_EVALUATION,
                "samples per evaluation", f"--pop {pop} x {waypoints + 1} legs x {k} samples per leg")
    distances = samples * obstacle_count(scenario)
    check_count(distances, MAX_DISTANCES_PER_EVALUATION, "sample-obstacle distances per evaluation",
                f"{samples:,} samples x {obstacle_count(scenario):,} obstacles")


def check_finite_size(x: float, limit: float, what: str) -> None:
    """A length or size (m) against ``limit`` (LimitError)."""
    if not math.isfinite(x) or abs(x) > limit:
        raise LimitError(f"{what} {x:g} m is beyond the {limit:g} m allowed")


__all__ = ["MAX_DISTANCES_PER_EVALUATION", "MAX_OBSTACLES", "MAX_POPULATION", "MAX_SAMPLES_PER_EVALUATION",
           "MAX_WAYPOINTS", "LimitError", "check_count", "check_work", "obstacle_count"]
