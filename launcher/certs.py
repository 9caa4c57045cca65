"""`cbrsoccer certs DIR`: a CA and one certificate per service, for a secured multi-host match.

    cbrsoccer certs certs --roster attack-1,attack-2,defend-1,defend-2 --match compose \\
        [--host zenoh --host router.example] [--days 365] [--owner 1000:1000]

Makes, in a new private directory `DIR` (mode 0700):

- `ca.pem` (the CA every end checks the other by) and `ca.key` (keep it offline: it signs);
- `<name>.pem` and `<name>.key` for every service of the roster — `sim`, `referee`, each
  robot, `launcher` (the read-only watcher) — each certificate's common name the service's
  name, which the router's access-control list knows it by; and `router.pem`/`router.key`,
  valid for the names the services dial (`--host`; localhost, 127.0.0.1, zenoh and router
  always);
- `acl.json`, the match's access-control list with certificate names as subjects
  (`bus.acl`; `cbrsoccer router --acl`), and `zenohd.json5`, the same for an eclipse/zenoh
  router (`zenohd -c`), which reads the files from `--secrets-dir` (default /run/secrets,
  where compose mounts them).

Keys are ECDSA P-256 (PKCS#8), mode 0600; `--owner` gives the files to the user a container
runs as (the image's `player` is 1000), which needs root. Exit 0, or 2 with one line for a bad
flag or a `DIR` that already exists and is not empty.
"""

from __future__ import annotations

import argparse
import datetime
import ipaddress
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Final

from bus.acl import DEFAULT_ROBOTS, ROUTER, Roster, RosterError, access_control
from bus.credentials import ClientSecurity, TlsFiles
from bus.qos import WAIT_BEFORE_CLOSE_US, WAIT_BEFORE_DROP_US

if TYPE_CHECKING:
    from cryptography import x509
    from cryptography.hazmat.primitives.asymmetric import ec

ALWAYS_HOSTS: Final = ("localhost", "127.0.0.1", "zenoh", "router")
ROUTER_PORT: Final = 7447


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", metavar="DIR", help="a new (or empty) directory for the files")
    parser.add_argument(
        "--roster",
        default=",".join(DEFAULT_ROBOTS),
        metavar="ROBOTS",
        help=f"the match's robots, comma-separated (default {','.join(DEFAULT_ROBOTS)})",
    )
    parser.add_argument("--match", default="local", metavar="NAME", help="default local")
    parser.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="NAME",
        help=f"a name or address the router is dialled by (also {', '.join(ALWAYS_HOSTS)})",
    )
    parser.add_argument("--days", type=_days, default=365, help="validity (default 365)")
    parser.add_argument(
        "--secrets-dir",
        default="/run/secrets",
        metavar="PATH",
        help="where zenohd.json5 finds the files (default /run/secrets)",
    )
    parser.add_argument(
        "--owner", type=_owner, metavar="UID[:GID]", help="chown the files (needs root)"
    )


def _days(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 3650:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of days from 1 to 3650, got {text!r}"
        )
    return int(text)


def _owner(text: str) -> tuple[int, int]:
    uid, _, gid = text.partition(":")
    if not uid.isdigit() or not (gid.isdigit() or gid == ""):
        raise argparse.ArgumentTypeError(f"expected UID or UID:GID, got {text!r}")
    return int(uid), int(gid or uid)


class CertsError(Exception):
    """Files that cannot be made where asked."""


def run(args: argparse.Namespace) -> int:
    try:
        roster = Roster.parse(args.match, args.roster)
        made = make_certificates(
            Path(args.dir),
            roster,
            hosts=(*ALWAYS_HOSTS, *args.host),
            days=args.days,
            secrets_dir=args.secrets_dir,
            owner=args.owner,
        )
    except (RosterError, CertsError, ValueError) as error:
        print(f"cbrsoccer certs: {error}", file=sys.stderr)
        return 2
    print(f"certs: {len(made)} files in {args.dir} for match {roster.match}: {', '.join(made)}")
    return 0


def make_certificates(
    folder: Path,
    roster: Roster,
    *,
    hosts: Sequence[str] = ALWAYS_HOSTS,
    days: int = 365,
    secrets_dir: str = "/run/secrets",
    owner: tuple[int, int] | None = None,
    now: datetime.datetime | None = None,
) -> list[str]:
    """Write the CA, every service's certificate and key, and the ACLs; the file names."""
    from cryptography.hazmat.primitives.asymmetric import ec

    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise CertsError(f"{folder} exists and is not an empty directory")
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    start = (now or datetime.datetime.now(datetime.UTC)) - datetime.timedelta(minutes=5)
    end = start + datetime.timedelta(days=days)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = _ca_certificate(ca_key, f"cbrsoccer CA ({roster.match})", start, end)
    files = [
        _write(folder / "ca.pem", _pem(ca), 0o644),
        _write(folder / "ca.key", _key_pem(ca_key)),
    ]
    for name in (*roster.identities, ROUTER):
        key = ec.generate_private_key(ec.SECP256R1())
        names = hosts if name == ROUTER else ()
        cert = _leaf_certificate(key, name, ca_key, ca, start, end, names)
        files += [_write(folder / f"{name}.pem", _pem(cert), 0o644),
                  _write(folder / f"{name}.key", _key_pem(key))]  # fmt: skip
    acl = access_control(roster, "cert_common_names")
    files.append(_write(folder / "acl.json", json.dumps(acl, indent=1) + "\n"))
    files.append(
        _write(folder / "zenohd.json5", json.dumps(zenohd_config(acl, secrets_dir), indent=1))
    )
    if owner is not None:
        for path in files:
            os.chown(path, *owner)
    return [path.name for path in files]


# bus.qos.ROUTER_SETTINGS, as zenohd's `transport/link/tx/queue/congestion_control`.
ROUTER_WAITS: Final = {
    "block": {"wait_before_close": WAIT_BEFORE_CLOSE_US},
    "drop": {"wait_before_drop": WAIT_BEFORE_DROP_US},
}


def zenohd_config(acl: dict[str, object], secrets_dir: str) -> dict[str, object]:
    """An eclipse/zenoh router's whole configuration: TLS with mTLS, the ACL, no scouting."""
    where = secrets_dir.rstrip("/")
    return {
        "mode": "router",
        "listen": {"endpoints": [f"tls/0.0.0.0:{ROUTER_PORT}"]},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {
            "link": {
                "tls": {
                    "root_ca_certificate": f"{where}/ca",
                    "listen_certificate": f"{where}/router_cert",
                    "listen_private_key": f"{where}/router_key",
                    "enable_mtls": True,
                },
                # How long a stopped subscriber may stall the healthy sessions (bus.qos).
                "tx": {"queue": {"congestion_control": ROUTER_WAITS}},
            }
        },
        "access_control": acl,
    }


def _ca_certificate(
    key: ec.EllipticCurvePrivateKey,
    name: str,
    start: datetime.datetime,
    end: datetime.datetime,
) -> x509.Certificate:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import NameOID

    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    return (
        _builder(subject, subject, key.public_key(), start, end)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(_usage(signs=True), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )


def _leaf_certificate(
    key: ec.EllipticCurvePrivateKey,
    name: str,
    ca_key: ec.EllipticCurvePrivateKey,
    ca: x509.Certificate,
    start: datetime.datetime,
    end: datetime.datetime,
    hosts: Sequence[str],
) -> x509.Certificate:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    usages = [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
    builder = (
        _builder(subject, ca.subject, key.public_key(), start, end)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_usage(signs=False), critical=True)
        .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False
        )
    )
    if hosts:
        builder = builder.add_extension(
            x509.SubjectAlternativeName([_general_name(host) for host in hosts]), critical=False
        )
    return builder.sign(ca_key, hashes.SHA256())


def _builder(
    subject: x509.Name,
    issuer: x509.Name,
    public_key: ec.EllipticCurvePublicKey,
    start: datetime.datetime,
    end: datetime.datetime,
) -> x509.CertificateBuilder:
    from cryptography import x509

    return (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(issuer)
        .public_key(public_key)
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
    )


def _usage(*, signs: bool) -> x509.KeyUsage:
    from cryptography import x509

    return x509.KeyUsage(
        digital_signature=True, content_commitment=False, key_encipherment=False,
        data_encipherment=False, key_agreement=False, key_cert_sign=signs, crl_sign=signs,
        encipher_only=False, decipher_only=False,
    )  # fmt: skip


def _general_name(host: str) -> x509.GeneralName:
    from cryptography import x509

    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def _pem(cert: x509.Certificate) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return cert.public_bytes(serialization.Encoding.PEM)


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )


def _write(path: Path, data: bytes | str, mode: int = 0o600) -> Path:
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    with os.fdopen(descriptor, "wb") as out:
        out.write(data.encode() if isinstance(data, str) else data)
    return path


def router_flags(folder: Path) -> tuple[str, ...]:
    """`cbrsoccer router`'s flags for the files `make_certificates` wrote in `folder`."""
    return (
        "--acl", str(folder / "acl.json"), "--tls-ca", str(folder / "ca.pem"),
        "--tls-cert", str(folder / "router.pem"), "--tls-key", str(folder / "router.key"),
    )  # fmt: skip


def client_tls(folder: Path, name: str, ca: Path | None = None) -> ClientSecurity:
    """Service `name`'s TLS from `folder` (checking the router against `ca`, default ours)."""
    ca_file = ca or folder / "ca.pem"
    files = TlsFiles.checked(str(ca_file), str(folder / f"{name}.pem"), str(folder / f"{name}.key"))
    return ClientSecurity(tls=files)
