"""The two container images, built by tests/containers (localhost/quadsim:test and
localhost/quadsim-jazzy:test), run from their own files.

``podman run`` fails on this project's VMs (crun: cgroups), so each test makes a container of an
image (``podman create``: storage only, nothing runs), mounts its root (``podman mount``) and runs
the image's command in it with ``unshare --mount --pid --fork`` and ``unshare --root --wd`` (a
chroot into the image's root, in the image's working directory, as the image's user, with the
image's environment and a fresh /proc, the host's /dev and a private /tmp). No ``--net``: the
suite runs in tests/isolated's private network namespace (loopback only), and the node and the
commander share it, as compose.yaml's ``network_mode: service:sim`` has them share the sim
container's.

* the quadsim image holds only the static, debug-stripped binary, the configs and scenarios,
  the runtime user and its /data/recordings;
* ``quadsim sim`` runs in it as docker/README.md says;
* the node (quadsim image) and tests/python/examples/fly_mission.py (Jazzy image) fly the
  mission: the figures test_mission_example.py checks, and the node's recording, finalized in
  the quadsim container's /data/recordings on SIGTERM (docker stop), reads with the host's
  ``quadsim info``.
* the Jazzy image's own command (run-tests.sh: the commander tests, the recorded mission)
  passes.

When tests/run ran tests/containers it sets QUADSIM_CONTAINER_TESTS=1: then missing images fail
these tests; otherwise they skip, saying why."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from ruamel.yaml import YAML

from conftest import REPO

QUADSIM_IMAGE = "localhost/quadsim:test"
JAZZY_IMAGE = "localhost/quadsim-jazzy:test"
REQUIRED = os.environ.get("QUADSIM_CONTAINER_TESTS") == "1"
COMPOSE = REPO / "docker" / "compose.yaml"


def _podman(*args: str, timeout: float = 120) -> str:
    res = subprocess.run(
        ["podman", *args], capture_output=True, text=True, timeout=timeout, check=False
    )
    assert res.returncode == 0, f"podman {' '.join(args)}: {res.stderr}"
    return res.stdout


def _require_image(image: str) -> None:
    why = None
    if shutil.which("podman") is None:
        why = "podman is not installed"
    elif subprocess.run(["podman", "image", "exists", image], check=False).returncode != 0:
        why = f"no image {image}"
    elif os.geteuid() != 0:
        why = "mounting an image's root and chrooting into it needs root"
    if why is None:
        return
    msg = f"{why}: build the images with tests/containers (tests/run does)"
    if REQUIRED:
        pytest.fail(f"QUADSIM_CONTAINER_TESTS=1 (tests/containers ran) but {msg}")
    pytest.skip(f"CONTAINER TESTS NOT RUN: {msg}")


@dataclass
class Root:
    """A container's root filesystem, mounted on the host, and its image's run config."""

    image: str
    path: Path
    env: dict[str, str]
    workdir: str
    user: str
    argv: list[str]  # Entrypoint + Cmd

    def command(self, *args: str) -> list[str]:
        """The unshare/chroot command line that runs ``args`` (default: the image's Entrypoint
        and Cmd; args replace Cmd) as the image would."""
        config = self.argv if not args else [*self.argv[: self._entrypoint_len], *args]
        uid, _, gid = self.user.partition(":")
        ids = ["--setuid", uid or "0", "--setgid", gid or uid or "0"]
        r = str(self.path)
        setup = (
            f"mkdir -p {r}/proc {r}/dev {r}/tmp && mount -t proc proc {r}/proc && "
            f"mount --rbind /dev {r}/dev && mount -t tmpfs -o mode=1777 tmpfs {r}/tmp && "
            f'exec unshare --root={r} --wd={self.workdir or "/"} {" ".join(ids)} -- "$@"'
        )
        return [
            "unshare",
            "--mount",
            "--propagation",
            "private",
            "--pid",
            "--fork",
            "--mount-proc",
            "/bin/sh",
            "-c",
            setup,
            "root",
            *config,
        ]

    _entrypoint_len: int = 0


@pytest.fixture
def container() -> Iterator:
    """``container(image)``: a fresh container of ``image`` (``podman create``), its root
    mounted; removed afterwards."""
    made: list[str] = []

    def make(image: str) -> Root:
        _require_image(image)
        name = f"quadsim-test-{uuid.uuid4().hex[:12]}"
        _podman("create", "--name", name, image)
        made.append(name)
        path = Path(_podman("mount", name).strip())
        cfg = json.loads(_podman("image", "inspect", image))[0]["Config"]
        env = dict(e.split("=", 1) for e in cfg.get("Env") or [])
        entry = list(cfg.get("Entrypoint") or [])
        root = Root(
            image=image,
            path=path,
            env=env,
            workdir=cfg.get("WorkingDir") or "/",
            user=cfg.get("User") or "0",
            argv=entry + list(cfg.get("Cmd") or []),
        )
        root._entrypoint_len = len(entry)
        return root

    yield make
    for name in made:
        subprocess.run(["podman", "umount", name], capture_output=True, check=False)
        subprocess.run(["podman", "rm", "-f", name], capture_output=True, check=False)


def _env(root: Root, **extra: str) -> dict[str, str]:
    """The image's environment (Env), HOME from its /etc/passwd (as Docker sets it), plus what
    the test sets: nothing of the host's."""
    uid = root.user.partition(":")[0] or "0"
    home = "/"
    for line in (root.path / "etc" / "passwd").read_text().splitlines():
        f = line.split(":")
        if len(f) > 5 and (f[2] == uid or f[0] == uid):
            home = f[5]
    return {"HOME": home, **root.env, **extra}


# ------------------------------------------------------------------------------------------------
# the quadsim image's files
# ------------------------------------------------------------------------------------------------


def _image_files(image: str) -> dict[str, os.stat_result]:
    """Every path in ``image`` (``podman image mount``, read only), relative, with its lstat."""
    path = Path(_podman("image", "mount", image).strip())
    try:
        files = {}
        for dirpath, dirnames, filenames in os.walk(path):
            for n in dirnames + filenames:
                p = Path(dirpath) / n
                files[str(p.relative_to(path))] = p.lstat()
        return files
    finally:
        subprocess.run(["podman", "image", "unmount", image], capture_output=True, check=False)


def test_quadsim_image_holds_only_the_binary_configs_and_user() -> None:
    _require_image(QUADSIM_IMAGE)
    files = _image_files(QUADSIM_IMAGE)
    config = {
        str(p.relative_to(REPO)).replace("config", "usr/share/quadsim/config", 1)
        for p in (REPO / "config").rglob("*")
    }
    expected = {
        "usr",
        "usr/local",
        "usr/local/bin",
        "usr/local/bin/quadsim",
        "usr/share",
        "usr/share/quadsim",
        "usr/share/quadsim/config",
        *config,
        "etc",
        "etc/passwd",
        "etc/group",
        "data",
        "data/recordings",
    }
    print("\n".join(sorted(files)))
    assert set(files) == expected, (
        f"unexpected: {sorted(set(files) - expected)}; missing: {sorted(expected - set(files))}"
    )
    path = Path(_podman("image", "mount", QUADSIM_IMAGE).strip())
    try:
        binary = path / "usr/local/bin/quadsim"
        headers = subprocess.run(
            ["readelf", "-lS", "--wide", str(binary)], capture_output=True, text=True, check=True
        ).stdout
        assert "INTERP" not in headers, "the binary is not static (it has a program interpreter)"
        assert ".debug_info" not in headers, "the binary's debug info is not stripped"
        assert (path / "etc/passwd").read_text() == (
            "quadsim:x:10001:10001:quadsim:/data:/usr/sbin/nologin\n"
        )
        assert (path / "etc/group").read_text() == "quadsim:x:10001:\n"
        for p in (REPO / "config").rglob("*.yaml"):
            rel = p.relative_to(REPO / "config")
            assert (path / "usr/share/quadsim/config" / rel).read_bytes() == p.read_bytes(), rel
        size = binary.stat().st_size
        print(f"quadsim binary {size / 1e6:.1f} MB")
    finally:
        subprocess.run(["podman", "image", "unmount", QUADSIM_IMAGE], capture_output=True)
    st = files["data/recordings"]
    assert (st.st_uid, st.st_gid) == (10001, 10001), "/data/recordings is not the runtime user's"
    assert files["usr/local/bin/quadsim"].st_mode & 0o111


# ------------------------------------------------------------------------------------------------
# quadsim sim, as docker/README.md runs it
# ------------------------------------------------------------------------------------------------


def test_quadsim_sim_runs_in_the_quadsim_image(container) -> None:
    root = container(QUADSIM_IMAGE)
    assert root.user == "10001:10001" and root.workdir == "/data", (root.user, root.workdir)
    cmd = root.command("sim", "--no-record", "/usr/share/quadsim/config/scenarios/seed_yaw.yaml")
    res = subprocess.run(
        cmd, capture_output=True, text=True, timeout=120, env=_env(root), check=False
    )
    print(res.stdout, res.stderr)
    assert res.returncode == 0, f"{cmd}: {res.returncode}\n{res.stdout}\n{res.stderr}"
    assert res.stdout.strip() or res.stderr.strip(), "quadsim sim printed nothing"


# ------------------------------------------------------------------------------------------------
# the node and the commander mission, as compose.yaml wires them
# ------------------------------------------------------------------------------------------------


def _children(pid: int) -> list[int]:
    text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    return [int(x) for x in text.split()]


def test_node_and_mission_run_from_the_images(container, quadsim_bin, dds_domain) -> None:
    node_root = container(QUADSIM_IMAGE)
    jazzy_root = container(JAZZY_IMAGE)
    domain = str(dds_domain)
    services = YAML(typ="safe").load(COMPOSE.read_text())["services"]
    sim, commander = services["sim"], services["commander"]

    def environment(service: dict) -> dict[str, str]:
        env = {k: str(v) for k, v in service.get("environment", {}).items()}
        assert env.pop("ROS_DOMAIN_ID") == "${ROS_DOMAIN_ID:-0}"
        return {**env, "ROS_DOMAIN_ID": domain}

    # compose.yaml's sim (`quadsim run`, the image's CMD) and commander (the mission example),
    # both in lockstep here, so that the mission's figures do not depend on how loaded the
    # machine is.
    assert sim["command"] == ["run"], sim["command"]
    node_cmd = node_root.command(*sim["command"], "--ros-args", "-p", "clock:=lockstep")
    t0 = time.monotonic()
    node = subprocess.Popen(
        node_cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=_env(node_root, **environment(sim)),
    )
    try:
        assert commander["network_mode"] == "service:sim"  # one network namespace: this one
        cmdr_cmd = jazzy_root.command(*commander["command"], "--lockstep")
        res = subprocess.run(
            cmdr_cmd,
            capture_output=True,
            text=True,
            timeout=240,
            env=_env(jazzy_root, **environment(commander)),
            check=False,
        )
        print(res.stdout, res.stderr)
        assert res.returncode == 0, f"the commander exited {res.returncode}\n{res.stderr}"
    finally:
        # docker stop: SIGTERM to the container's PID 1, the node (the child of unshare --fork).
        if node.poll() is None:
            for pid in _children(node.pid):
                os.kill(pid, signal.SIGTERM)
        try:
            node_out, _ = node.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            node.kill()
            node_out, _ = node.communicate()
    print(node_out)
    print(f"node + mission from the images: {time.monotonic() - t0:.1f} s")
    assert node.returncode == 0, f"the node exited {node.returncode}\n{node_out}"
    out = res.stdout
    # The figures the README states and test_mission_example.py checks.
    assert "backend rclpy" in out, out
    hold = re.search(r"hover: held 1.5 m for 5.0 s: \|z error\| max ([0-9.]+) cm", out)
    assert hold and float(hold.group(1)) < 5.0, out
    corners = [float(x) for x in re.findall(r"corner \d .*: closest ([0-9.]+) cm", out)]
    assert len(corners) == 4 and max(corners) < 20.0, out
    assert out.count("landed: True") == 2, out
    assert "0 rejected; failsafe engaged 0 times" in node_out, node_out
    # The recording, finalized in the quadsim container's /data/recordings.
    recs = sorted((node_root.path / "data" / "recordings").glob("*.mcap"))
    assert len(recs) == 1, recs
    info = subprocess.run(
        [str(quadsim_bin), "info", str(recs[0])],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    print(info.stdout, info.stderr)
    assert info.returncode == 0, info.stderr
    for topic in ("/quad/pose", "/quad/odom", "/quad/cmd"):
        assert topic in info.stdout, f"{topic} not in the recording\n{info.stdout}"
    assert recs[0].stat().st_uid == 10001, "the recording is not the runtime user's"


# ------------------------------------------------------------------------------------------------
# the Jazzy image's own command
# ------------------------------------------------------------------------------------------------


def test_jazzy_image_default_command_passes(container) -> None:
    """The image's ENTRYPOINT and CMD (docker/jazzy/run-tests.sh): the commander tests with the
    rclpy backend, none skipped, then the recorded mission and ``quadsim info`` on it. Here the
    network is the suite's private namespace, which the script accepts as --network none."""
    root = container(JAZZY_IMAGE)
    t0 = time.monotonic()
    res = subprocess.run(
        root.command(),
        capture_output=True,
        text=True,
        timeout=600,
        env=_env(root),
        check=False,
    )
    print(res.stdout[-6000:], res.stderr[-3000:])
    print(f"run-tests.sh in the Jazzy image: {time.monotonic() - t0:.1f} s")
    assert res.returncode == 0, f"run-tests.sh exited {res.returncode}\n{res.stderr[-3000:]}"
    assert "== all checks passed" in res.stdout
