"""How the app's screens turn a failure into one error line (never a crash).

The pipeline raises :class:`~groundstation.pipeline.PipelineError` (bad input) and
:class:`~groundstation.pipeline.Refused` (the gate's verdict); the link raises
:class:`~groundstation.link.errors.LinkError`. A screen only translates them, with the
same words as the CLI (the verdict's refusal line). Shared by the scenario and fleet
screens, which each had their own copy.
"""

from __future__ import annotations

import functools
from collections.abc import Awaitable, Callable
from typing import Any, TypeVar

from groundstation.pipeline import PipelineError, Refused

F = TypeVar("F", bound=Callable[..., Any])


def failure_text(what: str, e: BaseException) -> str:
    """The one line a screen shows for ``e`` raised while doing ``what``."""
    from groundstation.link.errors import LinkError

    if isinstance(e, Refused):
        return e.verdict.refusal()
    if isinstance(e, PipelineError):
        return str(e)
    if isinstance(e, LinkError):
        return f"{what}: {e}"
    return f"{what} failed: {type(e).__name__}: {e}"


def guarded(fn: F) -> F:
    """Any exception of a screen's handler becomes its error notification."""

    @functools.wraps(fn)
    def wrapper(self: Any, *args: Any, **kw: Any) -> Any:
        try:
            return fn(self, *args, **kw)
        except (PipelineError, Refused) as e:
            self.error(failure_text("", e))
        except Exception as e:
            self.error(f"{fn.__name__.removeprefix('action_')}: {type(e).__name__}: {e}")
        return None

    return wrapper  # type: ignore[return-value]


def run_job(screen: Any, what: str, coro: Awaitable[str | None], *, group: str,
            after: Callable[[], None]) -> None:
    """Run ``coro`` as a worker of ``screen``: its message (if any) as a notice, any
    exception as the screen's error line (anything from the link must not crash the
    app), then ``after()`` (the screen redraws its vehicle state)."""

    async def job() -> None:
        try:
            msg = await coro
        except Exception as e:
            screen.error(failure_text(what, e))
        else:
            if msg:
                screen.app.notify(msg)
        after()

    screen.run_worker(job(), group=group, exit_on_error=False)
