"""Hypothesis strategies that damage a valid JSON document the way files get damaged or
written by hand: a value replaced by a hostile one (NaN, infinities, huge, negative, wrong
type), a field deleted or added, a value nested, a number scaled; then, for files, the text
truncated, a byte made invalid UTF-8, or the whole wrapped in deep nesting."""

from __future__ import annotations

import copy
import json

from hypothesis import strategies as st

HOSTILE_VALUES = [float("nan"), float("inf"), float("-inf"), 1e308, -1e308, 1e-308, 0, -1, 1, 2,
                  3, 2**31, 2**63, 10**20, 65536, 100000, 10**6, 1e9, -0.0, 0.5, 0.999, 1.5,
                  "", "x", "red", "../../etc/passwd", "\u00e9\u0000", None, True, False, [], {},
                  [0, 0], [1, 2], [1, 2, 3], [-1, -1], [100000, 100000], [[1]], {"a": 1}]

hostile = st.one_of(
    st.sampled_from(HOSTILE_VALUES),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**12), max_value=10**12),
    st.text(max_size=6),
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for index, value in enumerate(node[:8]):
            yield from _paths(value, prefix + (index,))


def _get(doc, path):
    for key in path:
        doc = doc[key]
    return doc


@st.composite
def mutated(draw, document, *, max_mutations: int = 3):
    """A deep copy of ``document`` with 1..max_mutations damages."""
    doc = copy.deepcopy(document)
    # a hostile value is copied in: HOSTILE_VALUES' own [] and {} must not be mutated by a
    # later "add" (hypothesis then sees another document for the same choices and stops)
    fresh = lambda: copy.deepcopy(draw(hostile))  # noqa: E731
    for _ in range(draw(st.integers(1, max_mutations))):
        paths = list(_paths(doc))
        path = draw(st.sampled_from(paths[1:] if len(paths) > 1 else paths))
        op = draw(st.sampled_from(["replace", "replace", "scale", "delete", "add", "nest"]))
        if not path:
            if isinstance(doc, dict) and op == "add":
                doc["zz_unknown"] = fresh()
            continue
        parent, key = _get(doc, path[:-1]), path[-1]
        node = parent[key]
        if op == "replace":
            parent[key] = fresh()
        elif op == "scale" and isinstance(node, (int, float)) and not isinstance(node, bool):
            factor = draw(st.sampled_from([-1, 0, 10, 1000, 1e6, 1e300, 0.001]))
            parent[key] = node * factor
        elif op == "delete":
            del parent[key]
        elif op == "add" and isinstance(node, dict):
            node["zz_unknown"] = fresh()
        elif op == "nest":
            parent[key] = draw(st.sampled_from([[node], {"value": node}]))
        else:
            parent[key] = fresh()
    return doc


@st.composite
def file_bytes(draw, document):
    """The bytes of a damaged JSON file made from ``document``."""
    doc = draw(mutated(document)) if draw(st.integers(0, 9)) else copy.deepcopy(document)
    raw = json.dumps(doc, allow_nan=True).encode("utf-8")  # NaN/Infinity as bare words
    damage = draw(st.sampled_from(["none"] * 6 + ["truncate", "byte", "nest", "bom", "empty"]))
    if damage == "truncate":
        raw = raw[:draw(st.integers(0, max(len(raw) - 1, 0)))]
    elif damage == "byte":
        at = draw(st.integers(0, max(len(raw) - 1, 0)))
        raw = raw[:at] + draw(st.sampled_from([b"\xff", b"\xc3", b"\x00", b"\x80\x80"])) + raw[at + 1:]
    elif damage == "nest":
        depth = draw(st.sampled_from([40, 1000, 100000]))
        raw = b'{"a":' * depth + raw + b"}" * depth
    elif damage == "bom":
        raw = b"\xef\xbb\xbf" + raw
    elif damage == "empty":
        raw = b""
    return raw
