"""The Zenoh link of one process: keys of docs/architecture.md, payloads of ``fmon.messages``.

Keys live under ``fmon/<mission_id>/``: ``mission`` (ground base; also a queryable for late
joiners), ``fire/<uav>``, ``state/<uav>``, ``map/<uav>`` (agents), ``sense/<uav>`` and
``truth`` (world sim). Zenoh calls back on its own threads; a callback only hands
``(key, payload)`` to the asyncio loop (``call_soon_threadsafe``) or to a plain callable the
owner made thread-safe. Decoding happens on the consumer's side, where a bad payload is a
logged rejection (``Inbox``), never an exception in Zenoh's thread.

Sessions are peers: the ground base listens (others connect to it), agents connect to the
given endpoints and listen on loopback or the given endpoints; multicast scouting is off
so that a test on loopback never reaches another machine. Across relays (docs/relays.md)
an agent is a client of one relay, and a relay (``fmon relay``) is a router. A process
with credentials (``fmon.ports.credentials``) speaks only mutual TLS and applies the team's
access rules (``access_control``): a stranger cannot join, and a member may publish only
its own keys.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import logging
import math
import re
import time
from collections.abc import Callable, Sequence
from typing import Any

import msgspec
import zenoh

from fmon.core import messages
from fmon.core.admission import Gate
from fmon.core.cadence import Inbox
from fmon.mission import Mission
from fmon.ports.credentials import (
    BASE,
    WORLD,
    Credentials,
    relay_names,
    team_names,
    uav_name,
)
from fmon.ports.protocols import Clock, PeerMessage

log = logging.getLogger("fmon.mesh")

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


class MeshError(RuntimeError):
    """The mesh cannot be opened or used; one line for the user."""


def key(mission_id: str, *parts: object) -> str:
    return "/".join(["fmon", mission_id, *(str(p) for p in parts)])


def kind_of(k: str) -> str:
    """The message kind of a key: ``fmon/<mission>/<kind>[/<uav>]`` -> ``kind``."""
    parts = k.split("/", 3)
    return parts[2] if len(parts) > 2 else ""


def default_endpoint(creds: Credentials | None) -> str:
    """Where a ground base listens unless told: TLS when the process has credentials."""
    return DEFAULT_ENDPOINT.replace("tcp/", "tls/") if creds else DEFAULT_ENDPOINT


def _rule(rule_id: str, flows: list[str], messages_: list[str], keys: list[str]) -> dict:
    return {"id": rule_id, "permission": "allow", "flows": flows, "messages": messages_,
            "key_exprs": keys}  # fmt: skip


def access_control(team: int) -> dict[str, Any]:
    """Zenoh ``access_control`` for a team of ``team`` (docs/security.md, "Who may speak").

    Every process applies the same rules to what reaches it and what it sends, keyed on the
    common name of the certificate its TLS peer proved: UAV k may publish only
    ``fire/k``, ``state/k``, ``map/k``; the world only ``sense/*`` and ``truth``; the ground
    base only ``mission`` (and answers to it); every member, the monitor too, may subscribe
    and ask. Anything not allowed is denied. Keys match any mission id (``fmon/*/``): one
    team's credentials serve each of its missions. Peers talk directly (Zenoh's default
    ``peer_to_peer`` routing, no forwarding), so the name on a link is the sender's.

    A relay (``fmon relay``: a Zenoh router between agents and the ground base) forwards
    what others said, so it may put any fmon key: the sender's own rules were applied where
    it came in, at the first relay or peer it reached, which runs these same rules. A
    relay's credentials are the team's trust in its forwarding (docs/security.md).
    """
    anyk = "fmon/*"
    rules = [
        _rule("team-asks", ["ingress", "egress"],
              ["declare_subscriber", "query", "liveliness_token",
               "declare_liveliness_subscriber", "liveliness_query"], [f"{anyk}/**"]),
        _rule("to-team", ["egress"], ["put", "reply", "declare_queryable"], [f"{anyk}/**"]),
        _rule("base", ["ingress"], ["put", "reply", "declare_queryable"], [f"{anyk}/mission"]),
        _rule("world", ["ingress"], ["put"], [f"{anyk}/sense/*", f"{anyk}/truth"]),
        _rule("relay", ["ingress"], ["put", "reply", "declare_queryable"], [f"{anyk}/**"]),
    ]  # fmt: skip
    subjects = [
        {"id": "team", "cert_common_names": team_names(team) + relay_names()},
        {"id": BASE, "cert_common_names": [BASE]},
        {"id": WORLD, "cert_common_names": [WORLD]},
        {"id": "relays", "cert_common_names": relay_names()},
    ]
    policies = [
        {"rules": ["team-asks", "to-team"], "subjects": ["team"]},
        {"rules": ["base"], "subjects": [BASE]},
        {"rules": ["world"], "subjects": [WORLD]},
        {"rules": ["relay"], "subjects": ["relays"]},
    ]
    for k in range(team):
        name = uav_name(k)
        rules.append(
            _rule(
                name,
                ["ingress"],
                ["put"],
                [f"{anyk}/fire/{k}", f"{anyk}/state/{k}", f"{anyk}/map/{k}"],
            )
        )
        subjects.append({"id": name, "cert_common_names": [name]})
        policies.append({"rules": [name], "subjects": [name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}  # fmt: skip


def _zenoh_reason(err: Exception) -> str:
    """Zenoh's own words from one of its errors, without the Rust source locations."""
    text = str(err).splitlines()[0] if str(err) else type(err).__name__
    found = re.search(r'msg: "(.*?)(?: at /\S+)?"', text)
    text = found.group(1) if found else text
    return re.sub(r"\s+at /\S+\.rs:\d+\.?", "", text).strip()


def _check_schemes(endpoints: Sequence[str], creds: Credentials | None) -> None:
    for e in endpoints:
        if not re.fullmatch(r"[a-z0-9]+/[^/\s].*", e):
            raise MeshError(f"endpoint {e!r}: not PROTOCOL/ADDRESS, e.g. tls/127.0.0.1:7447")
        tls = e.startswith("tls/")
        if creds is not None and not tls:
            raise MeshError(f"endpoint {e}: with credentials the mesh runs on TLS "
                            f"(tls/HOST:PORT)")  # fmt: skip
        if creds is None and tls:
            raise MeshError(f"endpoint {e}: a TLS endpoint needs credentials (fmon keys)")


#: Zenoh session modes a process may take: ``peer`` (the flat mesh), ``client`` (an agent
#: reaching the team through one relay), ``router`` (``fmon relay``)
MODES = ("peer", "client", "router")


def config(
    connect: Sequence[str] = (), listen: Sequence[str] = (), creds: Credentials | None = None,
    mode: str = "peer",
) -> zenoh.Config:  # fmt: skip
    """A session configuration: connect to ``connect``, listen on ``listen`` (a peer or a
    router; a client listens nowhere), no multicast.

    With ``creds``: mutual TLS (each side proves a certificate of the team's authority) and
    the team's ``access_control``; without, an open mesh anyone on the network can join.
    """
    if mode not in MODES:
        raise MeshError(f"Zenoh mode {mode!r}: one of {', '.join(MODES)}")
    if mode == "client":
        if listen:
            raise MeshError("a Zenoh client listens nowhere: drop --listen, or be a peer")
        if not connect:
            raise MeshError("a Zenoh client needs a relay or peer to connect to")
    else:
        listen = list(listen) or [default_endpoint(creds).rsplit(":", 1)[0] + ":0"]
    _check_schemes([*connect, *listen], creds)
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    for key, endpoints in (("connect", list(connect)), ("listen", listen)):
        try:
            c.insert_json5(f"{key}/endpoints", json.dumps(endpoints))
        except zenoh.ZError as err:
            raise MeshError(f"{key} endpoints {', '.join(endpoints)}: "
                            f"{_zenoh_reason(err)}") from None  # fmt: skip
    if creds is not None:
        files = {"root_ca_certificate": creds.ca, "listen_private_key": creds.key,
                 "listen_certificate": creds.cert, "connect_private_key": creds.key,
                 "connect_certificate": creds.cert}  # fmt: skip
        tls: dict[str, Any] = {k: str(v.resolve()) for k, v in files.items()}
        # Peers are found at any address; who they are is proved by the certificate and
        # checked by the access rules, not by the host name.
        tls |= {"enable_mtls": True, "verify_name_on_connect": False}
        c.insert_json5("transport/link/tls", json.dumps(tls))
        c.insert_json5("access_control", json.dumps(access_control(creds.team)))
    return c


class Mesh:
    """One Zenoh session and the publishers of one process."""

    def __init__(
        self, mission_id: str, connect: Sequence[str] = (), listen: Sequence[str] = (),
        creds: Credentials | None = None, mode: str = "peer",
    ) -> None:  # fmt: skip
        self.mission_id = mission_id
        self.creds = creds
        cfg = config(connect, listen, creds, mode)
        try:
            self.session = zenoh.open(cfg)
        except zenoh.ZError as err:
            text = str(err)
            if "Address already in use" in text:
                where = ", ".join(listen) or "loopback"
                raise MeshError(f"cannot listen on {where}: address already in use") from None
            raise MeshError(f"cannot open the Zenoh session: {_zenoh_reason(err)}") from None
        except Exception as err:  # malformed endpoints are reported as other errors
            raise MeshError(f"cannot open the Zenoh session: {_zenoh_reason(err)}") from None
        self._publishers: dict[str, Any] = {}
        self._subscribers: list[Any] = []

    def close(self) -> None:
        for s in self._subscribers:
            s.undeclare()
        self._subscribers.clear()
        self._publishers.clear()
        self.session.close()

    def __enter__(self) -> Mesh:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def put(self, payload: bytes, *parts: object) -> None:
        """Publish ``payload`` on ``fmon/<mission>/<parts...>``."""
        k = key(self.mission_id, *parts)
        pub = self._publishers.get(k)
        if pub is None:
            pub = self._publishers[k] = self.session.declare_publisher(k)
        pub.put(payload)

    def subscribe(self, pattern: str, deliver: Callable[[str, bytes], None]) -> None:
        """Call ``deliver(key, payload)`` (on a Zenoh thread) for every sample on pattern."""

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                deliver(str(sample.key_expr), sample.payload.to_bytes())
            except Exception:  # never let a consumer's bug kill Zenoh's thread
                log.exception("mesh: delivery of %s failed", sample.key_expr)

        k = key(self.mission_id, pattern)
        self._subscribers.append(self.session.declare_subscriber(k, on_sample))

    def subscribe_to_loop(
        self, pattern: str, loop: asyncio.AbstractEventLoop, queue: asyncio.Queue
    ) -> None:
        """Hand every ``(key, payload)`` on ``pattern`` to ``queue`` on ``loop``."""

        def deliver(k: str, payload: bytes) -> None:
            with contextlib.suppress(RuntimeError):  # a closed loop: the process is stopping
                loop.call_soon_threadsafe(queue.put_nowait, (k, payload))

        self.subscribe(pattern, deliver)

    def serve(self, pattern: str, answer: Callable[[], bytes | None]) -> None:
        """Answer queries on ``pattern`` with ``answer()`` (nothing when it returns None)."""
        k = key(self.mission_id, pattern)

        def on_query(query: zenoh.Query) -> None:
            payload = answer()
            if payload is not None:
                query.reply(k, payload)

        self._subscribers.append(self.session.declare_queryable(k, on_query))

    def query(self, pattern: str, timeout_s: float) -> bytes | None:
        """The first answer to a query on ``pattern`` within ``timeout_s`` (blocking)."""
        for reply in self.session.get(key(self.mission_id, pattern), timeout=timeout_s):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
        return None


#: the key kind each of a UAV's own messages goes out on
KIND = {messages.FireDelta: "fire", messages.UavState: "state", messages.MapSnapshot: "map"}
MAX_PENDING = 20_000  #: samples held between two drains; beyond it the oldest are dropped


#: the message type filed under each key kind a UAV listens to, and the inbox list it joins
_FILED = {
    "fire": (messages.FireDelta, "fire"), "state": (messages.UavState, "states"),
    "map": (messages.MapSnapshot, "maps"), "sense": (messages.Sense, "sense"),
}  # fmt: skip
LOG_EVERY_S = 10.0  #: wall seconds between two log lines of refusals


def uav_of(k: str) -> int | None:
    """The UAV a key names: ``fmon/<mission>/<kind>/<uav>`` -> ``uav``; None without one
    (``truth``, ``mission``) or when it is not a number."""
    parts = k.split("/")
    if len(parts) < 4 or not parts[3].isdigit() or len(parts[3]) > 3:
        return None
    return int(parts[3])


class PeerMesh:
    """One UAV's ``Mesh`` port on Zenoh.

    Publishes the UAV's messages on its own keys (``fire/<uav>``, ``state/<uav>``,
    ``map/<uav>``); files the team's fire deltas, states and map snapshots, and this UAV's
    camera frames (``sense/<uav>``). Zenoh's threads only append ``(key, payload)`` to a
    bounded deque (the oldest dropped beyond ``max_pending``); ``drain`` decodes on the
    caller's thread and passes every message through the admission ``gate``
    (``core.admission``) on the mission ``clock``. A bad payload or a refused message is
    counted by cause and logged every ``LOG_EVERY_S``, never per message.
    """

    def __init__(
        self, mesh: Mesh, uav: int, gate: Gate, clock: Clock, max_pending: int = MAX_PENDING
    ) -> None:
        self.mesh, self.uav, self.gate, self.clock = mesh, uav, gate, clock
        self._pending: collections.deque[tuple[str, bytes]] = collections.deque(maxlen=max_pending)
        self.malformed = 0  #: payloads that did not decode
        self._logged_at = -math.inf
        for pattern in ("fire/*", "state/*", "map/*", f"sense/{uav}"):
            mesh.subscribe(pattern, lambda k, payload: self._pending.append((k, payload)))

    @property
    def rejected(self) -> int:
        """Payloads that did not decode plus messages the gate refused."""
        return self.malformed + sum(self.gate.refused.values())

    def publish(self, msg: PeerMessage) -> None:
        self.mesh.put(messages.encode(msg), KIND[type(msg)], self.uav)

    def drain(self) -> Inbox:
        box = Inbox()
        pending, now = self._pending, self.clock.now()
        for _ in range(len(pending)):
            k, payload = pending.popleft()
            kind, key_uav = kind_of(k), uav_of(k)
            filed = _FILED.get(kind)
            if filed is None or (key_uav == self.uav and kind != "sense"):
                continue  # not for a brain, or this UAV's own message back from the mesh
            try:
                msg = messages.decode(payload, filed[0])
            except messages.MessageError:
                self.malformed += 1
                continue
            if self.gate.admit(kind, key_uav, msg, now) is None:
                if kind == "sense":
                    box.sense = msg
                else:
                    getattr(box, filed[1]).append(msg)
        self._log_refusals()
        return box

    def _log_refusals(self) -> None:
        wall = time.monotonic()
        if self.rejected and wall - self._logged_at >= LOG_EVERY_S:
            self._logged_at = wall
            log.warning("uav %d: mesh %s, malformed %d", self.uav, self.gate.summary(),
                        self.malformed)  # fmt: skip


def decode_mission(payload: bytes) -> tuple[messages.MissionAnnounce, Mission]:
    """The announcement and its mission, validated (``MessageError`` otherwise)."""
    announce = messages.decode(payload, messages.MissionAnnounce)
    try:
        m = msgspec.msgpack.decode(announce.mission, type=Mission)
    except (msgspec.ValidationError, msgspec.DecodeError, ValueError) as err:
        raise messages.MessageError(f"bad mission in announcement: {err}") from None
    return announce, m


def wait_for_mission(
    mesh: Mesh, timeout_s: float, stop: Callable[[], bool] = lambda: False
) -> tuple[messages.MissionAnnounce, Mission]:
    """Ask the ground base for the mission until it answers (blocking; a late joiner gets it
    too). ``MeshError`` naming the mission after ``timeout_s`` or when ``stop()``."""
    deadline = time.monotonic() + timeout_s
    while not stop():
        left = deadline - time.monotonic()
        if left <= 0:
            break
        payload = mesh.query("mission", min(1.0, left))
        if payload is not None:
            try:
                return decode_mission(payload)
            except messages.MessageError as err:
                log.warning("mission announcement rejected: %s", err)
                time.sleep(min(0.5, max(0.0, deadline - time.monotonic())))
    raise MeshError(f"no ground base answered for mission {mesh.mission_id!r} "
                    f"within {timeout_s:g} s")  # fmt: skip
