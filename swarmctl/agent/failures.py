"""Why agents ended: the leaf exceptions of (nested) task groups in one line each
(`swarmctl run`, `swarmctl agent`, `swarmctl fleet`)."""
from __future__ import annotations

import asyncio


class AgentFailed(RuntimeError):
    """One agent ended on an error (the message names the vehicle and the cause)."""


def leaf_exceptions(exc: BaseException) -> list[BaseException]:
    """The exceptions inside (nested) exception groups, cancellations left out."""
    if isinstance(exc, BaseExceptionGroup):
        return [e for sub in exc.exceptions for e in leaf_exceptions(sub)]
    return [] if isinstance(exc, asyncio.CancelledError) else [exc]


def describe_error(exc: BaseException) -> str:
    """One line: each leaf exception's text (an agent's own failure as it says it)."""
    leaves = leaf_exceptions(exc) or [exc]
    return "; ".join(str(e) if isinstance(e, AgentFailed) else f"{type(e).__name__}: {e}"
                     for e in leaves)
