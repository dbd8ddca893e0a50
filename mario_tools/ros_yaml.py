"""YAML read as ROS 2 reads a parameter file: PyYAML's safe loader, plus the floats YAML 1.2
and rcl's parser take that YAML 1.1 leaves as strings (``1e-6``, ``-2E+3``: an exponent
without a point). Used for launch files, parameter files and every ``--set`` value."""

from __future__ import annotations

import re
from typing import Any

import yaml


class _RosYamlLoader(yaml.SafeLoader):
    """yaml.SafeLoader with the exponent-only float; no arbitrary objects."""


_RosYamlLoader.add_implicit_resolver(  # copies the resolver table: yaml.SafeLoader is untouched
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def load_yaml(text: str) -> Any:
    """YAML text as ROS 2 reads a parameter file (``1e-6`` is a float, not a string)."""
    return yaml.load(text, Loader=_RosYamlLoader)  # a SafeLoader subclass
