"""The type store: the packaged .msg files registered as their upstream text defines them,
each named in the README with its source and carried by the wheel's package data."""

from __future__ import annotations

import fnmatch
import tomllib
from pathlib import Path

from clients.ros.types import (
    INPUT_TYPES,
    MARKER_ARRAY,
    PATH,
    packaged_definitions,
    typestore,
)

MSG_ROOT = Path("clients/ros/msg")


def test_the_packaged_types_are_registered_field_by_field():
    definitions = packaged_definitions()
    assert sorted(definitions) == ["people_msgs/msg/People", "people_msgs/msg/Person",
                                   "spencer_tracking_msgs/msg/TrackedPerson",
                                   "spencer_tracking_msgs/msg/TrackedPersons"]
    store = typestore()
    person = [name for name, _ in store.fielddefs["people_msgs/msg/Person"][1]]
    assert person == ["name", "position", "velocity", "reliability", "tagnames", "tags"]
    track = [name for name, _ in store.fielddefs["spencer_tracking_msgs/msg/TrackedPerson"][1]]
    assert track == ["track_id", "is_occluded", "is_matched", "detection_id", "age", "pose",
                     "twist"]
    for typename in (*INPUT_TYPES, MARKER_ARRAY, PATH):  # and the distribution's own
        assert typename in store.types


def test_every_msg_file_is_in_the_readme_and_the_package_data():
    files = sorted(p.relative_to("clients").as_posix() for p in MSG_ROOT.rglob("*.msg"))
    assert len(files) == len(packaged_definitions())
    readme = (MSG_ROOT / "README.md").read_text()
    globs = tomllib.loads(Path("pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["clients"]
    for name in files:
        assert f"`{Path(name).name}`" in readme, name
        assert any(fnmatch.fnmatch(name, pattern) for pattern in globs), name
    assert "ros/msg/README.md" in globs
