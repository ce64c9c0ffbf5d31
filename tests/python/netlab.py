"""netlab: two hosts on one machine, joined by a link whose faults a test sets at run time.

A :class:`Link` is two network namespaces, the *node* host (``10.77.0.1/24``) and the *peer*
host (``10.77.0.2/24``), each with loopback and one link device ``lnk0`` (multicast on, a route
for ``224.0.0.0/4`` on it so DDS discovery crosses, static ARP entries so that a cut never
leaves a failed neighbour behind, IPv6 off). Faults apply per frame and per direction:
Bernoulli loss, a fixed one-way delay, and a cut (everything dropped, frames in flight too).

* :class:`NetemLink`: one veth pair, the faults by ``tc netem`` on both ends (``loss 100%`` for
  the cut). Used where the kernel has ``sch_netem``.
* :class:`BridgeLink`: node —veth— wire —veth— peer. The middle namespace runs
  :func:`wire_main` (``python netlab.py wire``), a user-space L2 forwarder on AF_PACKET
  sockets that applies the same faults with a seeded RNG and counts every frame. The fallback
  where netem is missing (this project's kernel is built without it).
* :class:`VethLink`: one veth pair and nothing else; its only fault is a cut (the node's end
  set down, then up). Nothing between the hosts can be slow, so a test of what happens after
  a cut holds on a loaded machine.

:class:`Lan` is the other topology: N hosts (``10.78.0.<i>/24``) on one Linux bridge in a hub
namespace, no faults (a fleet over several nodes and a commander, each on its own host).

:func:`make_link` probes for netem once and picks one (``QUADSIM_NETLAB_LINK=netem|bridge``
forces it). Processes run on a host through :meth:`Link.node_exec` / :meth:`Link.peer_exec`:
``ip netns exec`` plus a private ``/dev/shm`` (tmpfs in a new mount namespace), so no shared
memory transport can bypass the link. :func:`probe_main` (``python netlab.py probe``) measures a
link with UDP: loss and one-way delay in both directions, from one process that holds a socket
on each host.

Safety: everything lives in namespaces made here, nested in the private network and mount
namespaces of ``tests/isolated``; :func:`require_private_namespaces` refuses anywhere else (a
network namespace with any device but loopback, a mount that propagates out). Devices are
made inside the new namespaces, never in the current one; the link carries only 10.77.0.0/24
and multicast between the two hosts, which have no other route. ``/run/netns`` is a tmpfs of
the private mount namespace, so nothing of it outlives the test run. :meth:`Link.close` kills
what still runs in the namespaces (all of it started by the test) and deletes them.
"""

from __future__ import annotations

import array
import ctypes
import fcntl
import json
import os
import random
import select
import signal
import socket
import struct
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

NODE_IP = "10.77.0.1"
PEER_IP = "10.77.0.2"
PREFIX_LEN = 24
DEV = "lnk0"  # the link device on each host
NETNS_DIR = "/run/netns"
HERE = Path(__file__).resolve()

# Directions, named from the test's point of view.
NODE_TO_PEER = "node->peer"
PEER_TO_NODE = "peer->node"


class NetlabError(RuntimeError):
    """Setting up or driving a link failed (the message has the command and its stderr)."""


def _run(*args: str, timeout: float = 10.0) -> str:
    res = subprocess.run(list(args), capture_output=True, text=True, timeout=timeout)
    if res.returncode != 0:
        raise NetlabError(f"`{' '.join(args)}` exited {res.returncode}: {res.stderr.strip()}")
    return res.stdout


# --------------------------------------------------------------------------------------------
# Where we may do this
# --------------------------------------------------------------------------------------------


def _interfaces() -> list[str]:
    return [x["ifname"] for x in json.loads(_run("ip", "-j", "link", "show"))]


def _mounts() -> list[tuple[str, str, bool]]:
    """(mount point, source, propagates) of each mount of this mount namespace."""
    out = []
    for line in Path("/proc/self/mountinfo").read_text().splitlines():
        left, _, right = line.partition(" - ")
        f = left.split()
        out.append(
            (f[4], right.split()[1], any(x.startswith(("shared:", "master:")) for x in f[6:]))
        )
    return out


def _ours(mounts: list[tuple[str, str, bool]]) -> bool:
    """Whether /run/netns is netlab's tmpfs (``ip netns add`` makes it and what is under it
    shared: with the namespaces' own mount namespaces, all inside this one)."""
    return any(p == NETNS_DIR and src == "netlab-netns" for p, src, _ in mounts)


def _shared_mounts() -> list[str]:
    """Mount points of this mount namespace that propagate to (or from) another one, less
    netlab's own /run/netns."""
    mounts = _mounts()
    mine = _ours(mounts)
    return [
        p
        for p, _, shared in mounts
        if shared and not (mine and (p == NETNS_DIR or p.startswith(NETNS_DIR + "/")))
    ]


def require_private_namespaces() -> None:
    """Refuses (NetlabError) unless this runs where ``tests/isolated`` puts it:
    ``QUADSIM_DDS_ISOLATED=1``, a network namespace with loopback only (so no device of this
    one is ever touched, and nothing here routes anywhere), and a mount namespace none of
    whose mounts propagates elsewhere (so the tmpfs on /run/netns stays ours)."""
    if os.environ.get("QUADSIM_DDS_ISOLATED") != "1":
        raise NetlabError(
            "netlab makes namespaces only inside tests/isolated (QUADSIM_DDS_ISOLATED=1)"
        )
    devices = _interfaces()
    if devices != ["lo"]:
        raise NetlabError(f"netlab: this network namespace has {devices}, not only lo; refusing")
    shared = _shared_mounts()
    if shared:
        raise NetlabError(f"netlab: mounts {shared[:5]} propagate out of this mount namespace")


def _private_netns_dir() -> None:
    """Mounts a tmpfs on /run/netns in this (private) mount namespace once, so that ``ip netns
    add`` leaves nothing on the host's /run, even if the run is killed."""
    if _ours(_mounts()):
        return
    os.makedirs(NETNS_DIR, exist_ok=True)
    _run("mount", "-t", "tmpfs", "-o", "size=1m,mode=755", "netlab-netns", NETNS_DIR)


# --------------------------------------------------------------------------------------------
# Namespaces
# --------------------------------------------------------------------------------------------

SHM_WRAPPER = 'mount -t tmpfs -o size=256m netlab-shm /dev/shm && exec "$@"'


class Netns:
    """One network namespace made with ``ip netns add`` (IPv6 off, loopback up)."""

    def __init__(self, name: str):
        _run("ip", "netns", "add", name)
        self.name = name
        try:
            for conf in ("all", "default"):
                self.sysctl(f"net/ipv6/conf/{conf}/disable_ipv6", "1", missing_ok=True)
            self.ip("link", "set", "lo", "up")
        except BaseException:
            self.delete()
            raise

    def ip(self, *args: str) -> str:
        return _run("ip", "-n", self.name, *args)

    def ip_json(self, *args: str) -> Any:
        return json.loads(_run("ip", "-j", "-n", self.name, *args))

    def sysctl(self, key: str, value: str, missing_ok: bool = False) -> None:
        test = f"[ -e /proc/sys/{key} ] || exit 0; " if missing_ok else ""
        _run("ip", "netns", "exec", self.name, "sh", "-c", f"{test}echo {value} > /proc/sys/{key}")

    def exec_prefix(self, private_shm: bool = True) -> list[str]:
        """Runs a command on this host: ``ip netns exec NAME`` (which execs it, so signals sent
        to the child reach the command) and, with ``private_shm``, its own /dev/shm."""
        p = ["ip", "netns", "exec", self.name]
        if private_shm:
            p += ["unshare", "--mount", "--propagation", "private"]
            p += ["sh", "-c", SHM_WRAPPER, "netlab-shm"]
        return p

    def mac(self, dev: str) -> str:
        return self.ip_json("link", "show", dev)[0]["address"]

    def pids(self) -> list[int]:
        try:
            return [int(x) for x in _run("ip", "netns", "pids", self.name).split()]
        except NetlabError:
            return []

    def delete(self) -> None:
        """Kills what still runs here (only the test's own processes live here), then deletes
        the namespace."""
        for pid in self.pids():
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + 3.0
        while self.pids() and time.monotonic() < deadline:
            time.sleep(0.02)
        _run("ip", "netns", "del", self.name)


def _host_side(ns: Netns, addr: str) -> None:
    """Address, multicast and the multicast route on ``lnk0`` of a host."""
    ns.ip("addr", "add", f"{addr}/{PREFIX_LEN}", "dev", DEV)
    ns.ip("link", "set", DEV, "multicast", "on")
    ns.ip("link", "set", DEV, "up")
    ns.ip("route", "add", "224.0.0.0/4", "dev", DEV)


def _static_neighbours(node: Netns, peer: Netns) -> None:
    node.ip("neigh", "replace", PEER_IP, "lladdr", peer.mac(DEV), "dev", DEV, "nud", "permanent")
    peer.ip("neigh", "replace", NODE_IP, "lladdr", node.mac(DEV), "dev", DEV, "nud", "permanent")


# --------------------------------------------------------------------------------------------
# Links
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Faults:
    loss: float = 0.0  # probability that a frame is dropped, per direction
    delay: float = 0.0  # one-way delay [s]
    cut: bool = False

    def describe(self) -> str:
        if self.cut:
            return "cut"
        if not self.loss and not self.delay:
            return "clean"
        return f"loss {self.loss:.0%} + delay {self.delay * 1e3:.0f} ms"


class Link:
    """Two hosts joined by a link with settable faults. Subclasses build the link."""

    kind = "?"

    def __init__(self, tag: str):
        self.tag = tag
        self._namespaces: list[Netns] = []
        self.faults = Faults()

    def _netns(self, role: str) -> Netns:
        ns = Netns(f"ql{self.tag}{role}")
        self._namespaces.append(ns)
        return ns

    def _veth_hosts(self) -> None:
        """The node and peer hosts, joined directly by one veth pair (``lnk0`` on each)."""
        self.node, self.peer = self._netns("n"), self._netns("p")
        self.node.ip(
            "link", "add", DEV, "type", "veth", "peer", "name", DEV, "netns", self.peer.name
        )
        _host_side(self.node, NODE_IP)
        _host_side(self.peer, PEER_IP)
        _static_neighbours(self.node, self.peer)

    # ---- running things on the hosts ----------------------------------------------------------

    node: Netns
    peer: Netns

    def node_exec(self) -> list[str]:
        """Command prefix: run on the node host (own /dev/shm)."""
        return self.node.exec_prefix()

    def peer_exec(self) -> list[str]:
        """Command prefix: run on the peer host (own /dev/shm)."""
        return self.peer.exec_prefix()

    @staticmethod
    def cyclonedds_uri() -> str:
        """A CYCLONEDDS_URI that pins Cyclone DDS to the link device (it would pick it alone,
        being the only non-loopback interface; this says so explicitly)."""
        return (
            "<CycloneDDS><Domain id='any'><General><Interfaces>"
            f"<NetworkInterface name='{DEV}'/>"
            "</Interfaces></General></Domain></CycloneDDS>"
        )

    # ---- faults -------------------------------------------------------------------------------

    def set_faults(self, loss: float = 0.0, delay: float = 0.0, cut: bool = False) -> int:
        """Sets the faults of both directions; returns the wall-clock time (ns,
        ``time.time_ns()``) at which they took effect."""
        f = Faults(loss, delay, cut)
        t = self._apply(f)
        self.faults = f
        return t

    def clean(self) -> int:
        return self.set_faults()

    def cut(self) -> int:
        return self.set_faults(cut=True)

    def _apply(self, f: Faults) -> int:
        raise NotImplementedError

    def stats(self) -> dict[str, dict[str, int]]:
        """Frame counters per direction (``node->peer``, ``peer->node``): at least
        ``forwarded`` and ``dropped``."""
        raise NotImplementedError

    def kernel_drops(self) -> dict[str, int]:
        """Losses that are not the link's faults, as the kernel counts them (cumulative):
        per host, UDP datagrams dropped for a full socket buffer (``node/peer
        RcvbufErrors``, ``SndbufErrors``) or a bad checksum (``InCsumErrors``), and the link
        devices' drops (``node/peer dev_drops``: a veth whose peer's backlog was full counts
        it as a tx drop); ``softnet_dropped`` is the machine's input backlog drops (all
        namespaces: it counts other tests' traffic too)."""
        out: dict[str, int] = {}
        for role, ns in (("node", self.node), ("peer", self.peer)):
            snmp = _run(*ns.exec_prefix(private_shm=False), "cat", "/proc/net/snmp")
            udp = [ln.split()[1:] for ln in snmp.splitlines() if ln.startswith("Udp:")]
            fields = dict(zip(udp[0], (int(x) for x in udp[1]), strict=True))
            for k in ("RcvbufErrors", "SndbufErrors", "InCsumErrors"):
                out[f"{role} {k}"] = fields.get(k, 0)
            st = ns.ip_json("-s", "link", "show", DEV)[0]["stats64"]
            out[f"{role} dev_drops"] = int(st["tx"]["dropped"]) + int(st["rx"]["dropped"])
        with open("/proc/net/softnet_stat") as f:
            out["softnet_dropped"] = sum(int(ln.split()[1], 16) for ln in f if ln.strip())
        return out

    # ---- life ---------------------------------------------------------------------------------

    def close(self) -> None:
        errors = []
        for ns in reversed(self._namespaces):
            try:
                ns.delete()
            except Exception as e:  # noqa: BLE001 (go on deleting the others; raised below)
                errors.append(str(e))
        self._namespaces.clear()
        if errors:
            raise NetlabError("; ".join(errors))

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class NetemLink(Link):
    """node —veth— peer; faults by ``tc netem`` on each end (its egress = one direction). A
    cut is ``loss 100%``: frames already in netem's delay queue still leave (the link is
    clean, so empty, when the test cuts it)."""

    kind = "netem"

    def __init__(self, tag: str):
        super().__init__(tag)
        try:
            self._veth_hosts()
            self._apply(Faults())
        except BaseException:
            self.close()
            raise

    def _apply(self, f: Faults) -> int:
        loss = 100.0 if f.cut else f.loss * 100.0
        for ns in (self.node, self.peer):
            _run(
                "tc",
                "-n",
                ns.name,
                "qdisc",
                "replace",
                "dev",
                DEV,
                "root",
                "netem",
                "limit",
                "10000",
                "loss",
                f"{loss:g}%",
                "delay",
                f"{f.delay * 1e3:g}ms",
            )
        return time.time_ns()

    def stats(self) -> dict[str, dict[str, int]]:
        out = {}
        for direction, ns in ((NODE_TO_PEER, self.node), (PEER_TO_NODE, self.peer)):
            q = json.loads(_run("tc", "-j", "-s", "-n", ns.name, "qdisc", "show", "dev", DEV))
            q = next(x for x in q if x.get("kind") == "netem")
            out[direction] = {
                "forwarded": int(q.get("packets", 0)),
                "dropped": int(q.get("drops", 0)),
            }
        return out


class VethLink(Link):
    """node —veth— peer, no forwarder and no qdisc: the only fault is a cut, made by setting the
    node's end down (every frame dropped, both ways; sends on the node fail at once) and ended
    by setting it up again with its multicast route and static neighbour (which going down
    removes). Nothing between the hosts can be slow, so what a test measures after a cut is
    the node's and the peer's own doing, whatever the machine's load."""

    kind = "veth"

    def __init__(self, tag: str):
        super().__init__(tag)
        try:
            self._veth_hosts()
            self._peer_mac = self.peer.mac(DEV)
        except BaseException:
            self.close()
            raise

    def _apply(self, f: Faults) -> int:
        """Returns, for a cut, the time just after the device went down; for its end, the time
        just before it comes up (both inside the cut: the device is down in between).
        ``last_call`` holds the times before and after the change, which bound when it took
        effect."""
        if f.loss or f.delay:
            raise NetlabError("a veth link only cuts (loss and delay need netem or the bridge)")
        t = time.time_ns()
        if f.cut and not self.faults.cut:
            self.node.ip("link", "set", DEV, "down")
            self.last_call = (t, time.time_ns())
            return self.last_call[1]
        if not f.cut and self.faults.cut:
            # One `ip -batch`: up, then the multicast route and the permanent neighbour, which
            # went with the device (the kernel brings the subnet route back with the address).
            batch = (
                f"link set {DEV} up\nroute replace 224.0.0.0/4 dev {DEV}\n"
                f"neigh replace {PEER_IP} lladdr {self._peer_mac} dev {DEV} nud permanent\n"
            )
            subprocess.run(
                ["ip", "-n", self.node.name, "-batch", "-"],
                input=batch.encode(),
                check=True,
                capture_output=True,
                timeout=10,
            )
            self.last_call = (t, time.time_ns())
            return t
        self.last_call = (t, t)
        return t

    def stats(self) -> dict[str, dict[str, int]]:
        """Frames each host's link device sent (the link itself drops nothing)."""
        out = {}
        for direction, ns in ((NODE_TO_PEER, self.node), (PEER_TO_NODE, self.peer)):
            st = ns.ip_json("-s", "link", "show", DEV)[0]["stats64"]
            out[direction] = {"forwarded": int(st["tx"]["packets"]), "dropped": 0}
        return out


class BridgeLink(Link):
    """node —veth— wire —veth— peer. The wire namespace runs :func:`wire_main`, a user-space
    forwarder that applies the faults; the test drives it over its stdin/stdout (JSON lines)."""

    kind = "bridge"

    def __init__(self, tag: str, seed: int = 0, log_dir: Path | None = None):
        super().__init__(tag)
        self.wire: subprocess.Popen | None = None
        try:
            self.node, self.mid, self.peer = self._netns("n"), self._netns("w"), self._netns("p")
            for ns, end in ((self.node, "wn"), (self.peer, "wp")):
                ns.ip(
                    "link", "add", DEV, "type", "veth", "peer", "name", end, "netns", self.mid.name
                )
                self.mid.ip("link", "set", end, "up")
            _host_side(self.node, NODE_IP)
            _host_side(self.peer, PEER_IP)
            _static_neighbours(self.node, self.peer)
            # The forwarder copies frames as they are: a checksum left to the (virtual) NIC
            # would arrive unfinished. The hosts compute theirs in software.
            for ns in (self.node, self.peer):
                _run(
                    *ns.exec_prefix(private_shm=False), sys.executable, str(HERE), "no-offload", DEV
                )
            # Closed once the forwarder has it (below).
            err = open(log_dir / f"wire-{tag}.stderr", "wb") if log_dir else subprocess.DEVNULL  # noqa: SIM115
            self.wire = subprocess.Popen(
                [
                    *self.mid.exec_prefix(private_shm=False),
                    sys.executable,
                    str(HERE),
                    "wire",
                    "--node-side",
                    "wn",
                    "--peer-side",
                    "wp",
                    "--seed",
                    str(seed),
                ],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=err,
            )
            if err is not subprocess.DEVNULL:
                err.close()
            hello = self._read(timeout=10.0)
            if not hello.get("ready"):
                raise NetlabError(f"wire did not start: {hello}")
        except BaseException:
            self.close()
            raise

    def _read(self, timeout: float) -> dict[str, Any]:
        assert self.wire and self.wire.stdout
        r, _, _ = select.select([self.wire.stdout], [], [], timeout)
        line = self.wire.stdout.readline() if r else b""
        if not line:
            rc = self.wire.poll()
            raise NetlabError(f"no answer from the wire process (exit code {rc})")
        return json.loads(line)

    def _call(self, **req: Any) -> dict[str, Any]:
        assert self.wire and self.wire.stdin
        self.wire.stdin.write((json.dumps(req) + "\n").encode())
        self.wire.stdin.flush()
        rep = self._read(timeout=5.0)
        if not rep.get("ok"):
            raise NetlabError(f"wire refused {req}: {rep}")
        return rep

    def _apply(self, f: Faults) -> int:
        return int(self._call(op="set", loss=f.loss, delay=f.delay, cut=f.cut)["wall_ns"])

    def stats(self) -> dict[str, dict[str, int]]:
        s = self._call(op="stats")["stats"]
        return {NODE_TO_PEER: s["a2b"], PEER_TO_NODE: s["b2a"]}

    def kernel_drops(self) -> dict[str, int]:
        out = super().kernel_drops()
        out["wire dev_drops"] = 0
        for end in ("wn", "wp"):
            st = self.mid.ip_json("-s", "link", "show", end)[0]["stats64"]
            out["wire dev_drops"] += int(st["tx"]["dropped"]) + int(st["rx"]["dropped"])
        return out

    def close(self) -> None:
        if self.wire is not None and self.wire.poll() is None:
            try:
                self._call(op="quit")
                self.wire.wait(3)
            except Exception:  # noqa: BLE001 (it did not quit: kill it)
                self.wire.kill()
                self.wire.wait(3)
        self.wire = None
        super().close()


_netem: bool | None = None


def netem_available() -> bool:
    """Whether the kernel takes a netem qdisc (probed once, on a veth in a scratch namespace)."""
    global _netem
    if _netem is None:
        require_private_namespaces()
        _private_netns_dir()
        ns = Netns(f"ql{os.getpid()}probe")
        try:
            ns.ip("link", "add", "pa", "type", "veth", "peer", "name", "pb")
            res = subprocess.run(
                ["tc", "-n", ns.name, "qdisc", "add", "dev", "pa", "root", "netem", "delay", "1ms"],
                capture_output=True,
                text=True,
                timeout=10,
            )
            _netem = res.returncode == 0
        finally:
            ns.delete()
    return _netem


_links = 0


class Lan:
    """``n`` hosts on one Ethernet segment: a hub namespace holds a Linux bridge, each host
    (``10.78.0.<i+1>/24`` on ``lnk0``, multicast routed there) hangs off it by a veth pair. No
    faults: a LAN for multi-host runs (a fleet over several nodes). Close it (or use it as a
    context manager)."""

    SUBNET = "10.78.0"

    def __init__(self, n: int):
        global _links
        require_private_namespaces()
        _private_netns_dir()
        _links += 1
        tag = f"{os.getpid()}{chr(ord('a') + _links % 26)}"
        self._namespaces: list[Netns] = []
        try:
            self.hub = self._add(Netns(f"ql{tag}hub"))
            self.hub.ip("link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
            self.hub.ip("link", "set", "br0", "up")
            self.hosts: list[Netns] = []
            for i in range(n):
                host = self._add(Netns(f"ql{tag}h{i}"))
                self.hub.ip(
                    "link", "add", f"v{i}", "type", "veth", "peer", "name", DEV, "netns", host.name
                )
                self.hub.ip("link", "set", f"v{i}", "master", "br0")
                self.hub.ip("link", "set", f"v{i}", "up")
                _host_side(host, self.address(i))
                self.hosts.append(host)
        except BaseException:
            self.close()
            raise

    def _add(self, ns: Netns) -> Netns:
        self._namespaces.append(ns)
        return ns

    def address(self, i: int) -> str:
        return f"{self.SUBNET}.{i + 1}"

    def exec(self, i: int) -> list[str]:
        """Command prefix: run on host ``i`` (own /dev/shm)."""
        return self.hosts[i].exec_prefix()

    def close(self) -> None:
        for ns in reversed(self._namespaces):
            ns.delete()
        self._namespaces.clear()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_link(kind: str | None = None, seed: int = 0, log_dir: Path | None = None) -> Link:
    """A new link: ``kind`` ``"netem"``, ``"bridge"`` or ``"veth"`` (cuts only), by default ``$QUADSIM_NETLAB_LINK`` or
    netem where the kernel has it, else the bridge. Close it (or use it as a context manager)."""
    global _links
    require_private_namespaces()
    _private_netns_dir()
    kind = (
        kind
        or os.environ.get("QUADSIM_NETLAB_LINK")
        or ("netem" if netem_available() else "bridge")
    )
    _links += 1
    tag = f"{os.getpid()}{chr(ord('a') + _links % 26)}"
    if kind == "netem":
        return NetemLink(tag)
    if kind == "bridge":
        return BridgeLink(tag, seed=seed, log_dir=log_dir)
    if kind == "veth":
        return VethLink(tag)
    raise NetlabError(f"unknown link kind {kind!r} (netem, bridge or veth)")


# --------------------------------------------------------------------------------------------
# The wire: a user-space L2 forwarder with faults (runs in the middle namespace)
# --------------------------------------------------------------------------------------------

ETH_P_ALL = 0x0003
SOL_PACKET = 263
PACKET_ADD_MEMBERSHIP = 1
PACKET_MR_PROMISC = 1
PACKET_STATISTICS = 6
PACKET_IGNORE_OUTGOING = 23
PACKET_OUTGOING = 4


def _packet_socket(ifname: str) -> socket.socket:
    """A raw AF_PACKET socket on ``ifname``: every frame, promiscuous, non-blocking, big buffers,
    our own transmissions not looped back (where the kernel can)."""
    s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, 0)  # receives nothing until bound
    for opt, force in ((socket.SO_RCVBUF, 33), (socket.SO_SNDBUF, 32)):  # SO_*BUFFORCE
        try:
            s.setsockopt(socket.SOL_SOCKET, force, 8 << 20)
        except OSError:
            s.setsockopt(socket.SOL_SOCKET, opt, 8 << 20)
    s.bind((ifname, ETH_P_ALL))
    ifindex = socket.if_nametoindex(ifname)
    s.setsockopt(
        SOL_PACKET, PACKET_ADD_MEMBERSHIP, struct.pack("iHH8s", ifindex, PACKET_MR_PROMISC, 0, b"")
    )
    try:
        s.setsockopt(SOL_PACKET, PACKET_IGNORE_OUTGOING, 1)
    except OSError:
        pass  # older kernel: the pkttype check below does it
    s.setblocking(False)
    return s


class _Direction:
    """One direction of the wire: faults, the delay line, counters."""

    def __init__(self, rx: socket.socket, tx: socket.socket, seed: int):
        self.rx, self.tx = rx, tx
        self.rng = random.Random(seed)
        self.loss, self.delay, self.cut = 0.0, 0.0, False
        self.line: deque[tuple[float, bytes]] = deque()  # (due, frame), due non-decreasing
        self.c = dict.fromkeys(
            (
                "frames",
                "forwarded",
                "dropped",
                "lost",
                "cut",
                "send_errors",
                "bytes",
                "kernel_drops",
                "max_queue",
                "max_late_us",
            ),
            0,
        )

    def set(self, loss: float, delay: float, cut: bool) -> None:
        self.loss, self.delay, self.cut = loss, delay, cut
        if cut:  # a cut cable loses what is on it
            n = len(self.line)
            self.c["cut"] += n
            self.c["dropped"] += n
            self.line.clear()

    def _send(self, frame: bytes) -> None:
        try:
            self.tx.send(frame)
            self.c["forwarded"] += 1
            self.c["bytes"] += len(frame)
        except OSError:
            self.c["send_errors"] += 1
            self.c["dropped"] += 1

    def drain(self, now: float) -> None:
        c = self.c
        for _ in range(512):
            try:
                frame, addr = self.rx.recvfrom(65536)
            except BlockingIOError:
                return
            if addr[2] == PACKET_OUTGOING:
                continue
            c["frames"] += 1
            if self.cut:
                c["cut"] += 1
                c["dropped"] += 1
            elif self.loss and self.rng.random() < self.loss:
                c["lost"] += 1
                c["dropped"] += 1
            elif self.delay > 0.0 or self.line:
                self.line.append((now + self.delay, frame))
                c["max_queue"] = max(c["max_queue"], len(self.line))
            else:
                self._send(frame)

    def release(self, now: float) -> float | None:
        """Sends what is due; returns when the next frame is due (None: line empty)."""
        line = self.line
        while line and line[0][0] <= now:
            due, frame = line.popleft()
            late = int((now - due) * 1e6)
            self.c["max_late_us"] = max(self.c["max_late_us"], late)
            self._send(frame)
        return line[0][0] if line else None

    def stats(self) -> dict[str, int]:
        try:
            _, drops = struct.unpack("II", self.rx.getsockopt(SOL_PACKET, PACKET_STATISTICS, 8))
            self.c["kernel_drops"] += drops  # the kernel resets its counters on each read
        except OSError:
            pass
        return dict(self.c, queued=len(self.line))


def wire_main(node_side: str, peer_side: str, seed: int) -> None:
    """Forwards every frame between the two devices, applying each direction's faults;
    commands on stdin, one JSON object a line, answered on stdout:
    ``{"op": "set", "loss": 0.1, "delay": 0.02, "cut": false}`` (optional ``"dir"``: ``a2b``
    (node→peer), ``b2a`` or ``both``) → ``{"ok": true, "wall_ns": ...}``; ``{"op": "stats"}``;
    ``{"op": "quit"}``."""
    sa, sb = _packet_socket(node_side), _packet_socket(peer_side)
    dirs = {"a2b": _Direction(sa, sb, seed), "b2a": _Direction(sb, sa, seed + 1)}
    by_fd = {sa.fileno(): dirs["a2b"], sb.fileno(): dirs["b2a"]}
    ctl = sys.stdin.fileno()
    os.set_blocking(ctl, False)
    ep = select.epoll()
    for fd in (*by_fd, ctl):
        ep.register(fd, select.EPOLLIN)
    pending = b""

    def reply(obj: dict[str, Any]) -> None:
        os.write(1, (json.dumps(obj) + "\n").encode())

    def handle(req: dict[str, Any]) -> bool:
        op = req.get("op")
        if op == "set":
            which = req.get("dir", "both")
            for name in ("a2b", "b2a") if which == "both" else (which,):
                dirs[name].set(
                    float(req.get("loss", 0.0)),
                    float(req.get("delay", 0.0)),
                    bool(req.get("cut", False)),
                )
            reply({"ok": True, "wall_ns": time.time_ns()})
        elif op == "stats":
            reply({"ok": True, "stats": {k: d.stats() for k, d in dirs.items()}})
        elif op == "quit":
            reply({"ok": True, "stats": {k: d.stats() for k, d in dirs.items()}})
            return False
        else:
            reply({"ok": False, "error": f"unknown op {op!r}"})
        return True

    reply({"ready": True, "pid": os.getpid()})
    running = True
    next_due: float | None = None
    while running:
        timeout = -1.0 if next_due is None else max(0.0, next_due - time.monotonic())
        events = ep.poll(timeout)
        now = time.monotonic()
        for fd, _ in events:
            d = by_fd.get(fd)
            if d is not None:
                d.drain(now)
                continue
            try:
                chunk = os.read(ctl, 65536)
            except BlockingIOError:
                continue
            if not chunk:  # the test went away
                running = False
                break
            pending += chunk
            while b"\n" in pending:
                line, pending = pending.split(b"\n", 1)
                if line.strip() and not handle(json.loads(line)):
                    running = False
        now = time.monotonic()
        dues = [due for d in dirs.values() if (due := d.release(now)) is not None]
        next_due = min(dues) if dues else None


# --------------------------------------------------------------------------------------------
# Helpers run on a host
# --------------------------------------------------------------------------------------------

SIOCETHTOOL = 0x8946
ETHTOOL_GTXCSUM = 0x16
ETHTOOL_STXCSUM = 0x17


def _ethtool_value(dev: str, cmd: int, value: int = 0) -> int:
    """One ``struct ethtool_value`` ioctl on ``dev``; returns its data field."""
    buf = array.array("I", [cmd, value])
    ifr = struct.pack("16sP", dev.encode(), buf.buffer_info()[0]).ljust(40, b"\0")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        fcntl.ioctl(s.fileno(), SIOCETHTOOL, ifr)
    return buf[1]


def no_offload_main(dev: str) -> None:
    """Turns TX checksum offload off on ``dev`` (what ``ethtool -K DEV tx off`` does; the kernel
    drops the offloads that depend on it) and checks that it is off."""
    _ethtool_value(dev, ETHTOOL_STXCSUM, 0)
    if _ethtool_value(dev, ETHTOOL_GTXCSUM) != 0:
        raise SystemExit(f"tx checksum offload still on for {dev}")


CLONE_NEWNET = 0x40000000


def _setns(name: str) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    fd = os.open(f"{NETNS_DIR}/{name}", os.O_RDONLY)
    try:
        if libc.setns(fd, CLONE_NEWNET) != 0:
            raise OSError(ctypes.get_errno(), f"setns({name})")
    finally:
        os.close(fd)


def probe_main(node_ns: str, peer_ns: str, count: int, rate: float, port: int) -> None:
    """Sends ``count`` UDP datagrams each way between the hosts at ``rate`` per second (each
    carries its send time), waits 0.3 s for stragglers and prints, per direction, how many
    arrived and their one-way delay (p50, max, ms). One process holds a socket on each host
    (a socket stays in the namespace it was made in), so both ends read the same clock."""
    _setns(node_ns)
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    a.bind((NODE_IP, port))
    _setns(peer_ns)
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b.bind((PEER_IP, port))
    got: dict[str, list[float]] = {NODE_TO_PEER: [], PEER_TO_NODE: []}
    seen: dict[str, set[int]] = {NODE_TO_PEER: set(), PEER_TO_NODE: set()}
    rx = {a.fileno(): (a, PEER_TO_NODE), b.fileno(): (b, NODE_TO_PEER)}

    def receive(timeout: float) -> None:
        r, _, _ = select.select(list(rx), [], [], timeout)
        for fd in r:
            s, direction = rx[fd]
            while True:
                try:
                    data = s.recv(64, socket.MSG_DONTWAIT)
                except BlockingIOError:
                    break
                i, t = struct.unpack("!Qq", data[:16])
                seen[direction].add(i)
                got[direction].append((time.time_ns() - t) * 1e-6)

    t0 = time.monotonic()
    for i in range(count):
        pad = b"\0" * 48
        a.sendto(struct.pack("!Qq", i, time.time_ns()) + pad, (PEER_IP, port))
        b.sendto(struct.pack("!Qq", i, time.time_ns()) + pad, (NODE_IP, port))
        while True:
            left = t0 + (i + 1) / rate - time.monotonic()
            if left <= 0:
                break
            receive(left)
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        receive(end - time.monotonic())
    out = {}
    for direction, d in got.items():
        d.sort()
        out[direction] = {
            "sent": count,
            "received": len(seen[direction]),
            "p50_ms": d[len(d) // 2] if d else None,
            "max_ms": d[-1] if d else None,
        }
    print(json.dumps(out))


def probe(link: Link, count: int = 1000, rate: float = 1000.0, port: int = 7777) -> dict:
    """Runs :func:`probe_main` over ``link``; returns its figures per direction."""
    out = _run(
        sys.executable,
        str(HERE),
        "probe",
        link.node.name,
        link.peer.name,
        str(count),
        str(rate),
        str(port),
        timeout=30 + count / rate,
    )
    return json.loads(out)


def main(argv: list[str]) -> None:
    cmd, args = argv[0], argv[1:]
    if cmd == "wire":
        opts = dict(zip(args[::2], args[1::2], strict=True))
        wire_main(opts["--node-side"], opts["--peer-side"], int(opts.get("--seed", "0")))
    elif cmd == "no-offload":
        no_offload_main(args[0])
    elif cmd == "probe":
        probe_main(args[0], args[1], int(args[2]), float(args[3]), int(args[4]))
    else:
        raise SystemExit(f"netlab: unknown command {cmd!r} (wire, no-offload, probe)")


if __name__ == "__main__":
    main(sys.argv[1:])
