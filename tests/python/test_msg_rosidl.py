"""``msg/`` (the ROS 2 interface package ``quadsim_msgs``) checked with ROS 2's own tools.

Debian's ``python3-rosidl`` packages ROS 2's ``rosidl_adapter`` (the ``.msg``/``.srv`` parser and
its ``.msg`` -> ``.idl`` converter, which needs ``python3-empy``) and ``rosidl_parser`` (the IDL
parser that every rosidl generator reads). They install for Debian's ``/usr/bin/python3``, not for
the test venv, so they run in a subprocess (``$QUADSIM_ROSIDL_PYTHON``, default
``/usr/bin/python3``) that prints JSON; the assertions run here.

Checked:

* ``Command.msg`` and ``Step.srv`` parse, with the fields, types and constants the node speaks;
* both convert to ``.idl`` and the IDL parses back to the same members (what ``colcon build``
  does on Jazzy before any code is generated);
* ``package.xml`` and ``CMakeLists.txt`` have what an interface package needs, and
  ``rosidl_generate_interfaces`` lists every interface file under ``msg/``;
* the ``ros2msg`` schema that quadsim writes into its MCAP files for ``quadsim_msgs/msg/Command``
  is the ``.msg`` text, and every schema of a recording parses with ``rosidl_adapter`` and is
  self-contained; the dependency definitions equal Jazzy's (the ``rosbags`` ROS2_JAZZY store).

A missing ``rosidl_adapter`` fails these tests (never skips): ``tests/run`` installs it with
``apt-get install -y --no-install-recommends python3-rosidl python3-empy``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from conftest import REPO, SCENARIO_DIR, run_sim

PKG_DIR = REPO / "msg"
PKG = "quadsim_msgs"
APT_LINE = "apt-get install -y --no-install-recommends python3-rosidl python3-empy"
SEPARATOR = "\n" + "=" * 80 + "\n"

# Runs under Debian's python3 with rosidl_adapter / rosidl_parser. Reads a JSON request on stdin:
# {"pkg_dir", "pkg", "out_dir", "result", "schemas": {name: text}}; writes one JSON report to
# "result" (stdout is left to the converter, which prints, and to empy, which proxies it).
_PROBE = r"""
import json, pathlib, sys
req = json.load(sys.stdin)
try:
    import rosidl_adapter
    from rosidl_adapter.parser import (BaseType, parse_message_file, parse_message_string,
                                       parse_service_file, validate_field_types)
except Exception as e:
    pathlib.Path(req["result"]).write_text(
        json.dumps({"import_error": f"rosidl_adapter: {type(e).__name__}: {e}"}))
    sys.exit(0)

def field(f):
    t = f.type
    return {"name": f.name, "type": str(t), "pkg": t.pkg_name, "base": t.type,
            "is_array": t.is_array, "array_size": t.array_size,
            "upper_bound": t.is_upper_bound, "default": f.default_value}

def const(c):
    return {"name": c.name, "type": str(c.type), "value": c.value}

def spec(m):
    return {"name": f"{m.base_type.pkg_name}/{m.base_type.type}",
            "fields": [field(f) for f in m.fields], "constants": [const(c) for c in m.constants]}

pkg_dir = pathlib.Path(req["pkg_dir"])
pkg = req["pkg"]
out = {"rosidl_adapter": rosidl_adapter.__file__, "msgs": {}, "srvs": {}, "idl": {},
       "schemas": {}}
for p in sorted(pkg_dir.glob("msg/*.msg")):
    out["msgs"][p.stem] = spec(parse_message_file(pkg, str(p)))
for p in sorted(pkg_dir.glob("srv/*.srv")):
    s = parse_service_file(pkg, str(p))
    out["srvs"][p.stem] = {"request": spec(s.request), "response": spec(s.response)}

# .msg/.srv -> .idl (rosidl_adapter, as rosidl_generate_interfaces runs it), then rosidl_parser.
try:
    from rosidl_adapter import convert_to_idl
    from rosidl_parser.definition import (AbstractSequence, AbstractString, AbstractWString,
                                          Array, BasicType, BoundedSequence, IdlLocator,
                                          Message, NamespacedType, Service)
    from rosidl_parser.parser import parse_idl_file
    def describe(t):
        if isinstance(t, BasicType):
            return t.typename
        if isinstance(t, NamespacedType):
            return "::".join([*t.namespaces, t.name])
        if isinstance(t, AbstractString):
            return "string"
        if isinstance(t, AbstractWString):
            return "wstring"
        if isinstance(t, Array):
            return f"{describe(t.value_type)}[{t.size}]"
        if isinstance(t, BoundedSequence):
            return f"sequence<{describe(t.value_type)}, {t.maximum_size}>"
        if isinstance(t, AbstractSequence):
            return f"sequence<{describe(t.value_type)}>"
        return type(t).__name__
    def struct(m):
        return {"name": "::".join(m.structure.namespaced_type.namespaced_name()),
                "members": [[mm.name, describe(mm.type)] for mm in m.structure.members],
                "constants": [[c.name, describe(c.type), c.value] for c in m.constants]}
    idl_dir = pathlib.Path(req["out_dir"])
    files = sorted(pkg_dir.glob("msg/*.msg")) + sorted(pkg_dir.glob("srv/*.srv"))
    for p in files:
        rel = p.relative_to(pkg_dir)
        idl = convert_to_idl(pkg_dir, pkg, rel, idl_dir)
        f = parse_idl_file(IdlLocator(idl_dir, idl.relative_to(idl_dir)))
        entry = {"idl_file": str(idl.relative_to(idl_dir)), "messages": [], "services": []}
        for m in f.content.get_elements_of_type(Message):
            entry["messages"].append(struct(m))
        for s in f.content.get_elements_of_type(Service):
            entry["services"].append({
                "name": "::".join(s.namespaced_type.namespaced_name()),
                "request": struct(s.request_message), "response": struct(s.response_message)})
        out["idl"][str(rel)] = entry
except ImportError as e:
    out["idl_error"] = f"{type(e).__name__}: {e}"

# ros2msg schemas: root text, then "MSG: pkg/Type" sections after a line of 80 '='.
sep = "\n" + "=" * 80 + "\n"
for name, text in req.get("schemas", {}).items():
    pkg_name, _, type_name = name.split("/")
    sections = [(pkg_name, type_name, text.split(sep)[0])]
    for sec in text.split(sep)[1:]:
        head, _, body = sec.partition("\n")
        assert head.startswith("MSG: "), head
        dp, dt = head[len("MSG: "):].split("/")
        sections.append((dp, dt, body))
    specs = [parse_message_string(p, t, body) for p, t, body in sections]
    known = [BaseType(f"{p}/{t}") for p, t, _ in sections]
    try:
        for s in specs:
            validate_field_types(s, known)
        unknown = None
    except Exception as e:
        unknown = str(e)
    out["schemas"][name] = {"sections": [spec(s) for s in specs], "unknown_type": unknown}
pathlib.Path(req["result"]).write_text(json.dumps(out))
"""


def rosidl(tmp_path: Path, schemas: dict[str, str] | None = None) -> dict[str, Any]:
    """Runs the probe under Debian's python3; fails (never skips) when rosidl is missing."""
    python = os.environ.get("QUADSIM_ROSIDL_PYTHON", "/usr/bin/python3")
    how = f"install it with `{APT_LINE}` (tests/run does)"
    if not (Path(python).is_file() and os.access(python, os.X_OK)):
        pytest.fail(
            f"{python} (Debian's python3, for python3-rosidl) not found: {how}", pytrace=False
        )
    result = tmp_path / "rosidl.json"
    req = {
        "pkg_dir": str(PKG_DIR),
        "pkg": PKG,
        "out_dir": str(tmp_path / "idl"),
        "result": str(result),
        "schemas": schemas or {},
    }
    # -I: ignore PYTHONPATH and the user site, so only Debian's dist-packages are seen.
    res = subprocess.run(
        [python, "-I", "-c", _PROBE],
        input=json.dumps(req),
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert res.returncode == 0 and result.is_file(), (
        f"rosidl probe failed (exit {res.returncode}):\n{res.stdout}\n{res.stderr}"
    )
    out = json.loads(result.read_text())
    if "import_error" in out:
        pytest.fail(
            f"{python} cannot import rosidl_adapter ({out['import_error']}): {how}", pytrace=False
        )
    return out


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return rosidl(tmp_path_factory.mktemp("rosidl"))


def _fields(spec: dict[str, Any]) -> list[tuple[str, str]]:
    return [(f["type"], f["name"]) for f in spec["fields"]]


# --------------------------------------------------------------------------------------------
# The interface files, parsed by rosidl_adapter
# --------------------------------------------------------------------------------------------


def test_rosidl_adapter_is_debians(report: dict[str, Any]) -> None:
    if os.environ.get("QUADSIM_ROSIDL_PYTHON"):
        return  # another python3 with rosidl_adapter on purpose
    assert report["rosidl_adapter"].startswith("/usr/lib/python3/dist-packages/"), report[
        "rosidl_adapter"
    ]


def test_command_msg_parses_with_its_fields_and_constants(report: dict[str, Any]) -> None:
    assert set(report["msgs"]) == {"Command", "InputEvent"}, (
        "msg/msg/ holds Command.msg and InputEvent.msg only (update the test)"
    )
    cmd = report["msgs"]["Command"]
    assert cmd["name"] == "quadsim_msgs/Command"
    assert _fields(cmd) == [("std_msgs/Header", "header"), ("uint8", "mode"), ("float64[4]", "u")]
    header, mode, u = cmd["fields"]
    assert (header["pkg"], header["base"], header["is_array"]) == ("std_msgs", "Header", False)
    assert (mode["pkg"], mode["base"], mode["is_array"]) == (None, "uint8", False)
    assert (u["base"], u["is_array"], u["array_size"], u["upper_bound"]) == (
        "float64",
        True,
        4,
        False,
    )
    assert all(f["default"] is None for f in cmd["fields"]), "no defaults in Command"
    assert [(c["type"], c["name"], c["value"]) for c in cmd["constants"]] == [
        ("uint8", "MODE_RATES", 0),
        ("uint8", "MODE_MIXER", 1),
        ("uint8", "MODE_MOTORS", 2),
    ]


def test_input_event_msg_parses_with_its_fields_and_constants(report: dict[str, Any]) -> None:
    """The recordings' input stream: one event of a tick boundary (its kind, vehicle, teleport
    parts, spawn name, parameter changes, undecodable count)."""
    ev = report["msgs"]["InputEvent"]
    assert ev["name"] == "quadsim_msgs/InputEvent"
    assert _fields(ev) == [
        ("builtin_interfaces/Time", "stamp"),
        ("uint64", "tick"),
        ("uint8", "kind"),
        ("int32", "vehicle"),
        ("string", "name"),
        ("bool", "set_position"),
        ("bool", "set_orientation"),
        ("bool", "set_velocity"),
        ("bool", "set_angular_velocity"),
        ("geometry_msgs/Point", "position"),
        ("geometry_msgs/Quaternion", "orientation"),
        ("geometry_msgs/Vector3", "velocity"),
        ("geometry_msgs/Vector3", "angular_velocity"),
        ("rcl_interfaces/Parameter[]", "parameters"),
        ("uint64", "count"),
    ]
    assert [(c["type"], c["name"], c["value"]) for c in ev["constants"]] == [
        ("uint8", "RESET", 0),
        ("uint8", "SET_ENTITY_STATE", 1),
        ("uint8", "SPAWN", 2),
        ("uint8", "DELETE", 3),
        ("uint8", "PARAMETERS", 4),
        ("uint8", "UNDECODABLE", 5),
    ]


def test_step_srv_parses_with_its_request_and_response(report: dict[str, Any]) -> None:
    assert set(report["srvs"]) == {"Step"}, "msg/srv/ holds Step.srv only (update the test)"
    step = report["srvs"]["Step"]
    assert step["request"]["name"] == "quadsim_msgs/Step_Request"
    assert step["response"]["name"] == "quadsim_msgs/Step_Response"
    assert _fields(step["request"]) == [("uint32", "ticks")]
    assert _fields(step["response"]) == [("bool", "success"), ("uint64", "tick")]
    assert step["request"]["constants"] == step["response"]["constants"] == []


# --------------------------------------------------------------------------------------------
# .msg/.srv -> .idl (rosidl_adapter) -> rosidl_parser: the path colcon build takes on Jazzy
# --------------------------------------------------------------------------------------------


def _idl(report: dict[str, Any]) -> dict[str, Any]:
    if "idl_error" in report:
        pytest.fail(
            f"rosidl_adapter's .idl conversion or rosidl_parser is unavailable "
            f"({report['idl_error']}): install them with `{APT_LINE}`",
            pytrace=False,
        )
    return report["idl"]


def test_command_converts_to_idl_and_parses_back(report: dict[str, Any]) -> None:
    entry = _idl(report)["msg/Command.msg"]
    assert entry["idl_file"] == "msg/Command.idl"
    assert entry["services"] == []
    (msg,) = entry["messages"]
    assert msg["name"] == "quadsim_msgs::msg::Command"
    assert msg["members"] == [
        ["header", "std_msgs::msg::Header"],
        ["mode", "uint8"],
        ["u", "double[4]"],
    ]
    assert msg["constants"] == [
        ["MODE_RATES", "uint8", 0],
        ["MODE_MIXER", "uint8", 1],
        ["MODE_MOTORS", "uint8", 2],
    ]


def test_step_converts_to_idl_and_parses_back(report: dict[str, Any]) -> None:
    entry = _idl(report)["srv/Step.srv"]
    assert entry["idl_file"] == "srv/Step.idl"
    (srv,) = entry["services"]
    assert srv["name"] == "quadsim_msgs::srv::Step"
    assert srv["request"]["name"] == "quadsim_msgs::srv::Step_Request"
    assert srv["request"]["members"] == [["ticks", "uint32"]]
    assert srv["response"]["name"] == "quadsim_msgs::srv::Step_Response"
    assert srv["response"]["members"] == [["success", "boolean"], ["tick", "uint64"]]


# --------------------------------------------------------------------------------------------
# package.xml and CMakeLists.txt
# --------------------------------------------------------------------------------------------


def _interface_files() -> list[str]:
    files = [
        p.relative_to(PKG_DIR).as_posix()
        for sub, ext in (("msg", "msg"), ("srv", "srv"), ("action", "action"))
        for p in sorted((PKG_DIR / sub).glob(f"*.{ext}"))
    ]
    assert files, f"no interface files under {PKG_DIR}"
    return files


def _used_packages(report: dict[str, Any]) -> set[str]:
    specs = list(report["msgs"].values())
    for s in report["srvs"].values():
        specs += [s["request"], s["response"]]
    return {f["pkg"] for s in specs for f in s["fields"] if f["pkg"] and f["pkg"] != PKG}


def test_package_xml_is_an_interface_package(report: dict[str, Any]) -> None:
    root = ET.parse(PKG_DIR / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3", "package.xml format 3"
    assert root.findtext("name") == PKG

    def texts(tag: str) -> list[str]:
        return [(e.text or "").strip() for e in root.findall(tag)]

    for tag in ("version", "description", "maintainer", "license"):
        assert texts(tag) and all(texts(tag)), f"package.xml needs a non-empty <{tag}>"
    assert re.fullmatch(r"\d+\.\d+\.\d+", root.findtext("version") or ""), "version X.Y.Z"
    assert "ament_cmake" in texts("buildtool_depend")
    assert "rosidl_default_generators" in texts("buildtool_depend")
    assert "rosidl_default_runtime" in texts("exec_depend")
    assert "rosidl_interface_packages" in texts("member_of_group")
    assert root.findtext("export/build_type") == "ament_cmake"
    # every package whose types the interfaces use, for building and at run time
    build = set(texts("depend")) | set(texts("build_depend"))
    run = set(texts("depend")) | set(texts("exec_depend"))
    used = _used_packages(report)
    assert used == {"std_msgs", "builtin_interfaces", "geometry_msgs", "rcl_interfaces"}, used
    assert used <= build, f"package.xml: {sorted(used - build)} missing as <depend>/<build_depend>"
    assert used <= run, f"package.xml: {sorted(used - run)} missing as <depend>/<exec_depend>"


def test_cmakelists_generates_every_interface_file(report: dict[str, Any]) -> None:
    text = (PKG_DIR / "CMakeLists.txt").read_text()
    text = re.sub(r"#.*", "", text)
    assert re.search(rf"project\(\s*{PKG}\s*\)", text), f"project({PKG})"
    for pkg in ("ament_cmake", "rosidl_default_generators"):
        assert re.search(rf"find_package\(\s*{pkg}\s+REQUIRED\s*\)", text), f"find_package({pkg})"
    calls = re.findall(r"rosidl_generate_interfaces\(\s*\$\{PROJECT_NAME\}(.*?)\)", text, re.DOTALL)
    assert len(calls) == 1, "one rosidl_generate_interfaces(${PROJECT_NAME} ...) call"
    args = calls[0].split()
    files = [a.strip('"') for a in args if a.strip('"').endswith((".msg", ".srv", ".action"))]
    assert sorted(files) == sorted(_interface_files()), (
        f"rosidl_generate_interfaces lists {files}, msg/ holds {_interface_files()}"
    )
    deps = args[args.index("DEPENDENCIES") + 1 :] if "DEPENDENCIES" in args else []
    deps = [d for d in deps if d.isidentifier()]
    for pkg in _used_packages(report):
        assert pkg in deps, f"rosidl_generate_interfaces: DEPENDENCIES lacks {pkg}"
        assert re.search(rf"find_package\(\s*{pkg}\s+REQUIRED\s*\)", text), f"find_package({pkg})"
    assert re.search(r"ament_export_dependencies\(\s*rosidl_default_runtime\s*\)", text)
    assert re.search(r"ament_package\(\s*\)", text)


# --------------------------------------------------------------------------------------------
# The schemas quadsim writes into its recordings
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def recorded_schemas(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """``name -> ros2msg schema text`` of a ``quadsim sim`` recording of the seed's yaw run."""
    path, _ = run_sim(tmp_path_factory.mktemp("rec"), SCENARIO_DIR / "seed_yaw.yaml", name="yaw")
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None, "recording has no summary"
    out = {}
    for s in summary.schemas.values():
        assert s.encoding == "ros2msg", (s.name, s.encoding)
        out[s.name] = s.data.decode()
    assert "quadsim_msgs/msg/Command" in out, f"no Command schema in {sorted(out)}"
    return out


@pytest.fixture(scope="module")
def schema_report(
    tmp_path_factory: pytest.TempPathFactory, recorded_schemas: dict[str, str]
) -> dict[str, Any]:
    return rosidl(tmp_path_factory.mktemp("rosidl_schemas"), recorded_schemas)["schemas"]


def test_command_schema_is_the_msg_file(recorded_schemas: dict[str, str]) -> None:
    text = recorded_schemas["quadsim_msgs/msg/Command"]
    root, *deps = text.split(SEPARATOR)
    assert root == (PKG_DIR / "msg" / "Command.msg").read_text(), (
        "the Command schema's root definition differs from msg/msg/Command.msg"
    )
    assert [d.partition("\n")[0] for d in deps] == [
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]


def test_command_schema_parses_like_the_msg_file(
    report: dict[str, Any], schema_report: dict[str, Any]
) -> None:
    cmd = schema_report["quadsim_msgs/msg/Command"]
    assert cmd["unknown_type"] is None, cmd["unknown_type"]
    assert cmd["sections"][0] == report["msgs"]["Command"]
    header, time = cmd["sections"][1:]
    assert header["name"] == "std_msgs/Header"
    assert _fields(header) == [("builtin_interfaces/Time", "stamp"), ("string", "frame_id")]
    assert time["name"] == "builtin_interfaces/Time"
    assert _fields(time) == [("int32", "sec"), ("uint32", "nanosec")]


def test_every_recorded_schema_parses_and_is_self_contained(
    recorded_schemas: dict[str, str], schema_report: dict[str, Any]
) -> None:
    assert set(schema_report) == set(recorded_schemas)
    for name, s in schema_report.items():
        assert s["unknown_type"] is None, f"{name}: {s['unknown_type']}"
        names = [sec["name"] for sec in s["sections"]]
        assert names[0] == name.replace("/msg/", "/"), names
        assert len(names) == len(set(names)), f"{name}: a dependency listed twice: {names}"


def test_recorded_dependencies_equal_jazzys_definitions(recorded_schemas: dict[str, str]) -> None:
    """Each ``MSG:`` section (the standard types quadsim mirrors) defines the same fields as
    Jazzy's own definition in rosbags' ROS2_JAZZY type store."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    jazzy = get_typestore(Stores.ROS2_JAZZY).fielddefs
    checked = set()
    for name, text in recorded_schemas.items():
        for sec in text.split(SEPARATOR)[1:]:
            head, _, body = sec.partition("\n")
            pkg, typ = head.removeprefix("MSG: ").split("/")
            full = f"{pkg}/msg/{typ}"
            assert full in jazzy, f"{name}: {full} is not a Jazzy type"
            assert get_types_from_msg(body, full)[full] == jazzy[full], (
                f"{name}: the {full} section differs from Jazzy's definition"
            )
            checked.add(full)
    assert {"std_msgs/msg/Header", "builtin_interfaces/msg/Time"} <= checked
