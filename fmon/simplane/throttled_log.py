"""Warnings that may repeat many times a second (hostile traffic, a full socket) logged at
most once a second per kind, with a count of the ones held back."""

from __future__ import annotations

import logging
import math
import time

log = logging.getLogger("fmon.simplane")


class ThrottledLog:
    """Log a recurring warning at most once per second per kind, counting the rest."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self._last: dict[str, float] = {}
        self._skipped: dict[str, int] = {}

    def warning(self, kind: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last.get(kind, -math.inf) < 1.0:
            self._skipped[kind] = self._skipped.get(kind, 0) + 1
            return
        more = self._skipped.pop(kind, 0)
        self._last[kind] = now
        log.warning("%s %s%s", self.prefix, text, f" (+{more} more)" if more else "")
