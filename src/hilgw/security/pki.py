"""A small PKI for one test hall: a CA and a certificate per role and name.

Zenoh's mutual TLS proves who is at the other end of a link by a certificate the hall's
CA signed, and its access control grants by the certificate's common name, so the names
*are* the roles (:mod:`hilgw.security.roles`): ``router``, ``bench-<id>``,
``controller-<id>``, ``observer``. The files are what Zenoh and ``ssl`` read:
``DIR/ca.pem``, ``DIR/<name>.pem`` and ``DIR/<name>-key.pem`` (PKCS#8, mode 0600).

Running it again adds what is missing (a new bench) with the same CA and leaves every
existing certificate alone, so a hall grows without re-issuing; ``force`` re-issues the
leaves (not the CA: that would lock every other machine out). ``ca-key.pem`` is what a
hall's security rests on: keep it off the benches once the certificates are made.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hilgw.errors import ConfigError
from hilgw.security.roles import ROUTER, Identity, bench_identity, controller_identity, observer

if TYPE_CHECKING:
    from cryptography import x509
    from cryptography.hazmat.primitives.asymmetric import ec

CA_FILE = "ca.pem"
CA_KEY_FILE = "ca-key.pem"
#: what a bench and the router are reached by unless ``--san`` says otherwise
DEFAULT_SANS = ("localhost", "127.0.0.1")
#: leaf lifetime: some two years, a bench's recalibration interval, not a web site's 90 days
DEFAULT_DAYS = 825
CA_DAYS = 3650
#: clock skew between hall machines a fresh certificate must survive
BACKDATE = datetime.timedelta(minutes=10)


@dataclass(frozen=True, slots=True)
class Issued:
    """One certificate of the hall and whether this run made it (False: it was there)."""

    identity: Identity
    certificate: Path
    key: Path
    new: bool


def certificate_path(directory: Path, name: str) -> Path:
    return directory / f"{name}.pem"


def key_path(directory: Path, name: str) -> Path:
    return directory / f"{name}-key.pem"


def init_hall(
    directory: Path,
    bench_ids: Sequence[str],
    sans: Sequence[str] = DEFAULT_SANS,
    days: int = DEFAULT_DAYS,
    force: bool = False,
) -> list[Issued]:
    """Make (or complete) the hall's PKI in ``directory``; every certificate it holds."""
    if days < 1:
        raise ConfigError(
            f"{days} days: a certificate must be valid at least a day", field="--days"
        )
    alt_names = _alt_names(sans)
    directory.mkdir(parents=True, exist_ok=True)
    ca_cert, ca_key = _load_or_make_ca(directory)
    identities = [ROUTER, observer()]
    for bench in dict.fromkeys(bench_ids):
        identities += [bench_identity(bench), controller_identity(bench)]
    issued: list[Issued] = []
    for identity in identities:
        cert_file = certificate_path(directory, identity.name)
        key_file = key_path(directory, identity.name)
        new = force or not (cert_file.exists() and key_file.exists())
        if new:
            names = alt_names if identity.serves else []
            cert, key = _leaf(ca_cert, ca_key, identity.name, names, days)
            _write_key(key_file, key)
            cert_file.write_bytes(_pem(cert))
        issued.append(Issued(identity, cert_file, key_file, new))
    return issued


def _alt_names(sans: Sequence[str]) -> list[x509.GeneralName]:
    from cryptography import x509

    names: list[x509.GeneralName] = []
    for text in sans:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(text)))
        except ValueError:
            if not text or any(c.isspace() or c in "/:*" for c in text):
                raise ConfigError(
                    f"'{text}' is neither an address nor a host name", field="--san"
                ) from None
            names.append(x509.DNSName(text))
    if not names:
        raise ConfigError("at least one name to reach the router and benches by", field="--san")
    return names


def _load_or_make_ca(directory: Path) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec

    cert_file, key_file = directory / CA_FILE, directory / CA_KEY_FILE
    if cert_file.exists() or key_file.exists():
        try:
            cert = x509.load_pem_x509_certificate(cert_file.read_bytes())
            key = serialization.load_pem_private_key(key_file.read_bytes(), password=None)
        except (OSError, ValueError) as exc:
            raise ConfigError(
                f"the hall's CA cannot be read ({exc}); it is needed to add certificates",
                source=str(directory),
            ) from exc
        if not isinstance(key, ec.EllipticCurvePrivateKey):
            raise ConfigError("ca-key.pem is not an EC key made by hilgw", source=str(key_file))
        return cert, key
    key = ec.generate_private_key(ec.SECP256R1())
    name = _name(f"hilgw hall CA {directory.resolve().name}")
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - BACKDATE)
        .not_valid_after(now + datetime.timedelta(days=CA_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=True,
                crl_sign=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    _write_key(key_file, key)
    cert_file.write_bytes(_pem(cert))
    return cert, key


def _leaf(
    ca_cert: x509.Certificate,
    ca_key: ec.EllipticCurvePrivateKey,
    common_name: str,
    alt_names: list[x509.GeneralName],
    days: int,
) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID

    key = ec.generate_private_key(ec.SECP256R1())
    now = datetime.datetime.now(datetime.timezone.utc)
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(common_name))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - BACKDATE)
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        # every node of a Zenoh hall both accepts and opens links (a router connects to
        # other routers, a bench listens for direct peers): server and client auth both
        .add_extension(
            x509.ExtendedKeyUsage(
                [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False
        )
    )
    if alt_names:
        builder = builder.add_extension(x509.SubjectAlternativeName(alt_names), critical=False)
    return builder.sign(ca_key, hashes.SHA256()), key


def _name(common_name: str) -> x509.Name:
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _pem(cert: x509.Certificate) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return cert.public_bytes(serialization.Encoding.PEM)


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    """A private key readable by its owner only, never for a moment by anyone else."""
    from cryptography.hazmat.primitives import serialization

    data = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as out:
        out.write(data)


def common_name(path: Path) -> str:
    """The common name of the certificate in ``path`` (what Zenoh's access control sees)."""
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    try:
        cert = x509.load_pem_x509_certificate(path.read_bytes())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"not a PEM certificate: {exc}", source=str(path)) from exc
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    if not names:
        raise ConfigError("the certificate has no common name", source=str(path))
    return str(names[0].value)
