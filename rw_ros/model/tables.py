"""Every kind of rw_ros node's parameter table, and params files read for one of them.

The wildcard sections of a params file (`/**:`) are shared by all nodes: a node leaves the keys
another kind of node declares to it, and refuses a key no kind declares (a typo). That needs
every table at once, which only this layer, above each of them, has.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from rw_ros.model.attitude import CONTROLLER
from rw_ros.model.spacecraft import SPACECRAFT
from rw_ros.model.wheel.parameters import WHEEL, WheelConfig, config_from_flat
from rw_ros.params.loader import DEFAULT_NODE, read_params_file
from rw_ros.params.specs import ParamTable

TABLES = (WHEEL, SPACECRAFT, CONTROLLER)
"""The parameter table of each kind of node: wheel_node, spacecraft_node, the controller."""


@functools.cache
def every_node_parameter() -> frozenset[str]:
    """The parameter names of every kind of rw_ros node."""
    return frozenset(n for table in TABLES for n in table.specs)


def read_node_params(path: str | Path, node_fqn: str, table: ParamTable) -> dict[str, Any]:
    """The flat parameters (not validated) of the node `node_fqn`, of the kind `table`, in a
    params file: another kind's keys in wildcard sections left to it, unknown keys refused."""
    return read_params_file(path, node_fqn, own=table.specs, known=every_node_parameter())


def load_config(path: str | Path, node_fqn: str = DEFAULT_NODE) -> WheelConfig:
    """Read a params file and return the node's validated wheel configuration."""
    return config_from_flat(read_node_params(path, node_fqn, WHEEL), source=str(path))
