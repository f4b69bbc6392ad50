"""In-flight replans on the ``wall_time`` timeline: :class:`ReplanLogger` (issue 21).

Each :class:`~groundstation.replan.monitor.ReplanRecord` goes under the link's root::

    link/replan/old_route      LineStrips3D: the remaining route the replan replaced (grey)
    link/replan/new_route      LineStrips3D: the route uploaded (green), cleared on a hold
    link/replan/conflict       Points3D: where the old route met what became known
    link/replan/known/zones    Points3D: centres of the zones known then, radius as size
    link/replan/known/traffic  Points3D + Arrows3D: tracks known then and their velocity
    link/replan/latency_wall_s Scalars: report to acceptance, wall seconds
    link/replan/events         TextLog: the record's line (cause, how, timings)

logged at the wall time the replan was accepted (or given up).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr

from groundstation.rerun_log import entities as E

_OLD = [150, 150, 150]
_NEW = [40, 200, 80]
_ZONE = [220, 40, 40]
_TRAFFIC = [230, 80, 40]


class ReplanLogger:
    """``on_record`` hook of :func:`groundstation.replan.monitor.fly_replanning`."""

    def __init__(self, stream: rr.RecordingStream, *, root: str = "") -> None:
        self.stream = stream
        self.root = root
        self.count = 0

    def _e(self, child: str) -> str:
        return E.link(f"replan/{child}", self.root)

    def __call__(self, record: Any) -> None:
        s = self.stream
        self.count += 1
        t = record.accepted_wall_s if np.isfinite(record.accepted_wall_s) else record.detect_wall_s
        # the records carry time.monotonic(); the timeline is wall-clock time
        s.set_time(E.WALL_TIME, timestamp=_to_epoch(t))
        s.log(self._e("old_route"), rr.LineStrips3D([np.asarray(record.old_route, dtype=np.float32)],
                                                    colors=[_OLD]))
        if record.new_route is not None and record.route_accepted:
            s.log(self._e("new_route"), rr.LineStrips3D([np.asarray(record.new_route, dtype=np.float32)],
                                                        colors=[_NEW], labels=[record.how], show_labels=True))
            if record.outcome != "shortened":  # a shorter route answers no report: no latency
                s.log(self._e("latency_wall_s"), rr.Scalars(float(record.latency_wall_s)))
        else:
            s.log(self._e("new_route"), rr.Clear(recursive=False))
        if record.conflict_point is not None:
            s.log(self._e("conflict"), rr.Points3D([record.conflict_point], colors=[[255, 0, 0]], radii=[2.0],
                                                   labels=[record.cause], show_labels=True))
        zones = list(record.known_zones)
        if zones:
            s.log(self._e("known/zones"), rr.Points3D(
                [(*z.zone.center[:2], z.zone.center[2] if z.zone.kind == "radar" else z.zone.height / 2)
                 for z in zones], radii=[z.zone.radius for z in zones], colors=[_ZONE],
                labels=[f"zone {z.ident}" for z in zones]))
        tracks = list(record.known_tracks)
        if tracks:
            pos = np.array([tr.pos for tr in tracks], dtype=np.float32)
            s.log(self._e("known/traffic"), rr.Points3D(pos, colors=[_TRAFFIC], labels=[tr.callsign for tr in tracks]))
            # the arrow: where the track's line says it will be in 5 s
            s.log(self._e("known/traffic/velocity"), rr.Arrows3D(
                origins=pos, vectors=np.array([tr.vel for tr in tracks], dtype=np.float32) * 5.0, colors=[_TRAFFIC]))
        s.log(self._e("events"), rr.TextLog(record.line()))


def _to_epoch(mono_s: float) -> float:
    import time

    return time.time() - (time.monotonic() - mono_s)
