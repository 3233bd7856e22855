"""The certificates of a site: one authority, and for every node a key and a certificate it signed.

Keys are elliptic-curve P-256 (small, fast handshakes, accepted by zenoh's TLS layer, which reads
PKCS#8 PEM). A node's certificate carries:

- the node id as its subject common name: zenoh's access control names the remote end of every
  link by it (`cert_common_names`), on the side that accepted the link and on the side that opened it;
- its endpoint's host as a subject alternative name (an IP address or a DNS name): zenoh checks the
  listener's certificate against the host of the endpoint it connects to (`verify_name_on_connect`),
  and that check reads the alternative names, never the common name;
- both extended key usages, server and client, since every node listens and connects with one identity.

Everything is made with the `cryptography` package; nothing is shelled out.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
from collections.abc import Iterable
from dataclasses import dataclass

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

_CLOCK_SKEW = dt.timedelta(hours=1)  # valid from an hour ago: a boat's clock a little behind still accepts it


@dataclass(frozen=True, slots=True)
class Issued:
    """A private key (PKCS#8 PEM, unencrypted) and its certificate (PEM)."""

    key_pem: bytes
    cert_pem: bytes


def _new_key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _name(common_name: str, organisation: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, organisation),
                      x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def authority_days(node_days: float) -> float:
    """How long a site's authority is valid for nodes of `node_days`: it outlives them (twice, and by
    at least ten years), so that each node can be renewed many times under the same authority."""
    return max(2.0 * node_days, node_days + 3650.0)


def not_after(cert_pem: bytes) -> dt.datetime:
    """The end of a certificate's validity (UTC)."""
    return x509.load_pem_x509_certificate(cert_pem).not_valid_after_utc


def make_authority(site_name: str, days: float, now: dt.datetime | None = None) -> Issued:
    """A self-signed certificate authority that may sign node certificates only (path length 0)."""
    now = now or dt.datetime.now(dt.UTC)
    key = _new_key()
    name = _name(f"{site_name} site authority", site_name)
    cert = (x509.CertificateBuilder()
            .subject_name(name).issuer_name(name)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - _CLOCK_SKEW).not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                         crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .sign(key, hashes.SHA256()))
    return Issued(_key_pem(key), cert.public_bytes(serialization.Encoding.PEM))


def alternative_name(host: str) -> x509.GeneralName:
    """An IP address SAN for an address, a DNS SAN for anything else."""
    try:
        return x509.IPAddress(ipaddress.ip_address(host.strip("[]")))
    except ValueError:
        return x509.DNSName(host)


def issue(authority: Issued, node_id: str, hosts: Iterable[str], site_name: str, days: float,
          now: dt.datetime | None = None) -> Issued:
    """A key and a certificate for `node_id` (the common name), valid for `hosts`, signed by `authority`."""
    now = now or dt.datetime.now(dt.UTC)
    ca_key = serialization.load_pem_private_key(authority.key_pem, password=None)
    assert isinstance(ca_key, ec.EllipticCurvePrivateKey)
    ca_cert = x509.load_pem_x509_certificate(authority.cert_pem)
    key = _new_key()
    names: list[x509.GeneralName] = []
    for host in hosts:
        general = alternative_name(host)
        if general not in names:
            names.append(general)
    builder = (x509.CertificateBuilder()
               .subject_name(_name(node_id, site_name)).issuer_name(ca_cert.subject)
               .public_key(key.public_key())
               .serial_number(x509.random_serial_number())
               .not_valid_before(now - _CLOCK_SKEW).not_valid_after(now + dt.timedelta(days=days))
               .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
               .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                            data_encipherment=False, key_agreement=True, key_cert_sign=False,
                                            crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
               .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                     ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
               .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
               .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
                              critical=False))
    if names:
        builder = builder.add_extension(x509.SubjectAlternativeName(names), critical=False)
    cert = builder.sign(ca_key, hashes.SHA256())
    return Issued(_key_pem(key), cert.public_bytes(serialization.Encoding.PEM))
