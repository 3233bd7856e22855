"""One boat's bundle: every file a boat needs to fly in its site, in one folder to copy onto it.

    OUT/zenoh.json5              the boat's zenoh config from the site (its key and certificate
                                 inside, mode 0600; the authority's key never leaves the laptop)
    OUT/fleet.toml               the formation, with each parameter file it names beside it
    OUT/<params>.toml            those parameter files (the formation's `params` point here)
    OUT/boat.toml                the hardware file, where one is given
    OUT/router.json5             with a router per boat: the boat's router's config, and its unit
                                 usv-swarm-<ID>-router.service, started before the node's
    OUT/usv-swarm-<ID>.service   a systemd unit that starts the node at boot and restarts it
    OUT/install.sh               makes /opt/usv-swarm/venv, installs the project (from wheels/
                                 where the bundle has them, with no network), the files and the unit
    OUT/requirements.txt         the project's dependencies pinned to the versions of this install
    OUT/wheels/                  with `wheelhouse`: the project and its pinned dependencies as
                                 wheels, for a boat with no network (`pip download`: this needs one)

The node runs as `swarm vessel run --formation fleet.toml --id ID --hw boat.toml --zenoh-config
zenoh.json5` (without `--hw`, a hull of its own in the process: a dry run). The folder is written
in a temporary folder beside OUT and renamed into place, so a failure leaves nothing half-written.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from importlib import metadata
from pathlib import Path

import tomlkit
from packaging.requirements import Requirement

from formation_config.errors import FormationFileError
from formation_config.fileformat import load_formation
from swarm.site import layout
from vessel.errors import InputError
from vessel.hw.config import load_hardware
from vessel.userfile import read_user_file

INSTALL_ROOT = "/opt/usv-swarm"  # where install.sh puts the environment and each node's files
PROJECT = "usv-swarm"


def unit_text(node_id: str, fleet: str, hardware: bool) -> str:
    """The systemd unit of a vessel node: started at boot once the network is up, restarted two
    seconds after it ends; stopped with SIGINT, on which the node leaves its card neutral."""
    here = f"{INSTALL_ROOT}/{node_id}"
    command = [f"{INSTALL_ROOT}/venv/bin/swarm", "vessel", "run", "--formation", "fleet.toml", "--id", node_id,
               *(["--hw", "boat.toml"] if hardware else []), "--zenoh-config", "zenoh.json5"]
    return (f"[Unit]\nDescription=usv-swarm vessel node {node_id} of fleet {fleet}\n"
            "After=network-online.target\nWants=network-online.target\n\n"
            f"[Service]\nType=simple\nWorkingDirectory={here}\nExecStart={shlex.join(command)}\n"
            "Restart=always\nRestartSec=2\nKillSignal=SIGINT\nTimeoutStopSec=10\n"
            "Environment=PYTHONUNBUFFERED=1\n\n[Install]\nWantedBy=multi-user.target\n")


def router_unit_text(node_id: str, fleet: str) -> str:
    """The systemd unit of a boat's own router (a router per boat): up before the node, restarted."""
    here = f"{INSTALL_ROOT}/{node_id}"
    command = [f"{INSTALL_ROOT}/venv/bin/swarm", "router", "--zenoh-config", "router.json5"]
    return (f"[Unit]\nDescription=usv-swarm router of boat {node_id} of fleet {fleet}\n"
            f"After=network-online.target\nWants=network-online.target\nBefore=usv-swarm-{node_id}.service\n\n"
            f"[Service]\nType=simple\nWorkingDirectory={here}\nExecStart={shlex.join(command)}\n"
            "Restart=always\nRestartSec=2\nEnvironment=PYTHONUNBUFFERED=1\n\n[Install]\nWantedBy=multi-user.target\n")


def install_text(node_id: str, router: bool = False) -> str:
    """install.sh: the environment, the project (offline from wheels/ where present), the files, the unit."""
    here = f"{INSTALL_ROOT}/{node_id}"
    start_router = f"systemctl enable --now usv-swarm-{node_id}-router.service\n" if router else ""
    return f"""#!/bin/sh
# Install usv-swarm and node {node_id} on this boat (as root). Run from this folder.
set -eu
cd "$(dirname "$0")"
mkdir -p {INSTALL_ROOT} {here}
[ -x {INSTALL_ROOT}/venv/bin/python ] || python3 -m venv {INSTALL_ROOT}/venv
if [ -d wheels ]; then
    {INSTALL_ROOT}/venv/bin/pip install --no-index --find-links wheels {PROJECT}
else
    {INSTALL_ROOT}/venv/bin/pip install -r requirements.txt {PROJECT}
fi
for f in *.toml *.json5; do install -m 0600 "$f" {here}/; done
install -m 0644 usv-swarm-{node_id}*.service /etc/systemd/system/
systemctl daemon-reload
{start_router}systemctl enable --now usv-swarm-{node_id}.service
echo "node {node_id} installed: journalctl -u usv-swarm-{node_id} -f shows its output"
"""


def pinned_requirements() -> list[str]:
    """The project's own dependencies, each pinned to the version installed here (name==version)."""
    try:
        wanted = metadata.requires(PROJECT) or []
    except metadata.PackageNotFoundError as exc:
        raise InputError(f"{PROJECT} is not installed here, so its dependencies cannot be pinned") from exc
    pins = []
    for spec in map(Requirement, wanted):
        if spec.marker is not None and "extra" in str(spec.marker):
            continue  # the test tools stay on the laptop
        pins.append(f"{spec.name}=={metadata.version(spec.name)}")
    return sorted(pins, key=str.lower)


def _copy_formation(formation_path: Path, into: Path) -> list[str]:
    """fleet.toml in `into`, each parameter file it names copied beside it and named by its file
    name; the names of the files copied."""
    doc = tomlkit.parse(read_user_file(formation_path, FormationFileError))
    copied: dict[Path, str] = {}
    tables = [doc.get("defaults"), *doc.get("vessels", [])]
    for table in tables:
        if table is None or "params" not in table or str(table["params"]) == "paper":
            continue  # the paper's boat is built in
        source = Path(str(table["params"]))
        source = source if source.is_absolute() else formation_path.parent / source
        name = copied.get(source.resolve())
        if name is None:
            name = source.name
            if name in copied.values() or name in ("fleet.toml", "boat.toml"):
                raise InputError(f"two parameter files of '{formation_path}' are named '{name}': rename one")
            shutil.copyfile(source, into / name)
            copied[source.resolve()] = name
        table["params"] = name
    (into / "fleet.toml").write_text(tomlkit.dumps(doc), "utf-8")
    return sorted(copied.values())


def bundle(site_dir: Path, node_id: str, formation_path: Path, out: Path, hardware: Path | None = None,
           wheelhouse: bool = False, platform: str | None = None) -> list[str]:
    """Write the bundle of `node_id` (see the module docstring); the names of its files."""
    site = layout.load(site_dir)
    formation = load_formation(formation_path)
    site.check_formation(formation)
    if node_id not in {v.id for v in formation.vessels}:
        raise InputError(f"'{node_id}' is not a vessel of fleet '{formation.fleet}': a bundle is for a boat")
    config = site.config(node_id)
    if hardware is not None:
        load_hardware(hardware)  # a missing or broken hardware file is named in one sentence, before any write
    if out.exists() and any(out.iterdir()):
        raise InputError(f"'{out}' is not empty: give a new folder for the bundle")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        shutil.copyfile(config, tmp / "zenoh.json5")
        os.chmod(tmp / "zenoh.json5", 0o600)
        _copy_formation(formation_path, tmp)
        load_formation(tmp / "fleet.toml")  # the copy reads as the original does, parameter files and all
        if hardware is not None:
            shutil.copyfile(hardware, tmp / "boat.toml")
        (tmp / f"usv-swarm-{node_id}.service").write_text(unit_text(node_id, formation.fleet, hardware is not None))
        via = site.nodes[node_id].via
        if via is not None:  # a router per boat: the boat's router goes with it
            shutil.copyfile(site.config(via), tmp / "router.json5")
            os.chmod(tmp / "router.json5", 0o600)
            (tmp / f"usv-swarm-{node_id}-router.service").write_text(router_unit_text(node_id, formation.fleet))
        (tmp / "install.sh").write_text(install_text(node_id, via is not None))
        os.chmod(tmp / "install.sh", 0o755)
        (tmp / "requirements.txt").write_text("\n".join(pinned_requirements()) + "\n")
        if wheelhouse:
            _wheels(tmp, platform)
        if out.exists():
            out.rmdir()
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return sorted(p.name for p in out.iterdir())


def _wheels(folder: Path, platform: str | None) -> None:
    """wheels/: the project built as a wheel, and its pinned dependencies downloaded (for `platform`
    where given, e.g. manylinux2014_aarch64 for a Raspberry Pi; binary wheels only then)."""
    wheels = folder / "wheels"
    root = Path(__file__).resolve().parents[2]
    steps = [[sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--wheel-dir", str(wheels), str(root)],
             [sys.executable, "-m", "pip", "download", "--quiet", "--dest", str(wheels), "-r",
              str(folder / "requirements.txt"),
              *(["--platform", platform, "--only-binary=:all:"] if platform else [])]]
    for step in steps:
        done = subprocess.run(step, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise InputError(f"the wheelhouse could not be made ({shlex.join(step[3:5])} failed: {last})")
