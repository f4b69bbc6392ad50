"""The operator's pipeline, once, under every front-end: open -> plan -> check -> mission
-> export / upload -> start -> fly -> command.

The CLI (``groundstation.cli``), the app (``groundstation.tui``) and the demo only gather
input, call these functions and show what they return; every safety decision is taken
here, by :func:`~groundstation.pipeline.checks.gate`, with the same words for all of them.

* :mod:`.opening`: scenarios, path files (status recomputed against their own
  scenario), mission files; the catalogue of bundled scenarios.
* :mod:`.planning`: a planner's parameters from operator options, the run and its
  progress, the path file.
* :mod:`.build`: path -> mission (simplify, fence, rally, frame, speed, end action) and
  the export file (atomic, never over a device or a directory).
* :mod:`.checks`: :func:`check_mission` (legs, altitude band, flyability, flight time) and
  :func:`gate` (those, plus the vehicle: position, launch point, battery, mission aboard).
* :mod:`.vehicle`: upload, start, fly and in-flight commands through the gate; the
  built-in emulator; the app's long-lived :class:`VehicleSession`.

Bad input raises :class:`PipelineError` (one line); a refusal is a :class:`Verdict`
(raised as :class:`Refused` from the coroutines that had to stop).
"""

from groundstation.pipeline.checks import (
    UNCHECKED,
    GateLimits,
    MissionCheck,
    VehicleFacts,
    Verdict,
    check_mission,
    controllers_for,
    gate,
    run_verify,
)
from groundstation.pipeline.errors import PipelineError, Refused

__all__ = ["UNCHECKED", "GateLimits", "MissionCheck", "PipelineError", "Refused", "VehicleFacts",
           "Verdict", "check_mission", "controllers_for", "gate", "run_verify"]
