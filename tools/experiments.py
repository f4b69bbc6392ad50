"""``make experiments``: the paper-setting experiments on the local Dask executor, timed.

Runs, each through the ``uavplan bench`` command a user would type, writing JSON and
PNGs under ``out/experiments/`` (resumable where the command supports it):

1. CEC2017: D = 30, 30 runs, pop 30, all 29 functions, the command's default methods,
   once at equal iterations (the paper: 1000 iterations each) and once at equal
   evaluations (30,030 per run: PSO's in 1000 iterations at pop 30);
2. terrain: map1 and map2 with the paper's 7 planners, 30 runs, and the DEM scenario spso
   with PSO, GWO and AHAPSO, 10 runs; pop 50, at equal evaluations (``bench terrain``'s
   default: 15,050 per run, what PSO spends in the paper's 300 iterations);
3. obstacles: env1-env4, every planner, 10 runs;
4. tracking: the paper's two PID/LQR/ELQR tables;
5. reliability: the fault table, 100 trials per setting.

Then prints how long each took on this machine. ``--quick`` shrinks every budget
(a smoke run of the same pipeline; terrain then gets 1,550 evaluations per run).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

OUT = Path("out/experiments")


def steps(quick: bool) -> list[tuple[str, list[str]]]:
    runs30 = "2" if quick else "30"
    cec = ["--dim", "10" if quick else "30", "--runs", runs30, "--iters", "50" if quick else "1000",
           "--pop", "30"] + (["--functions", "1,5"] if quick else [])
    return [
        ("cec2017 (equal iterations)", ["bench", "cec2017", *cec, "--json", str(OUT / "cec2017.json"),
                                        "--plot", str(OUT / "cec2017"), "--resume"]),
        ("cec2017 (equal evaluations)", ["bench", "cec2017", *cec, "--max-nfev",
                                         "3030" if quick else "30030",
                                         "--json", str(OUT / "cec2017-nfev.json"), "--resume"]),
        ("terrain map1/map2", ["bench", "terrain", "--scenarios", "map1,map2", "--planners",
                               "pso,gwo,dbo,ssa,clspso,sapso,ahapso", "--runs", runs30,
                               *(["--max-nfev", "1550"] if quick else []),
                               "--json", str(OUT / "terrain.json"), "--plot", str(OUT / "terrain")]),
        ("terrain spso (DEM)", ["bench", "terrain", "--scenarios", "spso", "--planners",
                                "pso,gwo,ahapso", "--runs", "2" if quick else "10",
                                *(["--max-nfev", "1550"] if quick else []),
                                "--json", str(OUT / "terrain-spso.json")]),
        ("obstacles env1-4", ["bench", "obstacles", "--runs", "1" if quick else "10",
                              "--json", str(OUT / "obstacles.json"), "--plot", str(OUT / "obstacles")]),
        ("tracking", ["bench", "tracking", "--runs", "2" if quick else "10",
                      "--json", str(OUT / "tracking.json")]),
        ("reliability", ["bench", "reliability", "--trials", "3" if quick else "100",
                         "--json", str(OUT / "reliability.json")]),
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny budgets: a smoke run")
    ap.add_argument("--only", help="comma-separated step name prefixes")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    exe = str(Path(sys.executable).with_name("uavplan"))
    env = dict(os.environ, UAVPLAN_EXECUTOR=os.environ.get("UAVPLAN_EXECUTOR", "local"))
    timings: list[tuple[str, float, int]] = []
    for name, argv in steps(args.quick):
        if args.only and not any(name.startswith(p) for p in args.only.split(",")):
            continue
        for flag, value in zip(argv, argv[1:], strict=False):
            if flag == "--plot":
                Path(value).mkdir(parents=True, exist_ok=True)
        print(f"\n=== {name}: uavplan {' '.join(argv)}", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call([exe, *argv], env=env)
        timings.append((name, time.perf_counter() - t0, rc))
    print(f"\n{'experiment':<30} {'wall':>10}  exit   ({os.cpu_count()} cores, executor {env['UAVPLAN_EXECUTOR']})")
    for name, dt, rc in timings:
        print(f"{name:<30} {dt / 60:8.1f} min  {rc}")
    return 1 if any(rc not in (0,) for _, _, rc in timings) else 0


if __name__ == "__main__":
    sys.exit(main())
