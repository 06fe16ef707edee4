"""The Foxglove layout in the repository: current, and only topics and fields that exist."""

from __future__ import annotations

import json
import re

from juggle.config.loader import REPO_ROOT
from juggle.foxglove.channels import JSON_SCHEMAS
from juggle.foxglove.layout import SCENE, layout_json
from juggle.foxglove.topics import TOPICS

FILE = REPO_ROOT / "docs/foxglove/juggle-layout.json"


def test_the_layout_file_is_the_generated_one():
    assert FILE.read_text() == layout_json(), (
        "regenerate: python -m juggle.foxglove.layout > docs/foxglove/juggle-layout.json")


def _values(node):
    if isinstance(node, dict):
        for k, v in node.items():
            if k in ("value", "topicToRender") and isinstance(v, str):
                yield v
            yield from _values(v)
    elif isinstance(node, list):
        for v in node:
            yield from _values(v)


def test_every_plotted_path_is_a_field_of_an_exported_topic():
    layout = json.loads(FILE.read_text())
    paths = list(_values(layout))
    assert len(paths) > 10
    for path in paths:
        m = re.fullmatch(r"(/[a-z_/]+)(?:\.([a-z_]+))?(?:\[\d\])?", path)
        assert m, path
        topic, field = m.groups()
        assert topic in TOPICS, path
        if field is not None:
            assert field in JSON_SCHEMAS[TOPICS[topic][0]], path
    assert all(t in TOPICS and TOPICS[t][0] == "foxglove.SceneUpdate" for t in SCENE)
