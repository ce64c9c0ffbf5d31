"""Two hosts with network faults: the node in one network namespace, a Cyclone DDS peer in
another, joined by a netlab link (tests/python/netlab.py: tc netem where the kernel has it,
else a user-space L2 forwarder in a third namespace that applies the same faults per frame).

One real-time run goes through five phases while the peer (tests/python/netlab_peer.py)
streams MODE_RATES hover commands at 100 Hz and reads /quad/pose (reliable) and /quad/imu
(best effort):

    clean 3 s -> loss 10 % + delay 20 ms, both directions, 5 s -> clean 2 s -> cut 2 s -> clean 3 s

and shows, with the figures printed (``pytest -s``): the node ticks on, 1 ms apart, whatever
the link does; the reliable reader gets everything, late (the delay, plus head-of-line
blocking behind each repair), and catches up after the loss and after the cut; the
best-effort reader loses about the link's loss with the delay added, gets nothing through the
cut and resumes at once; the failsafe engages ``command.timeout`` after the last command that
crossed before the cut and clears with the first one after it; the node exits 0.

QoS, chosen on purpose. The node's writers keep their defaults (reliable, volatile, keep-last
10) but for ``/quad/pose``, which this test gives keep-last 100 (``qos.pose.depth``): a
keep-last writer repairs only from the samples it still holds, and at 1 kHz ten of them last
10 ms, less than this link's 40 ms round trip; 100 last 100 ms, enough to repair every loss
of the lossy phase but a repeated one. After the cut the writer holds its last 100 samples,
so the reader gets at most those of the cut (and a GAP for the rest) and then new samples at
once: RustDDS 0.15 without the vendored patch (``vendor/rustdds/QUADSIM_PATCH.md``) kept every
unacknowledged sample and replayed the whole cut first, stalling the node's DDS side for up
to 1.4 s in both directions. The peer's reliable reader is keep-last 5000, so that no loss
can be the reader cache's own; its best-effort reader keeps 1000, so that a busy poll thread
loses nothing either.

What is asserted is what the node controls: it ticks on; new samples of both topics reach
the peer within ``RESUME_MS`` of the link's return and so do the peer's commands reach the
node (plus the forwarder's own worst lateness and any stall of the peer process, both
measured and printed); the failsafe engages once; the reliable stream is whole within its
depth. Figures that the machine's load decides (skipped publications in VM stalls, late
ticks, best-effort bursts, latency percentiles) are printed and bounded only loosely. The
cut-only checks on a plain veth link, without the forwarder, are in test_node_cuts.py.

Times: the peer stamps arrivals with the wall clock; the node stamps samples with its own
(``stamp_offset_ns`` + tick), which can run a constant lag behind the wall clock (20-55 ms
while the offset was read before the DDS participant and the recorder started; ~1 ms once it
is read on the loop thread). The test measures that lag from the clean phase (least arrival -
stamp), reports it, and gives latency from publication (stamp + lag).

Best-effort losses are split into isolated ones (the link's: it drops frames independently)
and runs of BURST or more consecutive samples (a stall: the node's RustDDS event loop sending
late, so that the imu writer's keep-last 10 history lets samples go before they are sent;
measured right after the lossy phase and the cut, while the pose writer repairs at full
speed, and on a loaded machine).
"""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

import netlab
from conftest import require_isolated_dds
from netlab_peer import PeerProcess
from node_util import NOISE_OFF, NS_PER_MS, diag_values, read_recording
from quadsim_dds.launch import NodeProcess

LOSS, DELAY = 0.10, 0.020
CMD_RATE = 100.0  # Hz
BURST = 5  # consecutive missing samples: a stall, not the link's independent losses
TIMEOUT = 0.5  # command.timeout [s]
POSE_DEPTH = 100  # qos.pose.depth: 100 ms of history at 1 kHz, > the link's round trip
RESUME_MS = 100.0
PARAMS = {
    **NOISE_OFF,
    "qos.pose.depth": POSE_DEPTH,
    "initial_state.position": [0.0, 0.0, 2.0],
    "command.initial": "hover",
    "command.timeout": TIMEOUT,
    "command.failsafe": "hover",
}
# (name, seconds, faults)
PHASES = (
    ("clean", 3.0, {}),
    ("loss+delay", 5.0, {"loss": LOSS, "delay": DELAY}),
    ("clean 2", 2.0, {}),
    ("cut", 2.0, {"cut": True}),
    ("after cut", 3.0, {}),
)


@pytest.fixture
def link(tmp_path: Path):
    require_isolated_dds()
    lnk = netlab.make_link(seed=20251213, log_dir=tmp_path)
    try:
        yield lnk
    finally:
        lnk.close()


# --------------------------------------------------------------------------------------------
# The link alone
# --------------------------------------------------------------------------------------------


def test_netlab_link_loses_delays_and_cuts(link):
    """UDP probes both ways (one process, a socket on each host, one clock): clean passes
    everything, 10 % loss + 20 ms loses about 10 % and adds 20 ms, the cut passes nothing."""
    # Each host has its own /dev/shm: no shared-memory transport can go around the link.
    subprocess.run([*link.node_exec(), "touch", "/dev/shm/netlab-node"], check=True)
    seen = subprocess.run(
        [*link.peer_exec(), "ls", "-A", "/dev/shm"], capture_output=True, text=True, check=True
    ).stdout.split()
    assert seen == [] and not Path("/dev/shm/netlab-node").exists(), seen
    rows = []
    for name, faults, count in (
        ("clean", {}, 500),
        ("loss+delay", {"loss": LOSS, "delay": DELAY}, 3000),
        ("cut", {"cut": True}, 500),
        ("clean again", {}, 500),
    ):
        link.set_faults(**faults)
        r = netlab.probe(link, count=count, rate=2000.0)
        rows.append((name, r))
    print(f"\nnetlab {link.kind} link, UDP probe at 2000/s each way:")
    for name, r in rows:
        for d, v in r.items():
            p50 = f"{v['p50_ms']:.2f}" if v["p50_ms"] is not None else "-"
            print(f"  {name:12s} {d:11s} {v['received']:5d}/{v['sent']:<5d} p50 {p50} ms")
    print("  link counters:", json.dumps(link.stats()))
    got = dict(rows)
    for d in (netlab.NODE_TO_PEER, netlab.PEER_TO_NODE):
        for name in ("clean", "clean again"):
            v = got[name][d]
            assert v["received"] >= 0.99 * v["sent"], (name, d, v)
            assert v["p50_ms"] < 5.0, (name, d, v)
        v = got["loss+delay"][d]
        loss = 1 - v["received"] / v["sent"]
        assert 0.07 <= loss <= 0.13, (d, loss, v)  # binomial sd 0.55 % at n = 3000
        assert 19.5 <= v["p50_ms"] <= 30.0, (d, v)
        assert got["cut"][d]["received"] == 0, got["cut"]


# --------------------------------------------------------------------------------------------
# The node and its peer across the link
# --------------------------------------------------------------------------------------------


@dataclass
class Phase:
    name: str
    t0: int  # wall ns, when the faults took effect
    t1: int
    faults: dict
    link: dict = field(default_factory=dict)  # link counters over the phase, per direction
    kernel: dict = field(default_factory=dict)  # kernel drops over the phase (netlab)


def _diff(a: dict, b: dict) -> dict:
    return {
        d: {k: b[d][k] - a[d][k] for k in ("frames", "forwarded", "dropped") if k in b[d]}
        for d in b
    }


def _in(stamps: np.ndarray, t0: int, t1: int) -> np.ndarray:
    return (stamps >= t0) & (stamps < t1)


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if len(x) else float("nan")


def _rows(rows: list) -> tuple[np.ndarray, np.ndarray]:
    a = np.array(rows, dtype=np.int64).reshape(-1, 2)
    return a[:, 0], a[:, 1]


def _stamp_lag(imu_rows: list, clean: Phase) -> int:
    """How far (ns) the node's header.stamp runs behind the wall clock when it publishes: the
    least ``arrival - stamp`` of the best-effort samples that arrived in the middle of the
    first clean phase (an overestimate by the fastest transport, ~0.1 ms)."""
    arrival, stamp = _rows(imu_rows)
    m = _in(arrival, clean.t0 + 500 * NS_PER_MS, clean.t1 - 200 * NS_PER_MS)
    assert m.sum() > 100, f"only {m.sum()} best-effort samples in the first clean phase"
    return int((arrival[m] - stamp[m]).min())


def _stream(rows: list, published: np.ndarray, phases: list[Phase], lag: int) -> dict:
    """One reader's figures. A sample belongs to the phase in which it was published
    (stamp + lag); per phase: published, received (unique), loss, and latency p50/p99/max
    [ms] from publication to the peer taking it. Plus what happened around the cut."""
    arrival, stamp = _rows(rows)
    sent = stamp + lag
    _, first = np.unique(stamp, return_index=True)
    out: dict = {"duplicates": len(stamp) - len(first), "per_phase": {}}
    for ph in phases:
        pub = int(_in(published + lag, ph.t0, ph.t1).sum())
        m = _in(sent[first], ph.t0, ph.t1)
        lat = (arrival[first][m] - sent[first][m]) * 1e-6
        # Runs of consecutive missing samples: the link loses frames independently (a run of
        # BURST at 10 % loss: p = 1e-5), so a longer run is a sender or receiver stall.
        pubs = published[_in(published + lag, ph.t0, ph.t1)]
        miss = np.flatnonzero(~np.isin(pubs, stamp))
        runs = np.diff(np.flatnonzero(np.diff(np.r_[-2, miss, -2]) != 1)) if len(miss) else []
        burst = int(sum(r for r in runs if r >= BURST))
        out["per_phase"][ph.name] = {
            "published": pub,
            "received": int(m.sum()),
            "loss": 1 - m.sum() / pub if pub else float("nan"),
            "isolated_loss": (len(miss) - burst) / pub if pub else float("nan"),
            "burst_lost": burst,
            "max_run": int(max(runs, default=0)),
            "p50": _pct(lat, 50),
            "p99": _pct(lat, 99),
            "max": float(lat.max()) if len(lat) else float("nan"),
        }
    cut = next(p for p in phases if p.name == "cut")
    # Samples published in the cut (from 5 ms into it) that arrived before its end: traffic
    # that crossed it. (The peer stamps a sample when its poll thread takes it, which a loaded
    # machine can delay, so an older sample taken in the cut says nothing about the link.)
    out["arrived_during_cut"] = int(((sent >= cut.t0 + 5 * NS_PER_MS) & (arrival < cut.t1)).sum())
    new = sent >= cut.t1
    out["resume_s"] = (arrival[new].min() - cut.t1) * 1e-9 if new.any() else float("inf")
    late = arrival >= cut.t1
    out["first_after_cut_s"] = (arrival[late].min() - cut.t1) * 1e-9 if late.any() else np.inf
    # Everything the node published from the first sample the peer got to the end.
    span = (published >= stamp.min()) & (published + lag < phases[-1].t1)
    out["missing"] = int(span.sum() - np.isin(published[span], stamp).sum())
    out["span"] = int(span.sum())
    # Latency p50 over each 0.5 s of the lossy phase: bounded, or growing?
    lossy = next(p for p in phases if p.name == "loss+delay")
    series = []
    for t in range(lossy.t0, lossy.t1 - 250 * NS_PER_MS, 500 * NS_PER_MS):
        m = _in(sent[first], t, t + 500 * NS_PER_MS)
        series.append(round(_pct((arrival[first][m] - sent[first][m]) * 1e-6, 50)))
    out["lossy_series"] = series
    return out


def _fmt(v: dict) -> str:
    return (
        f"{v['received']:5d}/{v['published']:<5d} {v['loss']:6.1%} {v['p50']:6.1f} "
        f"{v['p99']:6.1f} {v['max']:7.1f}"
    )


def test_node_over_a_faulty_link_keeps_ticking_recovers_and_failsafes(
    link, quadsim_bin, dds_domain, tmp_path
):
    node = NodeProcess(
        quadsim_bin,
        dds_domain,
        tmp_path,
        params=PARAMS,
        record=tmp_path / "node.mcap",
        prefix=link.node_exec(),
    )
    peer = PeerProcess(
        dds_domain,
        tmp_path,
        env=dict(os.environ, CYCLONEDDS_URI=link.cyclonedds_uri()),
        prefix=link.peer_exec(),
        args=["--rate", str(CMD_RATE)],
    )
    t_start = time.monotonic()
    try:
        node.start(timeout=20)
        peer.start()
        t_ready = time.monotonic()

        phases: list[Phase] = []
        for name, secs, faults in PHASES:
            t0 = link.set_faults(**faults)
            s0, k0 = link.stats(), link.kernel_drops()
            time.sleep(secs)
            t1 = time.time_ns()
            s1, k1 = link.stats(), link.kernel_drops()
            kernel = {k: v - k0[k] for k, v in k1.items() if v != k0[k]}
            phases.append(Phase(name, t0, t1, faults, _diff(s0, s1), kernel))
        # A phase lasts until the next one's faults take effect: the counters read at its
        # end take time (several `ip` processes; ~1 s on a loaded machine), and the link
        # stays as it was meanwhile, cut included.
        for ph, nxt in itertools.pairwise(phases):
            ph.t1 = nxt.t0
        # The node first (the peer's commands go on until it is gone: no failsafe at the end).
        t_sigint = time.time_ns()
        summary = node.stop(timeout=5.0)
        res = peer.stop()
        link_total = link.stats()
    finally:
        peer.kill()
        node.kill()
    wall = time.monotonic() - t_start
    rec = read_recording(node.record)
    offset = rec.stamp_offset_ns
    stats = rec.stats
    lag = _stamp_lag(res["imu"], phases[0])

    def tick_wall(tick: int) -> int:  # when the node ran `tick`, on the wall clock
        return offset + tick * NS_PER_MS + lag

    # ---- the node never stops ticking --------------------------------------------------------
    pose_t = np.array([t for t, _ in rec.topic("/quad/pose")], dtype=np.int64)
    steps = np.diff(pose_t)
    deficit_ms = (t_sigint - offset - lag) / NS_PER_MS - summary.ticks
    lateness = tuple(
        int(stats.get(k, 0)) // 1000
        for k in ("lateness_p50_ns", "lateness_p99_ns", "lateness_p999_ns", "lateness_max_ns")
    )

    # ---- the two readers ---------------------------------------------------------------------
    rel = _stream(res["pose"], pose_t, phases, lag)
    imu_t = np.array([t for t, _ in rec.topic("/quad/imu")], dtype=np.int64)
    be = _stream(res["imu"], imu_t, phases, lag)

    # ---- commands and the failsafe -----------------------------------------------------------
    cmds = rec.topic("/quad/cmd")
    cmd_tick = {int(m.header.frame_id): (t - offset) // NS_PER_MS for t, m in cmds}
    sent = np.array(res["cmd"], dtype=np.int64).reshape(-1, 2)
    in_run = _in(sent[:, 1], phases[0].t0, phases[-1].t1)
    max_send_gap = float(np.diff(sent[in_run, 1]).max()) * 1e-9
    cmd_rows = {}
    for ph in phases:  # by send time, less the phase's last 50 ms (in flight at its end)
        seqs = sent[_in(sent[:, 1], ph.t0, ph.t1 - 50 * NS_PER_MS), 0]
        cmd_rows[ph.name] = (sum(int(s) in cmd_tick for s in seqs), len(seqs))
    cut = next(p for p in phases if p.name == "cut")
    changes = [
        (int(t), ev) for t, ev in (c.split(":") for c in stats["failsafe_changes"].split(",") if c)
    ]
    cmd_ticks = sorted(cmd_tick.values())
    before = [t for t in cmd_ticks if tick_wall(t) < cut.t0 + 20 * NS_PER_MS]
    last_before = before[-1] if before else None
    first_after = min(
        (t for t in cmd_ticks if tick_wall(t) > cut.t0 + 20 * NS_PER_MS), default=None
    )
    engaged_s = (tick_wall(changes[0][0]) - cut.t0) * 1e-9 if changes else float("nan")
    cleared_s = (tick_wall(changes[1][0]) - cut.t1) * 1e-9 if len(changes) > 1 else float("nan")
    diag_engaged = [
        (t - offset) // NS_PER_MS
        for t, d in rec.topic("/diagnostics")
        if diag_values(d)["failsafe"] == "engaged"
    ]
    peer_engaged = [(r[1] - offset) // NS_PER_MS for r in res["diag"] if r[2] == "engaged"]
    log_line = "failsafe engaged at tick" in node.stderr()

    # What the rig lost to the machine around the link's return: the forwarder's worst
    # lateness (the bridge link; it reports it) and the peer's longest pause in sending.
    wire_late_ms = max((v.get("max_late_us", 0) for v in link_total.values()), default=0) / 1e3
    around = sent[_in(sent[:, 1], cut.t1 - 200 * NS_PER_MS, cut.t1 + 300 * NS_PER_MS), 1]
    polls = np.array(res["polls"], dtype=np.int64)
    polls = polls[_in(polls, cut.t1 - 50 * NS_PER_MS, cut.t1 + 300 * NS_PER_MS)]
    peer_stall_ms = max(
        0.0,
        float(np.diff(around).max()) * 1e-6 - 1e3 / CMD_RATE,  # its 100 Hz sender
        float(np.diff(polls).max()) * 1e-6 if len(polls) > 1 else 0.0,  # its readers' poll
    )
    resume_bound = RESUME_MS + wire_late_ms + peer_stall_ms

    # ---- the table ---------------------------------------------------------------------------
    head = "rx/pub   loss    p50    p99     max"
    lines = [
        (
            f"\n== node over a {link.kind} link: {wall:.1f} s wall, peer ready "
            f"{t_ready - t_start:.1f} s after the start; latency = publication (stamp + lag) to "
            f"the peer taking the sample, ms"
        ),
        (
            f"{'phase':11s} {'faults':22s} | {'reliable /quad/pose':^38s} | "
            f"{'best-effort /quad/imu':^38s} | cmds    | frames n->p fwd/drop | p->n fwd/drop"
        ),
        f"{'':11s} {'':22s} | {head:^38s} | {head:^38s} |",
    ]
    for ph in phases:
        n2p, p2n = ph.link[netlab.NODE_TO_PEER], ph.link[netlab.PEER_TO_NODE]
        lines.append(
            f"{ph.name:11s} {netlab.Faults(**ph.faults).describe():22s} | "
            f"{_fmt(rel['per_phase'][ph.name]):^38s} | {_fmt(be['per_phase'][ph.name]):^38s} | "
            f"{cmd_rows[ph.name][0]:3d}/{cmd_rows[ph.name][1]:<3d} | "
            f"{n2p['forwarded']:>9d}/{n2p['dropped']:<10d} | "
            f"{p2n['forwarded']:>6d}/{p2n['dropped']}"
        )
    lines += [
        (
            f"node stamp lag: header.stamp runs {lag / 1e6:.1f} ms behind the wall clock at "
            f"publication (ticks vs wall at SIGINT agree: {deficit_ms:+.1f} ms left after it)"
        ),
        (
            f"reliable: {rel['missing']} of {rel['span']} published samples never arrived; "
            f"the cut's {rel['per_phase']['cut']['published']} delivered after it: "
            f"{rel['per_phase']['cut']['received']}; first arrival "
            f"{rel['first_after_cut_s'] * 1e3:.0f} ms after the cut, first new sample "
            f"{rel['resume_s'] * 1e3:.0f} ms; during the cut "
            f"{rel['arrived_during_cut']} arrivals; duplicates {rel['duplicates']}"
        ),
        (
            f"resume bound {resume_bound:.0f} ms = {RESUME_MS:.0f} + forwarder lateness "
            f"{wire_late_ms:.1f} + peer stall {peer_stall_ms:.1f}; commands reached the node "
            f"{cleared_s * 1e3:.0f} ms after the return"
        ),
        f"reliable latency p50 per 0.5 s of the lossy phase: {rel['lossy_series']} ms",
        "best effort, lost in runs of >= 5 (stalls, not the link) / longest run: "
        + "; ".join(f"{n} {v['burst_lost']}/{v['max_run']}" for n, v in be["per_phase"].items())
        + f"; peer's longest gap between commands {max_send_gap * 1e3:.0f} ms",
        (
            f"best effort: {be['missing']} of {be['span']} missing; new samples "
            f"{be['resume_s'] * 1e3:.0f} ms after the cut; during the cut {be['arrived_during_cut']} "
            f"arrivals"
        ),
        (
            f"failsafe: changes {stats['failsafe_changes']}; engaged {engaged_s:.3f} s into the "
            f"cut (last command before at tick {last_before}), cleared {cleared_s * 1e3:.0f} ms "
            f"after it (first command at tick {first_after}); /diagnostics engaged at ticks "
            f"{diag_engaged} (recorded), {peer_engaged} (peer, after repair); log line {log_line}"
        ),
        (
            f"node: {summary.ticks} ticks, {len(pose_t)} poses recorded, steps "
            f"{steps.min() / 1e6:g}..{steps.max() / 1e6:g} ms; late ticks {stats.get('late_ticks')}, "
            f"skipped {stats.get('skipped')}; lateness p50/p99/p99.9/max {lateness} us; "
            f"commands {summary.accepted} accepted, {summary.rejected} rejected; failsafe "
            f"engaged {summary.failsafe_engaged}; recorder dropped {stats.get('recorder_dropped')}; "
            f"exit 0 in {node.exit_seconds:.2f} s"
        ),
        "kernel drops per phase (not the link's faults): "
        + "; ".join(f"{ph.name} {ph.kernel or 0}" for ph in phases),
        "link totals: " + json.dumps(link_total),
    ]
    print("\n".join(lines))

    # ---- assertions: what the node controls -------------------------------------------------
    # The rig kept up: the peer's command thread never stalled long (a loaded machine that
    # starves the peer makes the failsafe fire for reasons of its own). If it did, the run
    # says nothing about the node: skipped, with the reason (`pytest -rs` prints it).
    if max_send_gap > 0.45:
        pytest.skip(
            f"the peer did not send a command for {max_send_gap:.2f} s: the machine was too "
            "loaded for this run to say anything about the node (figures printed above)"
        )
    # The node never stops ticking: every recorded pose 1 ms after the one before (tick 0 to
    # the last), as many ticks as wall time. (Publications it skipped in VM stalls are the
    # machine's, printed above.)
    assert steps.min() == steps.max() == NS_PER_MS, (steps.min(), steps.max())
    assert len(pose_t) in (summary.ticks, summary.ticks + 1), (len(pose_t), summary.ticks)
    assert -5 <= deficit_ms <= 50, deficit_ms  # SIGINT is taken at the next tick
    assert 0 <= lag < 300 * NS_PER_MS, lag
    assert summary.rejected == 0 and summary.accepted == len(cmds), summary.text

    # Traffic really crosses the link: nothing arrives while it is cut.
    assert rel["arrived_during_cut"] == 0 and be["arrived_during_cut"] == 0, (rel, be)

    # No stall after the cut: new samples of both topics and the peer's commands within
    # RESUME_MS of the link's return, plus what the rig itself lost to the machine.
    assert rel["resume_s"] * 1e3 <= resume_bound, (rel["resume_s"], resume_bound)
    assert be["resume_s"] * 1e3 <= resume_bound, (be["resume_s"], resume_bound)
    assert cleared_s * 1e3 <= resume_bound + 1e3 / CMD_RATE, (cleared_s, resume_bound)
    # Keep-last: of the cut's ~2000 poses at most the writer's history comes late.
    cut_rel = rel["per_phase"]["cut"]
    assert cut_rel["received"] <= 2 * POSE_DEPTH, cut_rel

    # Ticks the loop stepped but did not publish (more than `max_catch_up` late: VM stalls)
    # are the machine's; each reader may miss that many without it being the link's.
    skipped = int(stats.get("skipped", "0") or 0)

    clean_rel, clean_be = rel["per_phase"]["clean"], be["per_phase"]["clean"]
    lossy_rel, lossy_be = rel["per_phase"]["loss+delay"], be["per_phase"]["loss+delay"]
    # Best effort: about the link's loss, the delay added, nothing through the cut. Bursts
    # (the node sending late in a VM stall) are the machine's: printed above.
    assert 0.03 <= lossy_be["isolated_loss"] <= 0.20, lossy_be
    assert 15.0 <= lossy_be["p50"] - clean_be["p50"] <= 35.0, (clean_be, lossy_be)
    for name in ("clean", "clean 2", "after cut"):
        v = be["per_phase"][name]
        assert v["isolated_loss"] <= 0.01, (name, v)
    assert be["per_phase"]["cut"]["received"] <= 5, be["per_phase"]["cut"]

    # Reliable, whole within its depth: most of the lossy phase's losses repaired from the
    # writer's 100 ms of history (measured 2.6 % left of the link's 10 %: behind one repair's
    # head-of-line wait, a second loss may fall out of the history, and is given up with a
    # GAP), the delay added, back to clean latency after it and after the cut.
    def lost(v: dict) -> float:  # less what the node itself skipped
        return max(0, v["published"] - v["received"] - skipped) / v["published"]

    assert lost(clean_rel) <= 0.01, (clean_rel, skipped)
    assert lost(lossy_rel) <= min(0.05, 0.6 * lossy_be["loss"]), (lossy_rel, lossy_be, skipped)
    assert lost(rel["per_phase"]["after cut"]) <= 0.02, (rel["per_phase"]["after cut"], skipped)
    assert 15.0 <= lossy_rel["p50"] - clean_rel["p50"] <= 500.0, (clean_rel, lossy_rel)
    for name in ("clean 2", "after cut"):
        assert rel["per_phase"][name]["p50"] <= 20.0, (name, rel["per_phase"][name])
    assert rel["missing"] <= cut_rel["published"] + 0.02 * rel["span"] + skipped, rel

    # Commands: ~10 % lost in the lossy phase, none through the cut, all in the clean phases.
    got, n = cmd_rows["loss+delay"]
    assert 0.02 <= 1 - got / n <= 0.25, cmd_rows
    assert cmd_rows["cut"][0] == 0, cmd_rows
    for name in ("clean", "clean 2", "after cut"):
        assert cmd_rows[name][0] >= 0.97 * cmd_rows[name][1], cmd_rows

    # Failsafe: once, TIMEOUT after the last command that came through before the cut, and
    # cleared by the first one after it ("control resumes"); never a second time.
    assert summary.failsafe_engaged == 1, summary.text
    assert [ev for _, ev in changes] == ["Engaged", "Cleared"], stats["failsafe_changes"]
    assert changes[0][0] == last_before + round(TIMEOUT * 1000), (changes, last_before)
    assert 0.4 <= engaged_s <= 0.6, engaged_s
    assert changes[1][0] == first_after, (changes, first_after)
    t_on, t_off = changes[0][0], changes[1][0]
    assert diag_engaged and all(t_on <= t < t_off for t in diag_engaged), (diag_engaged, changes)
    assert peer_engaged, "the peer never got an /diagnostics sample with the failsafe engaged"
    assert log_line, node.stderr()[-2000:]
