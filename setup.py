"""The wheel's build: pure Python by default; with USV_SWARM_MYPYC=1, the per-tick modules compiled with mypyc.

Everything else about the package (its name, dependencies, packages and data) is in pyproject.toml;
this file adds only the compiled extensions, the way black ships its mypyc build. `make fast` runs
it with the variable set, in a virtualenv of its own (.venv-fast), and installs the wheel there;
`pip install -e .` and `make demo`/`make test`/`make bench` run the same sources as pure Python.
The compiled wheel holds each listed module twice, as its extension and as its `.py` (the import
system takes the extension first); the sources are compiled as they are, nothing is rewritten.
"""

from __future__ import annotations

import os
import sys

from setuptools import setup

# The per-tick path: every module that a control period of the in-process engine (and a node's
# tick) spends its time in. The one list of what the compiled wheel compiles.
MYPYC_MODULES = (
    "vessel/values.py",
    "vessel/model/dynamics.py", "vessel/model/geometry.py", "vessel/model/io_models.py",
    "vessel/model/reference.py", "vessel/model/relation.py", "vessel/model/propulsion.py",
    "vessel/model/params.py", "vessel/model/prediction.py",
    "vessel/control/smc.py", "vessel/control/gains.py", "vessel/control/observer.py",
    "vessel/control/stack.py", "vessel/control/handover.py", "vessel/control/modes.py",
    "vessel/control/smoothing.py",
    "vessel/control/base.py", "vessel/control/followers.py", "vessel/control/giveway.py",
    "vessel/control/pid.py", "vessel/control/planner.py", "vessel/control/paths.py",
    "vessel/control/station.py", "vessel/control/rejoin.py", "vessel/control/transition.py",
    "vessel/control/table.py",
    "formation_config/instant.py", "formation_config/references.py", "formation_config/model.py",
    "swarm/core/leaders.py", "swarm/core/book.py", "swarm/core/traffic.py", "swarm/core/control.py",
    "sim_harness/plant.py", "sim_harness/environment.py", "sim_harness/engine.py", "sim_harness/engine_exchange.py",
    "swarm/core/node.py", "swarm/core/lockstep.py", "swarm/core/report.py", "swarm/core/publication.py",
    "swarm/roles/world_link.py",
    "swarm/roles/node.py",
)
ENV = "USV_SWARM_MYPYC"  # set (and not "0") to compile
# The commands that build extensions. A wheel's build runs this file twice, for the metadata
# (dist_info) and then for the wheel (bdist_wheel): mypyc type-checks and translates the modules
# when mypycify is called, about a minute, which the metadata does not need.
BUILDS = {"build", "build_ext", "bdist_wheel", "install", "develop", "editable_wheel"}


def _extensions() -> list[object]:
    if os.environ.get(ENV, "0") in ("", "0"):
        return []  # a plain pure wheel
    if not BUILDS & set(sys.argv[1:]):
        return []  # the metadata only
    from mypyc.build import mypycify  # mypy's compiler: needed only for the compiled wheel

    return list(mypycify(list(MYPYC_MODULES), opt_level="3", group_name="usv_swarm"))


setup(ext_modules=_extensions())
