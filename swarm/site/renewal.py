"""A site over its life: certificates renewed, identities revoked, expiry seen coming.

- `renew(folder, node_id, days)`: a new key and certificate for one identity, signed by the site's
  authority (its key must be in the folder: renew where the site was made), written into that
  node's files and its zenoh config; nobody else's config changes (they trust the authority).
- `revoke(folder, node_id)`: the identity's rules, subject and policy are taken out of the access
  control of every config of the site, so that its certificate, still signed by the authority,
  opens a link on which nothing is allowed (deny by default); `site.json` lists it as revoked and
  it can no longer be renewed. Every node needs its new config.
- `expiring(config, now, within_days)`: the certificates of the site a config belongs to (its own
  and the authority's, and every node's where the config lies in a site's folder) that expire
  within `within_days`, each as one sentence for `swarm status`.

Every file is written to a temporary file beside it and renamed into place: a failure leaves the
old file whole.
"""

from __future__ import annotations

import base64
import datetime as dt
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from swarm.site.layout import load, split_endpoint
from vessel.errors import InputError

WARN_DAYS = 30  # `swarm status` warns of a certificate that expires within this many days


def _replace(path: Path, data: bytes, mode: int) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(data)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_config(path: Path) -> tuple[str, dict[str, Any]]:
    """A site's zenoh config: its comment lines and its JSON body."""
    text = path.read_text(encoding="utf-8")
    comments = "".join(line + "\n" for line in text.splitlines() if line.startswith("//"))
    body = "\n".join(line for line in text.splitlines() if not line.startswith("//"))
    try:
        return comments, json.loads(body)
    except ValueError as exc:
        raise InputError(f"'{path}' is not a zenoh config written by 'swarm site init': {exc}") from None


def _write_config(path: Path, comments: str, config: dict[str, Any]) -> None:
    _replace(path, (comments + json.dumps(config, indent=2) + "\n").encode("utf-8"), 0o600)


def _manifest(folder: Path) -> dict[str, Any]:
    return dict(json.loads((folder / "site.json").read_text(encoding="utf-8")))


def renew(folder: str | Path, node_id: str, days: float, now: dt.datetime | None = None) -> dt.datetime:
    """Re-issue `node_id`'s key and certificate for `days`; returns its new end of validity."""
    from swarm.site import pki

    site = load(folder)
    config = site.config(node_id)
    if node_id in _manifest(site.folder).get("revoked", []):
        raise InputError(f"'{node_id}' is revoked in site '{site.folder}': it cannot be renewed")
    ca = site.folder / "ca"
    if not (ca / "ca.key").is_file():
        raise InputError(f"the authority's key is not in '{ca}': renew where the site was made")
    authority = pki.Issued((ca / "ca.key").read_bytes(), (ca / "ca.pem").read_bytes())
    node = site.nodes[node_id]
    hosts = [split_endpoint(node.endpoint, node_id)[0]] if node.endpoint else []
    issued = pki.issue(authority, node_id, hosts, site.name, days, now)
    ends = pki.not_after(issued.cert_pem)
    if ends > pki.not_after(authority.cert_pem):
        raise InputError(f"--days {days:g} would outlive the site's authority (valid until "
                         f"{pki.not_after(authority.cert_pem):%Y-%m-%d}): make a new site before then")
    comments, body = read_config(config)
    tls = body["transport"]["link"]["tls"]
    tls["connect_private_key_base64"] = base64.b64encode(issued.key_pem).decode("ascii")
    tls["connect_certificate_base64"] = base64.b64encode(issued.cert_pem).decode("ascii")
    if "listen_certificate_base64" in tls:
        tls["listen_private_key_base64"] = tls["connect_private_key_base64"]
        tls["listen_certificate_base64"] = tls["connect_certificate_base64"]
    files = config.parent
    _replace(files / "key.pem", issued.key_pem, 0o600)
    _replace(files / "cert.pem", issued.cert_pem, 0o644)
    _write_config(config, comments, body)
    return ends


def revoke(folder: str | Path, node_id: str) -> list[Path]:
    """Take `node_id` out of every config's rules; returns the configs rewritten."""
    site = load(folder)
    site.config(node_id)  # a one-sentence error for an unknown id
    manifest = _manifest(site.folder)
    revoked = list(manifest.get("revoked", []))
    if node_id in revoked:
        raise InputError(f"'{node_id}' is revoked in site '{site.folder}' already")
    prefix = f"{node_id}/"
    written = []
    for other in site.nodes:
        path = site.config(other)
        comments, body = read_config(path)
        acl = body.get("access_control", {})
        for part in ("rules", "subjects", "policies"):
            acl[part] = [x for x in acl.get(part, []) if not str(x.get("id", "")).startswith(prefix)]
        _write_config(path, comments, body)
        written.append(path)
    manifest["revoked"] = [*revoked, node_id]
    _replace(site.folder / "site.json", (json.dumps(manifest, indent=2) + "\n").encode("utf-8"), 0o644)
    return written


def expiring(config: str | Path, now: dt.datetime | None = None, within_days: float = WARN_DAYS) -> list[str]:
    """One sentence per certificate of `config`'s site that ends within `within_days` of `now`."""
    from swarm.site import pki

    now = now or dt.datetime.now(dt.UTC)
    path = Path(config)
    certs: dict[str, bytes] = {}
    try:
        _, body = read_config(path)
        tls = body.get("transport", {}).get("link", {}).get("tls", {})
    except (OSError, InputError, AttributeError):
        return []
    for field, name in (("root_ca_certificate_base64", "the site's authority"),
                        ("connect_certificate_base64", "this node")):
        if isinstance(tls.get(field), str):
            certs[name] = base64.b64decode(tls[field])
    folder = path.parent.parent.parent  # DIR/nodes/<id>/zenoh.json5
    if (folder / "site.json").is_file():
        revoked = set(_manifest(folder).get("revoked", []))
        for cert in sorted((folder / "nodes").glob("*/cert.pem")):
            if cert.parent.name not in revoked:
                certs[cert.parent.name] = cert.read_bytes()
        certs.pop("this node", None)
    out = []
    for name, pem in certs.items():
        ends = pki.not_after(pem)
        left = ends - now
        if left <= dt.timedelta(days=within_days):
            when = "expired" if left.total_seconds() <= 0 else f"expires in {left.days} days" if left.days else \
                f"expires in {left.total_seconds() / 3600:.1f} hours"
            fix = ("make a new site" if name == "the site's authority" else
                   "renew it with 'swarm site renew ID' where the site was made" if name == "this node" else
                   f"swarm site renew {name}")
            out.append(f"the certificate of {name} {when} ({ends:%Y-%m-%d %H:%M} UTC): {fix}")
    return out
