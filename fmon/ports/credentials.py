"""Who may speak on the mesh: a team's certificate authority and one certificate per member.

``make_team`` writes a team's credentials (``fmon keys``): a certificate authority and, per
member, a bundle directory that is all that member's process needs::

    <out>/ca.pem  ca.key          the team's authority (keep ca.key off the aircraft)
    <out>/<name>/cert.pem key.pem ca.pem roster.json
    <out>/mavlink.key             the MAVLink 2 signing secret of the team's autopilot links

Names are the roles the mesh's access rules key on (docs/security.md): ``base`` (the ground
base, publishes only the mission), ``world`` (the world sim: camera frames and truth),
``uav-<k>`` (UAV k: its own fire deltas, states and map snapshots) and ``monitor`` (reads
only). The certificate's common name is the name; the roster holds the team size, which
the access rules need before the mission arrives. Keys are ECDSA P-256, which both the
``cryptography`` library and Zenoh's TLS (rustls) take.

``load`` checks a bundle before a process opens the mesh: files readable, the certificate
issued by the bundle's authority to the name of its directory, in its validity period, and
matching its key. Anything else is one ``CredentialError`` line.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

BASE, WORLD, MONITOR = "base", "world", "monitor"
MAX_TEAM = 256
#: relays (Zenoh routers between the agents and the ground base, ``fmon relay``) a team's
#: access rules know by name; ``make_team`` issues the first ``relays`` of them
MAX_RELAYS = 16
CA_NAME = "fmon team authority"


def uav_name(k: int) -> str:
    return f"uav-{k}"


def relay_name(k: int) -> str:
    return f"relay-{k}"


def relay_names() -> list[str]:
    """Every relay's name the access rules admit (``MAX_RELAYS``)."""
    return [relay_name(k) for k in range(MAX_RELAYS)]


def team_names(team: int, relays: int = 0) -> list[str]:
    """Every identity of a team of ``team`` UAVs and ``relays`` relays, in the order
    ``make_team`` writes them."""
    return [BASE, WORLD, MONITOR, *(uav_name(k) for k in range(team)),
            *(relay_name(k) for k in range(relays))]  # fmt: skip


class CredentialError(ValueError):
    """Credentials that cannot be made or used; one line for the user."""


@dataclass(frozen=True, slots=True)
class Credentials:
    """One member's bundle: who it is, its team's size, and the files TLS reads."""

    name: str
    team: int
    directory: Path

    @property
    def ca(self) -> Path:
        return self.directory / "ca.pem"

    @property
    def cert(self) -> Path:
        return self.directory / "cert.pem"

    @property
    def key(self) -> Path:
        return self.directory / "key.pem"

    def is_uav(self, k: int) -> bool:
        return self.name == uav_name(k)


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _write(path: Path, data: bytes, secret: bool = False) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if secret else 0o644)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _pem_key(key: Key) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )  # fmt: skip


Key = ec.EllipticCurvePrivateKey


def _authority(now: dt.datetime, days: float) -> tuple[Key, x509.Certificate]:
    key = ec.generate_private_key(ec.SECP256R1())
    usage = x509.KeyUsage(
        digital_signature=True, key_cert_sign=True, crl_sign=True, content_commitment=False,
        key_encipherment=False, data_encipherment=False, key_agreement=False,
        encipher_only=False, decipher_only=False,
    )  # fmt: skip
    cert = (
        x509.CertificateBuilder().subject_name(_name(CA_NAME)).issuer_name(_name(CA_NAME))
        .public_key(key.public_key()).serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(usage, critical=True)
        .sign(key, hashes.SHA256())
    )  # fmt: skip
    return key, cert


def _member(
    name: str, ca_key: Key, ca: x509.Certificate, now: dt.datetime, days: float,
    hosts: tuple[str, ...],
) -> tuple[Key, x509.Certificate]:  # fmt: skip
    """A member's key and certificate: serves and connects (mesh peers do both)."""
    key = ec.generate_private_key(ec.SECP256R1())
    alt: list[x509.GeneralName] = []
    for h in hosts:
        try:
            alt.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            alt.append(x509.DNSName(h))
    cert = (
        x509.CertificateBuilder().subject_name(_name(name)).issuer_name(ca.subject)
        .public_key(key.public_key()).serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.SubjectAlternativeName(alt), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage(
            [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
        .sign(ca_key, hashes.SHA256())
    )  # fmt: skip
    return key, cert


def make_team(
    out: Path, team: int, days: float = 30.0, hosts: tuple[str, ...] = ("localhost", "127.0.0.1"),
    relays: int = 0,
) -> list[Credentials]:  # fmt: skip
    """Write a new authority and one bundle per member of a team of ``team`` UAVs (and
    ``relays`` relays) into ``out`` (created; existing credentials there are refused, never
    overwritten)."""
    if not 1 <= team <= MAX_TEAM:
        raise CredentialError(f"a team has 1..{MAX_TEAM} UAVs, not {team}")
    if not 0 <= relays <= MAX_RELAYS:
        raise CredentialError(f"a team has 0..{MAX_RELAYS} relays, not {relays}")
    if not days > 0:
        raise CredentialError(f"credentials must be valid for some time, not {days} days")
    if (out / "ca.pem").exists():
        raise CredentialError(f"{out} already holds a team's credentials; use a new directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        now = dt.datetime.now(dt.UTC)
        ca_key, ca = _authority(now, days)
        ca_pem = ca.public_bytes(serialization.Encoding.PEM)
        _write(out / "ca.pem", ca_pem)
        _write(out / "ca.key", _pem_key(ca_key), secret=True)
        _write(out / "mavlink.key", (secrets.token_hex(32) + "\n").encode(), secret=True)
        made = []
        for name in team_names(team, relays):
            key, cert = _member(name, ca_key, ca, now, days, hosts)
            d = out / name
            d.mkdir(mode=0o700, exist_ok=True)
            _write(d / "ca.pem", ca_pem)
            _write(d / "cert.pem", cert.public_bytes(serialization.Encoding.PEM))
            _write(d / "key.pem", _pem_key(key), secret=True)
            _write(d / "roster.json", json.dumps({"name": name, "team": team}).encode())
            made.append(Credentials(name, team, d))
    except OSError as err:
        raise CredentialError(f"cannot write credentials to {out}: {err}") from None
    return made


def read_mavlink_key(path: Path) -> bytes:
    """A MAVLink 2 signing secret: 32 bytes written as 64 hex digits (``make_team``)."""
    text = _read(path).decode(errors="replace").strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 32:
        raise CredentialError(f"{path}: a MAVLink signing key is 64 hex digits")
    return key


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as err:
        raise CredentialError(f"credentials {path.parent}: cannot read {path.name}: "
                              f"{err.strerror or err}") from None  # fmt: skip


def load(directory: Path, now: dt.datetime | None = None) -> Credentials:
    """A member's bundle, checked (``CredentialError`` with one line otherwise)."""
    where = f"credentials {directory}"
    if not directory.is_dir():
        raise CredentialError(f"{where}: no such folder (make one with `fmon keys`)")
    raw = _read(directory / "roster.json")
    try:
        roster = json.loads(raw)
        name, team = str(roster["name"]), int(roster["team"])
    except (ValueError, KeyError, TypeError):
        raise CredentialError(f"{where}: roster.json is not a roster") from None
    if not 1 <= team <= MAX_TEAM or name not in team_names(team, MAX_RELAYS):
        raise CredentialError(f"{where}: {name!r} is not a member of a team of {team}")
    creds = Credentials(name, team, directory)
    pems = [_read(p) for p in (creds.ca, creds.cert, creds.key)]
    try:
        ca = x509.load_pem_x509_certificate(pems[0])
        cert = x509.load_pem_x509_certificate(pems[1])
        key = serialization.load_pem_private_key(pems[2], password=None)
    except (ValueError, TypeError):
        raise CredentialError(f"{where}: ca.pem, cert.pem or key.pem is not PEM") from None
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        raise CredentialError(f"{where}: cert.pem was not issued by ca.pem") from None
    common = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    if not common or common[0].value != name:
        raise CredentialError(f"{where}: cert.pem is not {name!r}'s certificate")
    when = now or dt.datetime.now(dt.UTC)
    if not cert.not_valid_before_utc <= when <= cert.not_valid_after_utc:
        raise CredentialError(f"{where}: certificate valid {cert.not_valid_before_utc:%Y-%m-%d} "
                              f"to {cert.not_valid_after_utc:%Y-%m-%d}, not now")  # fmt: skip
    pub = serialization.PublicFormat.SubjectPublicKeyInfo
    if key.public_key().public_bytes(serialization.Encoding.PEM, pub) != cert.public_key(
    ).public_bytes(serialization.Encoding.PEM, pub):  # fmt: skip
        raise CredentialError(f"{where}: key.pem does not match cert.pem")
    return creds
