"""MAVLink 2 message signing as PX4 does it, on a pymavlink ``MAVLink`` (docs/security.md).

A signing link signs everything it sends with the shared 32-byte secret and takes only
messages signed with it, each newer than the last from the same link and sender
(pymavlink's timestamp check: a recorded packet cannot be replayed) -- except an unsigned
RADIO_STATUS, which PX4 allows because radios cannot sign.
"""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import common as mavlink

EPOCH_UNIX_S = 1420070400  #: MAVLink signing timestamps count from 2015-01-01 UTC
#: messages taken unsigned on a signing link
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})


def signing_timestamp(unix_s: float) -> int:
    """A MAVLink 2 signing timestamp (10 microsecond units since 2015-01-01 UTC)."""
    return int((unix_s - EPOCH_UNIX_S) * 1e5)


def enable(mav: mavlink.MAVLink, key: bytes, link_id: int = 0) -> None:
    """Sign what ``mav`` packs and refuse what it parses unsigned (``ValueError`` for a
    key that is not 32 bytes)."""
    if len(key) != 32:
        raise ValueError("a MAVLink signing key is 32 bytes")
    sign = mav.signing
    sign.secret_key, sign.sign_outgoing, sign.link_id = key, True, link_id
    sign.timestamp = signing_timestamp(time.time())
    sign.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_ALLOWED
