"""Plain-text tables and JSON for the command line (atomic writes come from formation_config.files)."""

from __future__ import annotations

import json
from typing import Any

from formation_config.files import write_atomically, write_text_atomically
from formation_config.text import table

__all__ = ["dump_json", "table", "write_atomically", "write_text_atomically"]


def dump_json(data: Any) -> str:
    return json.dumps(data, indent=2, sort_keys=False)
