"""`zswarm certs DIR --world-host HOST [--robots 1,2,3]`: the certificates of a swarm over
mutual TLS, made with the `cryptography` library (no openssl command line, no hand work).

DIR gets one folder per host, each with what that host needs and nothing more:
``ca/`` the certificate authority (``ca.pem``, its key ``ca.key``: it stays with whoever
makes certificates), ``world/`` the CA certificate and the world's pair for HOST
(``world.pem``, ``world.key``: the name robots check when they connect to
``tls/HOST:PORT``), and ``robot-<id>/`` the CA certificate and that robot's client pair
(``robot-<id>.pem``, ``robot-<id>.key``, common name ``robot<id>``). Keys are readable by
their owner only, each folder by its owner only. ``--tls`` takes a host's folder, or DIR
itself on a host that runs several parts (each finds its own folder in it).
"""
from __future__ import annotations

import datetime
import ipaddress
import os

VALID_DAYS = 365


class CertError(ValueError):
    pass


def _name(common_name: str):
    from cryptography import x509
    from cryptography.x509.oid import NameOID
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "zswarm"),
                      x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _key():
    from cryptography.hazmat.primitives.asymmetric import ec
    return ec.generate_private_key(ec.SECP256R1())


def _write(path: str, data: bytes, private: bool) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o644)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)


def _save(directory: str, stem: str, key, cert) -> None:
    from cryptography.hazmat.primitives import serialization
    _write(os.path.join(directory, f"{stem}.key"), key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption()), private=True)
    _write(os.path.join(directory, f"{stem}.pem"), cert.public_bytes(serialization.Encoding.PEM),
           private=False)


def _issue(ca_key, ca_name, key, common_name: str, *, server_host: str | None = None):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import ExtendedKeyUsageOID
    now = datetime.datetime.now(datetime.UTC)
    builder = (x509.CertificateBuilder().subject_name(_name(common_name)).issuer_name(ca_name)
               .public_key(key.public_key()).serial_number(x509.random_serial_number())
               .not_valid_before(now - datetime.timedelta(minutes=5))
               .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
               .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True))
    usages = [ExtendedKeyUsageOID.CLIENT_AUTH]
    if server_host is not None:
        usages.insert(0, ExtendedKeyUsageOID.SERVER_AUTH)
        try:
            alt = x509.IPAddress(ipaddress.ip_address(server_host))
        except ValueError:
            alt = x509.DNSName(server_host)
        builder = builder.add_extension(x509.SubjectAlternativeName([alt]), critical=False)
    builder = builder.add_extension(x509.ExtendedKeyUsage(usages), critical=False)
    return builder.sign(ca_key, hashes.SHA256())


def make_certs(directory: str, world_host: str, robot_ids) -> list[str]:
    """A CA, the world's certificate for ``world_host`` and one client certificate per robot
    in ``directory`` (created; refused if it already holds a CA). Returns the files."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    if not world_host or any(c.isspace() for c in world_host):
        raise CertError(f"--world-host: expected a host name or address, got {world_host!r}")
    os.makedirs(directory, mode=0o700, exist_ok=True)
    if os.path.exists(os.path.join(directory, "ca")) or os.path.exists(os.path.join(directory, "ca.pem")):
        raise CertError(f"{directory}: already holds a CA; use a new directory")
    ca_key = _key()
    ca_name = _name("zswarm swarm CA")
    now = datetime.datetime.now(datetime.UTC)
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name)
          .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
          .not_valid_before(now - datetime.timedelta(minutes=5))
          .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False,
                                       key_encipherment=False, data_encipherment=False,
                                       key_agreement=False, key_cert_sign=True, crl_sign=True,
                                       encipher_only=False, decipher_only=False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    from cryptography.hazmat.primitives import serialization
    ca_pem = ca.public_bytes(serialization.Encoding.PEM)
    _save(_folder(directory, "ca"), "ca", ca_key, ca)
    world_key = _key()
    world = _folder(directory, "world")
    _write(os.path.join(world, "ca.pem"), ca_pem, private=False)
    _save(world, "world", world_key, _issue(ca_key, ca_name, world_key, world_host,
                                            server_host=world_host))
    for rid in robot_ids:
        key = _key()
        mine = _folder(directory, f"robot-{int(rid)}")
        _write(os.path.join(mine, "ca.pem"), ca_pem, private=False)
        _save(mine, f"robot-{int(rid)}", key, _issue(ca_key, ca_name, key, f"robot{int(rid)}"))
    return sorted(os.listdir(directory))


def _folder(directory: str, host: str) -> str:
    path = os.path.join(directory, host)
    os.makedirs(path, mode=0o700)
    return path


def main(directory: str, world_host: str, robot_ids) -> int:
    make_certs(directory, world_host, robot_ids)
    d = directory.rstrip("/")
    print(f"certs: {d}: one folder per host (copy each host only its own)")
    print(f"  {d}/ca/        the CA's key: keep it with whoever makes certificates; no host needs it")
    print(f"  {d}/world/     to the world's host  -> zswarm world ... --listen tls/0.0.0.0:7447 "
          f"--tls {d}/world")
    for rid in robot_ids:
        print(f"  {d}/robot-{int(rid)}/  to robot {int(rid)}'s host -> zswarm agent ... --robot {int(rid)} "
              f"--connect tls/{world_host}:7447 --tls {d}/robot-{int(rid)}")
    return 0
