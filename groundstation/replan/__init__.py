"""In-flight replanning (issue 21): monitor what the vehicle reports, predict conflicts of
the remaining route, replan, gate, upload, continue; hold when no safe route is found.

* :mod:`.knowledge`: tracks (ADS-B) and pop-up zones (STATUSTEXT feed) from received
  messages only, and the vehicle's clock.
* :mod:`.predict`: the remaining route, timed, against what is known (pure).
* :mod:`.replanner`: a new route from a lead point to the goal, warm-started from the
  remaining route, as a gated mission (pure apart from the planner's time).
* :mod:`.monitor`: the asyncio loop over a connected vehicle (upload, set current, hold)
  and the replan log.
"""
