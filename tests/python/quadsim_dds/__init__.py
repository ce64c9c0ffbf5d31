"""quadsim_dds: talk to a ``quadsim run`` node over DDS from Python (Cyclone DDS 11).

* :mod:`quadsim_dds.types` — IdlStruct mirrors of the messages, services and ros_discovery_info.
* :mod:`quadsim_dds.peer` — :class:`Peer`: readers that collect samples, command writers,
  ``~/reset`` and ``~/step`` calls, node discovery.
* :mod:`quadsim_dds.launch` — :class:`NodeProcess`: ``quadsim run`` as a subprocess, its exit
  summary.

Anything here that opens a participant (a :class:`Peer`, a node) sends DDS traffic on its domain;
the test suite only does so inside a private network namespace (``tests/isolated``).
"""

from .launch import NodeProcess, RunSummary, parse_run_summary
from .peer import Collector, Peer, ServiceError, best_effort_qos, reliable_qos

__all__ = [
    "Collector",
    "NodeProcess",
    "Peer",
    "RunSummary",
    "ServiceError",
    "best_effort_qos",
    "parse_run_summary",
    "reliable_qos",
]
