"""`etc-cosim certs DIR`: a private CA and one certificate per role (common name = the role).

ECDSA P-256 keys; the CA is valid for 5 years, role certificates for 1 year. Every certificate
names localhost, 127.0.0.1 and its role as subject alternative names (plus any `--san` given),
so that TLS name checks pass on one machine and in containers named after their role. Private
keys are written 0600 in a 0700 folder.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from etc_cosim.protocol import MONITOR, ROLES, ROUTER

IDENTITIES = (ROUTER, *ROLES, MONITOR)   # one certificate each
CA_DAYS, ROLE_DAYS = 5 * 365, 365


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "etc-cosim"),
                      x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _write(path: Path, data: bytes, private: bool) -> None:
    path.write_bytes(data)
    os.chmod(path, 0o600 if private else 0o644)


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def make_ca(out: Path, cn: str = "etc-cosim CA",
            now: dt.datetime | None = None) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    now = now or dt.datetime.now(dt.UTC)
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (x509.CertificateBuilder().subject_name(_name(cn)).issuer_name(_name(cn))
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=CA_DAYS))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False,
                                         encipher_only=False, decipher_only=False), critical=True)
            .sign(key, hashes.SHA256()))
    _write(out / "ca.pem", cert.public_bytes(serialization.Encoding.PEM), private=False)
    _write(out / "ca.key", _key_pem(key), private=True)
    return key, cert


def make_role(out: Path, role: str, ca_key: ec.EllipticCurvePrivateKey, ca: x509.Certificate,
              sans: tuple[str, ...] = (), days: int = ROLE_DAYS,
              now: dt.datetime | None = None) -> None:
    now = now or dt.datetime.now(dt.UTC)
    key = ec.generate_private_key(ec.SECP256R1())
    names: list[x509.GeneralName] = [x509.DNSName("localhost"), x509.DNSName(role),
                                     x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
    for s in sans:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(s)))
        except ValueError:
            names.append(x509.DNSName(s))
    cert = (x509.CertificateBuilder().subject_name(_name(role)).issuer_name(ca.subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.SubjectAlternativeName(names), critical=False)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                  ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .sign(ca_key, hashes.SHA256()))
    _write(out / f"{role}.pem", cert.public_bytes(serialization.Encoding.PEM), private=False)
    _write(out / f"{role}.key", _key_pem(key), private=True)


def make_all(out: Path, sans: tuple[str, ...] = ()) -> list[Path]:
    """A CA and a certificate for every role in `out`; the files written."""
    out.mkdir(parents=True, exist_ok=True)
    os.chmod(out, 0o700)
    ca_key, ca = make_ca(out)
    for role in IDENTITIES:
        make_role(out, role, ca_key, ca, sans)
    return sorted(out.iterdir())
