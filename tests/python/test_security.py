"""SROS2 (DDS Security) end to end, inside the private network namespace: a keystore made with
`quadsim security` (the layout and formats of `ros2 security`), the node secured the ROS 2 way
(ROS_SECURITY_ENABLE, ROS_SECURITY_STRATEGY, ROS_SECURITY_KEYSTORE, its enclave), and Debian's
Fast DDS 2.9 peer with its builtin security plugins as the independent party:

* a permitted peer (its own enclave: publish /quad/cmd, subscribe to the state) receives
  >= 99 % of the 1 kHz poses over 5 s and flies the vehicle;
* a peer without security, and one whose certificate is from another CA, see no topic data and
  their commands have no effect;
* a peer allowed only to subscribe cannot steer;
* on the wire (every UDP payload on loopback, captured with a raw socket) no recorded pose's
  bytes appear, where an unsecured run shows them;
* Enforce with a missing permissions file fails before any DDS traffic, naming the file;
  Permissive without a keystore runs unsecured and says so; the recording notes the enclave.

The node must be built with the `security` feature (tests/run builds it so)."""

from __future__ import annotations

import json
import socket
import subprocess
import threading
from pathlib import Path

import pytest

from node_util import read_recording, recorded_bytes, stamp_ns
from test_fastdds_peer import fastdds_peer  # noqa: F401  (the fixture)

NODE = "/quad/quadsim"
NODE_GRANTS = [
    "--allow-publish",
    "/quad/*",
    "/tf",
    "/diagnostics",
    "/clock",
    "--allow-subscribe",
    "/quad/cmd",
    "--allow-serve",
    "/quad/quadsim/*",
]
PEER_GRANTS = ["--allow-publish", "/quad/cmd", "--allow-subscribe", "/quad/*"]
CLIMB = ["--cmd", "1.0:5.0:0:12.0,0.0,0.0,0.0", "--cmd-rate", "100"]


def security_cli(quadsim_bin: Path, *args: str) -> None:
    r = subprocess.run([str(quadsim_bin), "security", *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.fixture(scope="module")
def keystores(quadsim_bin, tmp_path_factory) -> dict[str, Path]:
    """The keystore (node, peer, listener enclaves) and a foreign one (another CA)."""
    base = tmp_path_factory.mktemp("sros2")
    ks, other = base / "keystore", base / "foreign"
    security_cli(quadsim_bin, "create-keystore", str(ks))
    security_cli(quadsim_bin, "create-enclave", str(ks), NODE, *NODE_GRANTS)
    security_cli(quadsim_bin, "create-enclave", str(ks), "/peer", *PEER_GRANTS)
    security_cli(
        quadsim_bin, "create-enclave", str(ks), "/listener", "--allow-subscribe", "/quad/*"
    )
    security_cli(quadsim_bin, "create-keystore", str(other))
    security_cli(quadsim_bin, "create-enclave", str(other), "/peer", *PEER_GRANTS)
    return {"keystore": ks, "foreign": other}


def secured_env(ks: Path, strategy: str = "Enforce") -> dict[str, str]:
    return {
        "ROS_SECURITY_ENABLE": "true",
        "ROS_SECURITY_STRATEGY": strategy,
        "ROS_SECURITY_KEYSTORE": str(ks),
    }


def start_secured(start_node, ks: Path, monkeypatch, **kw):
    for k, v in secured_env(ks).items():
        monkeypatch.setenv(k, v)
    node = start_node(
        params={"initial_state.position": [0.0, 0.0, 2.0], "command.initial": "hover"}, **kw
    )
    for k in secured_env(ks):
        monkeypatch.delenv(k)
    assert "security: enclave /quad/quadsim (Enforce)" in node.stderr(), node.describe()
    return node


def run_peer(
    peer: Path, domain: int, enclave: Path | None, *extra: str, wait: float = 15.0
) -> dict:
    args = [str(peer), "--domain", str(domain), "--duration", "5", "--wait", str(wait), *extra]
    if enclave is not None:
        args += ["--security", str(enclave)]
    r = subprocess.run(args, capture_output=True, text=True, timeout=90)
    lines = r.stdout.strip().splitlines()
    assert lines, f"peer exited {r.returncode} with no result\n{r.stderr[-3000:]}"
    out = json.loads(lines[-1])
    out["returncode"], out["stderr"] = r.returncode, r.stderr
    return out


def climbed(node) -> float:
    """How far the vehicle rose above its hover height during the run [m]."""
    poses = read_recording(node.record).topic("/quad/pose")
    return max(m.pose.position.z for _, m in poses) - 2.0


def test_a_permitted_peer_gets_the_poses_and_flies_the_vehicle(
    keystores, start_node, fastdds_peer, monkeypatch
):
    ks = keystores["keystore"]
    node = start_secured(start_node, ks, monkeypatch)
    out = run_peer(fastdds_peer, node.domain_id, ks / "enclaves" / "peer", *CLIMB)
    summary = node.stop()
    assert out["returncode"] == 0 and out["secured"], out
    # Its two pose readers (reliable, best effort) both get them (vendor/rustdds patch 6).
    assert out["pose_best_effort"]["count"] >= 0.99 * 4900, out["pose_best_effort"]
    rec = read_recording(node.record)
    w0, w1 = out["window_start_ns"], out["window_end_ns"]
    poses = [stamp_ns(m) for _, m in rec.topic("/quad/pose")]
    lag = 70_000_000  # stamps run < 70 ms behind the wall clock; the window's ticks, within it
    window = [t for t in poses if w0 - lag <= t < w1 - lag]
    got = out["pose"]["count"]
    print(f"secured Fast DDS peer: {got} poses in its 5 s window; node recorded {len(window)}")
    assert got >= 0.99 * 4900, out["pose"]
    assert summary.accepted >= 300, summary.text  # 100 Hz for 4 s
    assert climbed(node) > 1.0
    assert rec.metadata["quadsim"]["security"] == "enclave /quad/quadsim (Enforce)"
    assert "PRIVATE KEY" not in Path(node.record).read_bytes().decode("latin-1")


@pytest.mark.parametrize("who", ["unsecured", "foreign CA"])
def test_a_stranger_sees_nothing_and_cannot_steer(
    who, keystores, start_node, fastdds_peer, monkeypatch
):
    node = start_secured(start_node, keystores["keystore"], monkeypatch)
    enclave = None if who == "unsecured" else keystores["foreign"] / "enclaves" / "peer"
    out = run_peer(fastdds_peer, node.domain_id, enclave, *CLIMB, wait=6.0)
    summary = node.stop()
    assert out["pose"]["count"] == 0 and out["imu"]["count"] == 0, out
    assert "error" in out, out  # no sample within --wait
    assert summary.accepted == 0, summary.text
    assert climbed(node) < 0.01


def test_a_peer_allowed_only_to_subscribe_cannot_steer(
    keystores, start_node, fastdds_peer, monkeypatch
):
    ks = keystores["keystore"]
    node = start_secured(start_node, ks, monkeypatch)
    out = run_peer(fastdds_peer, node.domain_id, ks / "enclaves" / "listener", *CLIMB)
    summary = node.stop()
    assert out["pose"]["count"] >= 0.99 * 4900, out["pose"]  # it may read
    assert not out["cmd"]["writer"], out["cmd"]  # its command writer is refused
    assert summary.accepted == 0, summary.text
    assert climbed(node) < 0.01


class Capture:
    """Every UDP payload on loopback (a raw AF_PACKET socket; root in the namespace)."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.ntohs(0x0003))
        self.sock.bind(("lo", 0))
        self.sock.settimeout(0.2)
        self.payloads: list[bytes] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            try:
                frame = self.sock.recv(65535)
            except TimeoutError:
                continue
            # Ethernet header (14 bytes, on lo all zero), IPv4, UDP.
            if len(frame) < 42 or frame[12:14] != b"\x08\x00" or frame[23] != 17:
                continue
            ihl = (frame[14] & 0x0F) * 4
            self.payloads.append(frame[14 + ihl + 8 :])

    def close(self) -> bytes:
        self.stop.set()
        self.thread.join()
        self.sock.close()
        return b"".join(self.payloads)


def pose_needles(record: Path, n: int = 50) -> list[bytes]:
    """The body of some recorded poses (stamp, frame id, position, orientation): what a pose
    sample carries on the wire, after its encapsulation header."""
    poses = list(recorded_bytes(record)[0]["/quad/pose"].values())
    step = max(1, len(poses) // n)
    return [p[4:] for p in poses[::step]]


@pytest.mark.parametrize("secured", [True, False])
def test_no_pose_in_clear_on_the_wire(secured, keystores, start_node, fastdds_peer, monkeypatch):
    ks = keystores["keystore"]
    cap = Capture()
    if secured:
        node = start_secured(start_node, ks, monkeypatch)
        out = run_peer(fastdds_peer, node.domain_id, ks / "enclaves" / "peer", "--udp-only")
    else:
        node = start_node(
            params={"initial_state.position": [0.0, 0.0, 2.0], "command.initial": "hover"}
        )
        out = run_peer(fastdds_peer, node.domain_id, None, "--udp-only")
    node.stop()
    wire = cap.close()
    assert out["pose"]["count"] > 4000, out["pose"]
    found = sum(needle in wire for needle in pose_needles(node.record))
    print(
        f"{'secured' if secured else 'unsecured'}: {len(wire)} bytes of UDP payload, "
        f"{found} of 50 recorded poses in clear"
    )
    if secured:
        assert found == 0
    else:
        assert found >= 45  # the capture sees what is there


def test_enforce_names_a_missing_file_before_dds_and_permissive_runs_unsecured(
    keystores, quadsim_bin, dds_domain, tmp_path
):
    ks = tmp_path / "ks"
    subprocess.run(["cp", "-a", str(keystores["keystore"]), str(ks)], check=True)
    (ks / "enclaves" / "quad" / "quadsim" / "permissions.p7s").unlink()
    base = {"PATH": "/usr/bin:/bin", "ROS_DOMAIN_ID": str(dds_domain)}

    def run(env: dict[str, str]) -> subprocess.CompletedProcess:
        return subprocess.run(
            [str(quadsim_bin), "run", "--no-record", "--duration", "0.5"],
            capture_output=True,
            text=True,
            timeout=60,
            env={**base, **env},
        )

    r = run(secured_env(ks))
    assert r.returncode != 0, r.stderr
    assert "permissions.p7s" in r.stderr and "up on domain" not in r.stderr, r.stderr
    r = run(secured_env(tmp_path / "nowhere", "Permissive") | {"ROS_SECURITY_KEYSTORE": ""})
    assert r.returncode == 0, r.stderr
    assert "running UNSECURED" in r.stderr and "ROS_SECURITY_KEYSTORE is not set" in r.stderr
    r = run({"ROS_SECURITY_ENABLE": "maybe"})
    assert r.returncode != 0 and "ROS_SECURITY_ENABLE must be true or false" in r.stderr


# docs/security.md's shortest path: no grants, so each enclave gets sros2's default policy.


@pytest.fixture(scope="module")
def default_keystore(quadsim_bin, tmp_path_factory) -> Path:
    """A keystore whose node and peer enclaves were made without grants."""
    ks = tmp_path_factory.mktemp("sros2-default") / "keystore"
    security_cli(quadsim_bin, "create-keystore", str(ks))
    security_cli(quadsim_bin, "create-enclave", str(ks), NODE)
    security_cli(quadsim_bin, "create-enclave", str(ks), "/peer")
    return ks


def openssl(*args: str) -> str:
    r = subprocess.run(["openssl", *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def cert_validity(cert: Path) -> tuple[str, str]:
    """The certificate's validity as sros2 writes it in the permissions (`isoformat()`)."""
    from datetime import datetime

    out = openssl("x509", "-in", str(cert), "-noout", "-startdate", "-enddate")
    dates = dict(line.split("=", 1) for line in out.strip().splitlines())

    def iso(text: str) -> str:
        return datetime.strptime(text, "%b %d %H:%M:%S %Y %Z").isoformat()

    return iso(dates["notBefore"]), iso(dates["notAfter"])


# What `ros2 security create_enclave KEYSTORE ENCLAVE` (sros2 0.13, Jazzy's) writes in
# permissions.xml with no policy given, written out from its source (`_permission.py`, its
# default policy `policy/defaults/policy.xml`: topics, services and actions `/*`, every verb
# allowed, rendered by `policy/templates/dds/permissions.xsl`): one allow rule of these DDS
# topics for publish and for subscribe, in the template's order, then (rmw_fastrtps_cpp,
# Jazzy's default) one for `ros_discovery_info`, and DENY by default.
SROS2_TOPICS = [
    "rq/*/_action/cancel_goalRequest",
    "rq/*/_action/get_resultRequest",
    "rq/*/_action/send_goalRequest",
    "rq/*Request",
    "rr/*/_action/cancel_goalReply",
    "rr/*/_action/get_resultReply",
    "rr/*/_action/send_goalReply",
    "rt/*/_action/feedback",
    "rt/*/_action/status",
    "rr/*Reply",
    "rt/*",
]


def sros2_default_grant(enclave: str, validity: tuple[str, str]) -> dict:
    """sros2's grant for ``enclave`` with its default policy (the rules' domains apart)."""
    return {
        "name": enclave,
        "subject": f"CN={enclave}",
        "validity": validity,
        "rules": [
            ("allow_rule", SROS2_TOPICS, SROS2_TOPICS),
            ("allow_rule", ["ros_discovery_info"], ["ros_discovery_info"]),
        ],
        "default": "DENY",
    }


def grants_of(doc) -> list[dict]:
    """Each grant: name, subject, validity, its rules in order (allow/deny, publish and
    subscribe topics) and default; the rules' domains apart."""
    out = []
    for g in doc.getroot().findall("permissions/grant"):
        rules = [r for r in g if r.tag in ("allow_rule", "deny_rule")]
        out.append(
            {
                "name": g.get("name"),
                "subject": g.findtext("subject_name"),
                "validity": (g.findtext("validity/not_before"), g.findtext("validity/not_after")),
                "rules": [
                    (
                        r.tag,
                        [t.text for t in r.findall("publish/topics/topic")],
                        [t.text for t in r.findall("subscribe/topics/topic")],
                    )
                    for r in rules
                ],
                "domains": [r.find("domains") for r in rules],
                "default": g.findtext("default"),
            }
        )
    return out


def covers(domains, domain: int) -> bool:
    """Whether a `<domains>` element covers `domain` (its `id`s and `id_range`s)."""
    ids = [int(i.text) for i in domains.findall("id")]
    ranges = [(int(r.findtext("min")), int(r.findtext("max"))) for r in domains.findall("id_range")]
    return domain in ids or any(lo <= domain <= hi for lo, hi in ranges)


@pytest.mark.parametrize("enclave", [NODE, "/peer"])
def test_an_enclave_without_grants_gets_the_permissions_sros2_makes(default_keystore, enclave):
    """Same grant as sros2's default: subject, validity (the certificate's), the same allow
    rules with the same topics in the same order, nothing denied but by default. The domains
    differ on purpose: sros2 writes the one ROS_DOMAIN_ID it ran with, quadsim every domain
    0-232, as its governance does; so quadsim's cover sros2's."""
    from lxml import etree

    ks = default_keystore
    e = ks / "enclaves" / enclave.lstrip("/")
    ours = etree.parse(str(e / "permissions.xml"))
    [mine] = grants_of(ours)
    print(f"{enclave}: {[(kind, len(pub), len(sub)) for kind, pub, sub in mine['rules']]}")
    want = sros2_default_grant(enclave, cert_validity(e / "cert.pem"))
    assert {k: v for k, v in mine.items() if k != "domains"} == want
    assert any("rt/*" in pub for _, pub, _ in mine["rules"])  # it allows every ROS topic
    for d in mine["domains"]:
        assert all(covers(d, i) for i in (0, 1, 42, 232)) and not covers(d, 233)
    # Signed by the keystore's permissions CA, what it signed being that very file.
    signed = openssl(
        "smime",
        "-verify",
        "-text",  # signed as text/plain (as sros2 signs): the content without that header
        "-in",
        str(e / "permissions.p7s"),
        "-CAfile",
        str(ks / "public" / "permissions_ca.cert.pem"),
    )
    assert signed.replace("\r\n", "\n") == (e / "permissions.xml").read_text()


def test_an_enclave_is_what_sros2_makes_of_it(default_keystore):
    """The rest of what `ros2 security create_enclave` makes: a certificate with subject
    CN=<enclave>, issued by the keystore's identity CA and not a CA itself, and the keystore's
    governance and CA certificates linked in relatively."""
    ks = default_keystore
    e = ks / "enclaves" / "quad" / "quadsim"
    cert = str(e / "cert.pem")
    subject = openssl("x509", "-in", cert, "-noout", "-subject", "-nameopt", "RFC2253")
    assert subject.strip() == "subject=CN=/quad/quadsim"
    ca = str(ks / "public" / "identity_ca.cert.pem")
    assert openssl("verify", "-CAfile", ca, cert).strip() == f"{cert}: OK"
    text = openssl("x509", "-in", cert, "-noout", "-text")
    assert "CA:FALSE" in text and "prime256v1" in text, text
    for name, target in [
        ("governance.p7s", ks / "enclaves" / "governance.p7s"),
        ("identity_ca.cert.pem", ks / "public" / "identity_ca.cert.pem"),
        ("permissions_ca.cert.pem", ks / "public" / "permissions_ca.cert.pem"),
    ]:
        link = e / name
        assert link.is_symlink() and not Path(link.readlink()).is_absolute(), link
        assert link.resolve() == target.resolve(), link


def test_the_shortest_path_secures_the_node_and_a_peer_flies_it(
    default_keystore, start_node, fastdds_peer, monkeypatch
):
    """docs/security.md, the shortest path: create-keystore, create-enclave for the node and for a
    peer, both without grants; the node runs secured (Enforce) and the peer, with its enclave,
    gets the poses and its commands are taken."""
    ks = default_keystore
    node = start_secured(start_node, ks, monkeypatch)
    out = run_peer(fastdds_peer, node.domain_id, ks / "enclaves" / "peer", *CLIMB)
    summary = node.stop()
    print(
        f"no grants: peer got {out['pose']['count']} poses in its 5 s window, "
        f"node accepted {summary.accepted} commands"
    )
    assert out["returncode"] == 0 and out["secured"], out
    assert out["pose"]["count"] >= 0.99 * 4900, out["pose"]
    assert out["pose_best_effort"]["count"] >= 0.99 * 4900, out["pose_best_effort"]
    assert out["cmd"]["writer"], out["cmd"]
    assert summary.accepted >= 300, summary.text  # 100 Hz for 4 s
    assert climbed(node) > 1.0
