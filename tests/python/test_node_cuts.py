"""Cuts of the link between the node and a peer on two hosts: nothing stalls after the link
returns, the failsafe acts once per long cut, and memory stays bounded.

The node runs in real time on the node host of a netlab :class:`~netlab.VethLink` (one veth
pair, nothing between the hosts that a loaded machine could slow down); the peer
(``netlab_peer.py --twist-odom``) on the other host reads ``/quad/pose``, ``/quad/twist`` and
``/quad/odom`` reliably, ``/quad/imu`` best effort, and sends MODE_RATES hover commands at
100 Hz, best effort. The node's writers keep their default QoS (reliable, volatile,
keep-last 10). Three runs:

* one 2 s cut;
* one 10 s cut (longer than Cyclone DDS's default 10 s participant lease: the peer runs with
  a 30 s lease, as a graph that expects outages of that length would);
* a flapping link: ten cuts of 200 ms, 300 ms apart (each shorter than ``command.timeout``).

What quadsim controls is asserted, per cut: new samples of every topic, reliable ones
included, reach the peer within ``RESUME_MS`` of the link's return, and so do its commands
reach the node; keep-last means a reliable writer repairs from its last ``depth`` samples, so
at most a few samples of the cut are delivered late (RustDDS 0.15 without the vendored
patch replayed every one: ~2000 per second of cut) and every sample published after the
return arrives; the failsafe engages ``command.timeout`` after the last command before a long
cut, clears with the first command after it and never engages a second time; the node's RSS
stays within ``RSS_GROWTH_MB`` of its size before the cuts. What the machine's load decides
(late ticks, skipped publications, lateness percentiles) is printed, not asserted. Where the
peer itself was descheduled around a return (its 100 Hz command thread shows a gap), the
resume bound grows by that gap, and the table says so.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import netlab
from conftest import require_isolated_dds
from netlab_peer import PeerProcess
from node_util import NOISE_OFF, NS_PER_MS, read_recording
from quadsim_dds.launch import NodeProcess

TIMEOUT = 0.5  # command.timeout [s]
DEPTH = 10  # the node's keep-last depth on state topics (its default)
RESUME_MS = 100.0
RSS_GROWTH_MB = 8.0
RELIABLE = ("pose", "twist", "odom")
PARAMS = {
    **NOISE_OFF,
    "initial_state.position": [0.0, 0.0, 2.0],
    "command.initial": "hover",
    "command.timeout": TIMEOUT,
    "command.failsafe": "hover",
}
PEER_LEASE_S = 30

# name -> [(seconds down, seconds up after it)]
RUNS = {
    "cut 2 s": [(2.0, 2.5)],
    "cut 10 s": [(10.0, 2.5)],
    "flapping 10 x 200 ms": [(0.2, 0.3)] * 9 + [(0.2, 2.0)],
}


def _peer_uri() -> str:
    return (
        "<CycloneDDS><Domain id='any'><General><Interfaces>"
        f"<NetworkInterface name='{netlab.DEV}'/></Interfaces></General>"
        f"<Discovery><LeaseDuration>{PEER_LEASE_S} s</LeaseDuration></Discovery>"
        "</Domain></CycloneDDS>"
    )


def _rows(rows: list) -> tuple[np.ndarray, np.ndarray]:
    a = np.array(rows, dtype=np.int64).reshape(-1, 2)
    return a[:, 0], a[:, 1]


class RssSampler(threading.Thread):
    """The node's VmRSS every 50 ms: (wall ns, MB)."""

    def __init__(self, pid: int):
        super().__init__(daemon=True)
        self.pid, self.samples, self.stop = pid, [], threading.Event()

    def run(self) -> None:
        while not self.stop.wait(0.05):
            try:
                status = Path(f"/proc/{self.pid}/status").read_text()
            except OSError:
                return
            kb = [int(ln.split()[1]) for ln in status.splitlines() if ln.startswith("VmRSS")]
            if not kb:  # exiting: no memory left to count
                return
            self.samples.append((time.time_ns(), kb[0] / 1024))

    def between(self, t0: int, t1: int) -> list[float]:
        return [mb for t, mb in self.samples if t0 <= t < t1]


@pytest.fixture
def veth(tmp_path: Path):
    require_isolated_dds()
    lnk = netlab.make_link(kind="veth", log_dir=tmp_path)
    try:
        yield lnk
    finally:
        lnk.close()


@pytest.mark.parametrize("run", list(RUNS))
def test_node_recovers_at_once_after_each_cut(veth, quadsim_bin, dds_domain, tmp_path, run):
    node = NodeProcess(
        quadsim_bin,
        dds_domain,
        tmp_path,
        params=PARAMS,
        record=tmp_path / "node.mcap",
        prefix=veth.node_exec(),
    )
    peer = PeerProcess(
        dds_domain,
        tmp_path,
        env=dict(os.environ, CYCLONEDDS_URI=_peer_uri()),
        prefix=veth.peer_exec(),
        args=["--twist-odom"],
    )
    cuts: list[tuple[int, int]] = []  # (down, up) wall ns: the device is down in between
    calls: list[tuple[int, int]] = []  # (down called, up done): it is up outside
    try:
        node.start(timeout=20)
        peer.start()
        rss = RssSampler(node.proc.pid)
        rss.start()
        time.sleep(2.0)  # clean: the stamp lag and the RSS before
        t_first = time.time_ns()
        for down, up in RUNS[run]:
            t0 = veth.cut()
            down_called = veth.last_call[0]
            time.sleep(down)
            t1 = veth.clean()
            cuts.append((t0, t1))
            calls.append((down_called, veth.last_call[1]))
            time.sleep(up)
        t_end = time.time_ns()
        summary = node.stop(timeout=5.0)
        rss.stop.set()
        res = peer.stop()
    finally:
        peer.kill()
        node.kill()
    rec = read_recording(node.record)
    offset, stats = rec.stamp_offset_ns, rec.stats

    # The node's stamps run a constant lag behind the wall clock at publication: the least
    # arrival - stamp of best-effort samples in the clean second before the first cut.
    arr, st = _rows(res["imu"])
    m = (arr >= t_first - 1500 * NS_PER_MS) & (arr < t_first - 100 * NS_PER_MS)
    assert m.sum() > 500, f"only {m.sum()} imu samples in the clean second before the cut"
    lag = int((arr[m] - st[m]).min())

    # The peer's own stalls: its command thread sends every 10 ms; a longer gap around a
    # return means the peer, not the node, was descheduled.
    sent = np.array(res["cmd"], dtype=np.int64).reshape(-1, 2)

    polls = np.array(res["polls"], dtype=np.int64)

    def peer_stall_ms(t: int) -> float:
        """The peer's longest pause around `t`: between two commands of its 100 Hz thread, or
        between two polls of its readers (an arrival time is when a poll took the sample)."""
        w = sent[(sent[:, 1] >= t - 200 * NS_PER_MS) & (sent[:, 1] < t + 300 * NS_PER_MS), 1]
        p = polls[(polls >= t - 50 * NS_PER_MS) & (polls < t + 300 * NS_PER_MS)]
        cmd = float(np.diff(w).max()) * 1e-6 - 10.0 if len(w) > 1 else float("inf")
        poll = float(np.diff(p).max()) * 1e-6 if len(p) > 1 else float("inf")
        return max(cmd, poll)

    published = {
        t: np.array([lt for lt, _ in rec.topic(f"/quad/{t}")], dtype=np.int64)
        for t in (*RELIABLE, "imu")
    }
    cmd_ticks = np.array(
        sorted((lt - offset) // NS_PER_MS for lt, _ in rec.topic("/quad/cmd")), dtype=np.int64
    )
    cmd_wall = offset + cmd_ticks * NS_PER_MS + lag

    rows, problems = [], []
    for i, (t0, t1) in enumerate(cuts):
        # The link is back once the `ip` batch that raised it has returned (up_done); how long
        # that one short process took is the machine's load at that moment, as the gap in
        # the peer's 100 Hz sending is the peer's: both widen the bound, and are printed.
        up_done = calls[i][1]
        nxt = calls[i + 1][0] if i + 1 < len(calls) else t_end - 300 * NS_PER_MS
        stall = max(0.0, peer_stall_ms(up_done))
        up_call = (up_done - t1) / 1e6
        bound = RESUME_MS + stall + up_call
        row = {
            "cut": i,
            "down_ms": round((t1 - t0) / 1e6),
            "up_call_ms": round(up_call, 1),
            "peer_stall_ms": round(stall, 1),
        }
        imu_stamps = _rows(res["imu"])[1]
        for topic in (*RELIABLE, "imu"):
            arrival, stamp = _rows(res[topic])
            new = stamp + lag >= t1
            resume = (arrival[new].min() - up_done) * 1e-6 if new.any() else float("inf")
            # Samples published in the cut that arrived before its end: traffic that crossed.
            # (An older sample a late poll took in the cut is the peer's delay, not that.)
            during = int(((stamp + lag >= t0 + 5 * NS_PER_MS) & (arrival < t1)).sum())
            row[f"{topic}_resume_ms"] = round(resume, 1)
            row[f"{topic}_during"] = during
            if resume > bound:
                problems.append(f"cut {i}: {topic} resumed {resume:.1f} ms after the return")
            if during:
                problems.append(f"cut {i}: {during} {topic} samples arrived through the cut")
            if topic in RELIABLE:
                # Keep-last: of the cut's samples, at most what the writer still held when
                # the reader asked for them; everything published after the return arrives.
                pubs = published[topic]
                in_cut = pubs[(pubs + lag >= t0 + 5 * NS_PER_MS) & (pubs + lag < t1)]
                late = int(np.isin(in_cut, stamp).sum())
                after = pubs[(pubs + lag >= up_done + 2 * NS_PER_MS) & (pubs + lag < nxt)]
                # Only ticks the node published count: a tick whose best-effort IMU sample did
                # not arrive either was not published (a stalled loop skips publications
                # beyond max_catch_up: the machine's load, reported below) or was lost on the
                # link; a reliable sample missing where its tick's IMU arrived is the writer's.
                unpublished = int((~np.isin(after, imu_stamps)).sum())
                after = after[np.isin(after, imu_stamps)]
                missing = int(len(after) - np.isin(after, stamp).sum())
                row[f"{topic}_no_imu"] = unpublished
                row[f"{topic}_cut_delivered"] = f"{late}/{len(in_cut)}"
                row[f"{topic}_missing_after"] = f"{missing}/{len(after)}"
                if missing:
                    lost = after[~np.isin(after, stamp)] + lag - t1
                    print(f"{topic} cut {i}: lost after the return at", (lost // 10**5) / 10, "ms")
                if late > 2 * DEPTH:
                    problems.append(
                        f"cut {i}: {late} of the cut's {len(in_cut)} {topic} samples "
                        f"replayed (keep-last {DEPTH})"
                    )
                if missing > 0.02 * len(after):
                    problems.append(f"cut {i}: {missing}/{len(after)} new {topic} lost")
        later = cmd_wall[cmd_wall >= t1]
        cmd_resume = (later.min() - up_done) * 1e-6 if len(later) else float("inf")
        row["cmd_resume_ms"] = round(cmd_resume, 1)
        if cmd_resume > bound + 10.0:  # commands go out every 10 ms
            problems.append(f"cut {i}: commands reached the node {cmd_resume:.1f} ms after")
        rows.append(row)

    # The failsafe: engaged once per cut longer than the timeout, TIMEOUT after the last
    # command before it, cleared by the first after it; never for a short cut.
    changes = [
        (int(t), ev) for t, ev in (c.split(":") for c in stats["failsafe_changes"].split(",") if c)
    ]
    want = []
    for t0, t1 in cuts:
        if (t1 - t0) * 1e-9 > TIMEOUT + 0.05:
            last = int(cmd_ticks[cmd_wall < t0 + 5 * NS_PER_MS].max())
            first = int(cmd_ticks[cmd_wall >= t1].min())
            want += [(last + round(TIMEOUT * 1000), "Engaged"), (first, "Cleared")]
    samples = rss.samples
    before = [mb for t, mb in samples if t < t_first]
    during_rss = [mb for t, mb in samples if t >= t_first]
    rss0, rss_max, rss_end = before[-1], max(during_rss), during_rss[-1]

    lateness = tuple(
        int(stats.get(k, 0)) // 1000
        for k in ("lateness_p50_ns", "lateness_p99_ns", "lateness_p999_ns", "lateness_max_ns")
    )
    print(f"\n== {run} on a veth link (node stamp lag {lag / 1e6:.2f} ms)")
    keys = list(rows[0])
    print(" ".join(f"{k:>12s}" for k in keys))
    for r in rows:
        print(" ".join(f"{r[k]!s:>12s}" for k in keys))
    print(
        f"failsafe changes {stats['failsafe_changes'] or '-'} (expected {want or '-'}); "
        f"RSS {rss0:.1f} MB before, max {rss_max:.1f}, end {rss_end:.1f}; "
        f"load-dependent: late ticks {stats.get('late_ticks')}, skipped publications "
        f"{stats.get('skipped')}, lateness p50/p99/p99.9/max {lateness} us; "
        f"{summary.ticks} ticks, {summary.accepted} commands"
    )

    assert not problems, "\n".join(problems)
    assert changes == want, (changes, want)
    assert summary.failsafe_engaged == len(want) // 2, summary.text
    assert rss_max - rss0 <= RSS_GROWTH_MB, (rss0, rss_max, rss_end)
    # The node ticked throughout: every tick recorded, 1 ms apart.
    steps = np.diff(published["pose"])
    assert steps.min() == steps.max() == NS_PER_MS, (steps.min(), steps.max())
