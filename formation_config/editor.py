"""Editing formation files in place: comments, key order and layout of the user's file are kept.

Every edit works on a `tomlkit` document: the text is parsed, changed, re-read as a formation (so an
edit can never leave an unreadable file) and only then written, atomically. A failed edit leaves the
original file untouched.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomlkit
from tomlkit.exceptions import ParseError
from tomlkit.items import AoT, InlineTable, Table
from tomlkit.toml_document import TOMLDocument

from formation_config.checks import Finding, check_formation
from formation_config.errors import FormationFileError
from formation_config.fileformat import DEFAULT_SETTINGS, TOP_TABLES, TOP_VALUES, parse_formation
from formation_config.files import write_text_atomically
from formation_config.model import LL, Formation, LPsi
from formation_config.repair import relation_from_geometry
from formation_config.shapes import generate
from formation_config.steady import NodeState, steady_at
from vessel.errors import InputError
from vessel.model.geometry import DEFAULT_CONTROL_POINT_M
from vessel.userfile import read_user_file


def read_document(path: str | Path) -> TOMLDocument:
    path = Path(path)
    text = read_user_file(path, FormationFileError)
    try:
        return tomlkit.parse(text)
    except ParseError as exc:
        raise FormationFileError(str(path), None, f"is not valid TOML ({exc}).") from exc


def validate_document(doc: TOMLDocument, path: str | Path) -> Formation:
    """The formation a document describes, or `FormationFileError` if it could not be read back."""
    path = Path(path)
    return parse_formation(tomlkit.dumps(doc), str(path), path.parent)


def save_document(doc: TOMLDocument, path: str | Path) -> Formation:
    formation = validate_document(doc, path)
    write_text_atomically(path, tomlkit.dumps(doc))
    return formation


def _fresh(value: Any) -> Any:
    """`value` as a new item of its own: tables become inline tables, nested all the way down.

    Values taken out of another document carry that document's layout (a key parsed from
    "v = 2.5" has no line end of its own); inserted as they are, tomlkit takes the line end from the
    blank lines that follow the table, and once those are used up the next key lands on the next
    table's header line. Fresh items get their own line end.
    """
    if isinstance(value, Mapping):
        return _inline(value)
    if isinstance(value, list):
        array = tomlkit.array()
        for item in value:
            array.append(_fresh(item))
        return array
    return value


def _inline(data: Mapping[str, Any]) -> InlineTable:
    table = tomlkit.inline_table()
    for key, value in data.items():
        table[key] = _fresh(value)
    return table


def _append(doc: TOMLDocument, key: str, entry: Mapping[str, Any]) -> None:
    table = tomlkit.table()
    for name, value in entry.items():
        table[name] = _inline(value) if isinstance(value, Mapping) else value
    if key not in doc:
        doc.add(tomlkit.nl())
        doc[key] = tomlkit.aot()
    array = doc[key]
    if not isinstance(array, AoT):
        raise InputError(f"'{key}' in the file is not an array of tables ([[{key}]])")
    if len(array) and not array[-1].as_string().endswith("\n\n"):
        # A blank line before the new header, as in the files the editor writes itself.
        array[-1].add(tomlkit.nl())
    array.append(table)


def new_document(fleet: str, rate_hz: float = 20.0, shape: str | None = None, count: int = 0,
                 spacing: float = 3.0, d_m: float = DEFAULT_CONTROL_POINT_M, speed_mps: float = 0.5) -> TOMLDocument:
    """A new formation file: defaults written out, and a generated shape if asked for."""
    doc = tomlkit.document()
    doc.add(tomlkit.comment(f"Formation '{fleet}' (see docs/formation-format.md)."))
    doc["fleet"] = fleet
    doc["rate_hz"] = rate_hz
    defaults = tomlkit.table()
    defaults.add(tomlkit.comment("vessel parameters: 'paper' (Table 1-2) or a TOML file path"))
    for key, value in DEFAULT_SETTINGS.items():
        defaults[key] = d_m if key == "d_m" else value
    doc["defaults"] = defaults
    if shape is not None:
        data = generate(shape, count, spacing, d_m, speed_mps)
        for entry in data["leaders"]:
            _append(doc, "leaders", entry)
        for entry in data["vessels"]:
            _append(doc, "vessels", entry)
    return doc


def _entries(doc: TOMLDocument, key: str) -> list[Table]:
    value = doc.get(key)
    return list(value) if isinstance(value, AoT | list) else []


def _find(doc: TOMLDocument, node_id: str) -> tuple[str, int, Table] | None:
    for key in ("leaders", "vessels"):
        for k, table in enumerate(_entries(doc, key)):
            if table.get("id") == node_id:
                return key, k, table
    return None


def ids(doc: TOMLDocument) -> list[str]:
    return [str(t.get("id")) for key in ("leaders", "vessels") for t in _entries(doc, key)]


def add_leader(doc: TOMLDocument, entry: Mapping[str, Any]) -> None:
    if entry["id"] in ids(doc):
        raise InputError(f"the id '{entry['id']}' is already used in this formation")
    _append(doc, "leaders", entry)


def follow_entry(leaders: list[str], distances: list[float], psi_deg: float | None,
                 side: str | None) -> dict[str, Any]:
    """The `follow` table of the editor's --follow/--l/--psi-deg/--side flags."""
    if len(leaders) == 1:
        if len(distances) != 1 or psi_deg is None or side is not None:
            raise InputError("an l-psi relation (one leader) takes one --l and --psi-deg, and no --side")
        return {"scheme": "l-psi", "leader": leaders[0], "l_m": distances[0], "psi_deg": psi_deg}
    if len(leaders) == 2:
        if len(distances) != 2 or psi_deg is not None:
            raise InputError("an l-l relation (two leaders) takes --l L13,L23 and no --psi-deg")
        return {"scheme": "l-l", "leaders": leaders, "l_m": distances, "side": side or "right"}
    raise InputError(f"--follow takes one or two ids, not {len(leaders)}")


def add_vessel(doc: TOMLDocument, entry: Mapping[str, Any]) -> None:
    known = ids(doc)
    if entry["id"] in known:
        raise InputError(f"the id '{entry['id']}' is already used in this formation")
    follow = entry["follow"]
    for leader in [follow["leader"]] if "leader" in follow else follow["leaders"]:
        if leader not in known:
            raise InputError(f"'{leader}' is neither a leader nor a vessel of this formation")
    _append(doc, "vessels", entry)


def _relation_from_geometry(vessel_id: str, leaders: list[str], states: Mapping[str, NodeState]) -> dict[str, Any]:
    """The relation `formation_config.repair.relation_from_geometry` gives, as a file's table (rounded
    to 0.1 mm and 1e-4 deg for a readable file)."""
    follow = relation_from_geometry(leaders, states[vessel_id].point, states)
    if isinstance(follow, LL):
        return {"scheme": "l-l", "leaders": list(follow.leaders), "l_m": [round(x, 4) for x in follow.l_m],
                "side": follow.side}
    return {"scheme": "l-psi", "leader": follow.leader, "l_m": round(follow.l_m, 4),
            "psi_deg": round(math.degrees(follow.psi_rad), 4)}


def remove(doc: TOMLDocument, node_id: str, path: str | Path, reassign: bool = False) -> list[str]:
    """Remove a leader or vessel; returns the ids of reassigned followers.

    Refuses while others follow it, unless `reassign`: then each follower takes the removed node's
    first leader in its place, with distances (and bearing) that keep its control point where the
    steady formation has it at t = 0.
    """
    found = _find(doc, node_id)
    if found is None:
        raise InputError(f"formation file '{path}' has no leader or vessel '{node_id}'")
    key, index, _table = found
    formation = validate_document(doc, path)
    followers = formation.followers_of(node_id)
    if followers and not reassign:
        raise InputError(
            f"{', '.join(followers)} follow{'s' if len(followers) == 1 else ''} {node_id}; "
            "reassign them first or pass --reassign")
    if followers:
        if key == "leaders":
            raise InputError(f"{node_id} is a virtual leader; its followers have nothing to take its place")
        removed = formation.vessel(node_id)
        states = steady_at(formation, 0.0)
        replacement = removed.follow.leaders[0]
        for follower_id in followers:
            follower = formation.vessel(follower_id)
            old = list(follower.follow.leaders)
            new = [replacement if x == node_id else x for x in old]
            new = list(dict.fromkeys(new))  # an l-l follower of both collapses to one leader
            relation = _relation_from_geometry(follower_id, new, states)
            _, _, entry = _find(doc, follower_id)  # type: ignore[misc]
            entry["follow"] = _inline(relation)
    array = doc[key]
    del array[index]
    return followers


def parse_value(text: str) -> Any:
    """A TOML value from the command line, as plain Python (see `_fresh`); bare words are strings."""
    try:
        return tomlkit.parse(f"v = {text}")["v"].unwrap()
    except ParseError:
        return text


def set_value(doc: TOMLDocument, assignment: str) -> None:
    """Apply `ID.key=value` (or `defaults.key=value`, `checks.key=value`, `fleet=value`)."""
    if "=" not in assignment:
        raise InputError(f"'{assignment}' is not of the form ID.key=value")
    target, text = assignment.split("=", 1)
    target = target.strip()
    value = parse_value(text.strip())
    if "." not in target:
        if target in TOP_TABLES:
            if not isinstance(value, Mapping):
                raise InputError(f"'{target}' is a table: write {target}={{key=value, ...}} or {target}.key=value")
            doc[target] = _fresh(value)
            return
        if target not in TOP_VALUES:
            raise InputError(f"'{target}' is not a key of the file's top ({', '.join(TOP_VALUES + TOP_TABLES)}); "
                             f"a leader's or vessel's key needs its owner: write ID.{target}=... or "
                             f"defaults.{target}=...")
        doc[target] = _fresh(value)
        return
    owner, dotted = target.split(".", 1)
    if owner in TOP_TABLES:
        if owner not in doc:
            doc[owner] = tomlkit.table()
        table: Any = doc[owner]
    else:
        found = _find(doc, owner)
        if found is None:
            raise InputError(f"there is no leader or vessel '{owner}' in this formation")
        table = found[2]
        if dotted == "id":
            raise InputError("ids cannot be changed with set; remove and add the node instead")
    keys = dotted.split(".")
    for key in keys[:-1]:
        if key not in table:
            table[key] = tomlkit.inline_table()
        table = table[key]
        if not isinstance(table, Mapping):
            raise InputError(f"'{owner}.{key}' is a value, not a table")
    table[keys[-1]] = _fresh(value)


def _error_keys(findings: list[Finding]) -> set[tuple[str, str]]:
    return {(f.code, f.subject) for f in findings if f.severity == "error"}


def errors_before(doc: TOMLDocument, path: str | Path) -> set[tuple[str, str]]:
    """The error-level findings of `check` the document has before an edit (none if unreadable:
    the edit may be what makes the file readable again)."""
    try:
        return _error_keys(check_formation(validate_document(doc, path)))
    except FormationFileError:
        return set()


def checked(doc: TOMLDocument, path: str | Path, before: set[tuple[str, str]], what: list[str]
            ) -> tuple[Formation, list[Finding]]:
    """The edited document's formation and findings; `InputError` (one sentence naming the edit,
    `what`, and the first problem) when it has an error-level finding of `check` it did not have
    `before`. Nothing is written here, so a refused edit leaves the file as it was."""
    formation = validate_document(doc, path)
    findings = check_formation(formation)
    new = [f for f in findings if f.severity == "error" and (f.code, f.subject) not in before]
    if new:
        subjects = {part for f in new for part in f.subject.replace("~", "->").split("->")}
        named = [a for a in what if a.split("=", 1)[0].split(".", 1)[0].strip() in subjects]
        more = f" (and {len(new) - 1} more errors of check)" if len(new) > 1 else ""
        raise InputError(f"cannot {'set ' if '=' in (named or what)[0] else ''}{', '.join(named or what)} in "
                         f"'{path}': {new[0].message}{more}; {new[0].hint}; the file is unchanged")
    return formation, findings


def set_values(doc: TOMLDocument, assignments: list[str], path: str | Path) -> tuple[Formation, list[Finding]]:
    """Apply the assignments and check the result: the formation and its findings.

    Refuses (`InputError`, one sentence naming the assignment and the problem) when the result
    cannot be read or has an error-level finding of `check` that the document did not have before;
    nothing is written here, so a refused edit leaves the file as it was.
    """
    before = errors_before(doc, path)
    refused = []  # every assignment that cannot be made, all at once
    for assignment in assignments:
        try:
            set_value(doc, assignment)
        except InputError as exc:
            refused.append((assignment, str(exc)))
    if len(refused) == 1:
        raise InputError(f"cannot set {refused[0][0]} in '{path}': {refused[0][1]}; the file is unchanged")
    if refused:
        raise InputError(f"cannot set {len(refused)} of the assignments in '{path}' (the file is unchanged):"
                         + "".join(f"\n  {a}: {problem}" for a, problem in refused))
    return checked(doc, path, before, assignments)


def describe_follow(follow: LL | LPsi) -> str:
    if isinstance(follow, LPsi):
        return f"l-psi {follow.leader}: l {follow.l_m:g} m, psi {math.degrees(follow.psi_rad):g} deg"
    l_text = ", ".join(f"{x:g}" for x in follow.l_m)
    return f"l-l {' + '.join(follow.leaders)}: l {l_text} m, {follow.side}"


def report_edit(path: str, formation: Formation, findings: list[Finding] | None = None) -> int:
    """What an edit wrote and what the check finds in it, on stdout; exit code 0."""
    findings = check_formation(formation) if findings is None else findings
    errors = sum(f.severity == "error" for f in findings)
    print(f"wrote {path}: {len(formation.leaders)} leaders, {len(formation.vessels)} vessels; "
          f"check: {errors} errors, {len(findings) - errors} warnings")
    for f in findings:
        print(f"  {f.severity}: {f.code} [{f.subject}] {f.message}")
    return 0
