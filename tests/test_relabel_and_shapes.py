"""Findings do not depend on how ids are named; generated shapes pass the checks."""

from __future__ import annotations

import string

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_config.checks import check_formation
from formation_config.shapes import SHAPES, generate
from formation_config.structure import RESERVED_IDS
from tests.formations import base, formation, rename


def _documents():
    broken = base()
    broken["vessels"].append({"id": "F2", "follow": {"scheme": "l-psi", "leader": "F3", "l_m": 3.0,
                                                     "psi_deg": 180.0}})
    broken["vessels"].append({"id": "F3", "follow": {"scheme": "l-psi", "leader": "F2", "l_m": 3.0,
                                                     "psi_deg": 180.0}})
    broken["vessels"].append({"id": "F4", "follow": {"scheme": "l-psi", "leader": "F1", "l_m": 3.5,
                                                     "psi_deg": 0.0}})
    broken["vessels"].append({"id": "F5", "d_m": 0.3, "follow": {"scheme": "l-l",
                              "leaders": ["L1", "F1"], "l_m": [2.0, 9.0], "side": "left"}})
    wedge = {"fleet": "w", "rate_hz": 20.0, **generate("wedge", 9, 3.0)}
    tight = {"fleet": "g", "rate_hz": 20.0, **generate("grid", 9, 1.2)}
    return [broken, wedge, tight]


DOCUMENTS = _documents()
NAMES = st.text(alphabet=string.ascii_letters + string.digits + "_-", min_size=1, max_size=8).filter(
    lambda name: name not in RESERVED_IDS)  # the fleet's own processes: refused as ids, rightly


def _key(finding, back):
    parts = finding.subject.replace("->", " -> ").replace("~", " ~ ").split(" ")
    mapped = [back.get(p, p) for p in parts]
    if "~" in mapped:  # pairs are written sorted; compare them as sets
        mapped = sorted(p for p in mapped if p != "~")
    return (finding.code, finding.severity, tuple(mapped))


@settings(max_examples=25, deadline=None)
@given(index=st.integers(0, len(DOCUMENTS) - 1), data=st.data())
def test_findings_do_not_depend_on_ids(index, data):
    doc = DOCUMENTS[index]
    ids = [n["id"] for n in doc["leaders"] + doc["vessels"]]
    unique = sorted(set(ids))
    new = data.draw(st.lists(NAMES, min_size=len(unique), max_size=len(unique), unique=True))
    mapping = dict(zip(unique, new, strict=True))
    back = {v: k for k, v in mapping.items()}
    original = sorted(_key(f, {}) for f in check_formation(formation(doc)))
    relabelled = sorted(_key(f, back) for f in check_formation(formation(rename(doc, mapping))))
    assert relabelled == original
    assert bool(original) == (index != 1)  # the broken and tight documents have findings


def test_wedge_is_clean():
    assert check_formation(formation(DOCUMENTS[1])) == []


@pytest.mark.parametrize("shape", SHAPES)
def test_shapes_pass_check_for_2_to_20(shape):
    for count in range(2, 21):
        doc = {"fleet": "s", "rate_hz": 20.0, **generate(shape, count, 3.0)}
        findings = check_formation(formation(doc))
        assert findings == [], (shape, count, findings[:3])
        kinds = {v["follow"]["scheme"] for v in doc["vessels"]}
        assert "l-l" in kinds or shape == "column"
