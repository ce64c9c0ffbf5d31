"""quadsim_dds: the test suite's infrastructure for talking to a ``quadsim run`` node over DDS
(Cyclone DDS 11), on top of the commander package (``quadsim_commander``: its QoS, service
clients, discovery and message types).

* :mod:`quadsim_dds.peer` — :class:`Peer`: readers that collect every sample with its arrival
  time, command writers of either reliability, ``~/reset``, ``~/step`` and any other service
  call, node discovery.
* :mod:`quadsim_dds.types` — the IDL mirrors of /tf and /clock (only tests read them).
* :mod:`quadsim_dds.launch` — :class:`NodeProcess`: ``quadsim run`` as a subprocess, its exit
  summary.

Anything here that opens a participant (a :class:`Peer`, a node) sends DDS traffic on its domain;
the test suite only does so inside a private network namespace (``tests/isolated``).
"""

from .launch import NodeProcess, RunSummary, parse_run_summary
from .peer import Collector, Peer

__all__ = ["Collector", "NodeProcess", "Peer", "RunSummary", "parse_run_summary"]
