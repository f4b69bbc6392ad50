"""Command modules register themselves on ``app`` when imported here."""

from groundstation.cli import (  # noqa: F401  (side effect: register commands)
    cmd_app,
    cmd_bench,
    cmd_demo,
    cmd_eval,
    cmd_missions,
    cmd_obstacles,
    cmd_optim,
    cmd_plan,
    cmd_reliability,
    cmd_scenario,
    cmd_vehicle,
    cmd_verify,
)
from groundstation.cli.app import app, main

__all__ = ["app", "main"]
