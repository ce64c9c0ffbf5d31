// quadsim's live page: a Foxglove WebSocket protocol client (subprotocol foxglove.sdk.v1) that
// subscribes to <ns>/pose (geometry_msgs/msg/PoseStamped, CDR) and draws the vehicle — the "+"
// airframe, its rotors (the front one orange) — and the path of its last seconds with three.js,
// in the ROS world frame (ENU, z up). window.quadsim exposes what was drawn, for tests.
import * as THREE from "three";

const params = new URLSearchParams(location.search);
const url = params.get("ws") || "ws://127.0.0.1:8765";
const ns = (params.get("ns") || "/quad").replace(/\/$/, "");
const arm = Number(params.get("arm") || 0.5);
const statusEl = document.getElementById("status");

const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
document.getElementById("view").appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xeef1f5);
const camera = new THREE.PerspectiveCamera(50, window.innerWidth / window.innerHeight, 0.05, 500);
camera.up.set(0, 0, 1);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8899aa, 2.0));
const sun = new THREE.DirectionalLight(0xffffff, 1.5);
sun.position.set(3, -4, 8);
scene.add(sun);
// The ground: a 1 m grid in the world's x-y plane (z = 0), lines both ways, from y = -5 on
// (in front of the camera: a software-rendered line that crosses behind it is lost whole).
function ground(half) {
  const pts = [];
  for (let i = -half; i <= half; i++) {
    pts.push(i, -5, 0, i, half, 0);
    if (i >= -5) pts.push(-half, i, 0, half, i, 0);
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.Float32BufferAttribute(pts, 3));
  return new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: 0x9aa3b1 }));
}
scene.add(ground(20));
scene.add(new THREE.AxesHelper(1.0));

// The vehicle: arms, hub, rotor discs (motor 1, front +x, orange), as the URDF draws it.
function vehicle(l) {
  const g = new THREE.Group();
  const body = new THREE.MeshStandardMaterial({ color: 0x33363d, roughness: 0.6 });
  const rotor = new THREE.MeshStandardMaterial({ color: 0x4c9be8, transparent: true, opacity: 0.85 });
  const front = new THREE.MeshBasicMaterial({ color: 0xf2731a });
  g.add(new THREE.Mesh(new THREE.BoxGeometry(2 * l, 0.06 * l, 0.04 * l), body));
  g.add(new THREE.Mesh(new THREE.BoxGeometry(0.06 * l, 2 * l, 0.04 * l), body));
  const hub = new THREE.Mesh(new THREE.CylinderGeometry(0.15 * l, 0.15 * l, 0.08 * l, 24), body);
  hub.rotation.x = Math.PI / 2;
  g.add(hub);
  [[1, 0], [0, 1], [-1, 0], [0, -1]].forEach(([x, y], i) => {
    const disc = new THREE.Mesh(new THREE.CylinderGeometry(0.3 * l, 0.3 * l, 0.02 * l, 32),
      i === 0 ? front : rotor);
    disc.rotation.x = Math.PI / 2; // cylinder axis along z
    disc.position.set(x * l, y * l, 0.06 * l);
    g.add(disc);
  });
  return g;
}
const quad = vehicle(arm);
scene.add(quad);

const TRAIL = 2000;
const trailPositions = new Float32Array(TRAIL * 3);
const trailGeometry = new THREE.BufferGeometry();
trailGeometry.setAttribute("position", new THREE.BufferAttribute(trailPositions, 3));
trailGeometry.setDrawRange(0, 0);
scene.add(new THREE.Line(trailGeometry, new THREE.LineBasicMaterial({ color: 0x7b3fb3 })));
let trailCount = 0;

// PoseStamped from CDR (XCDR1, little endian; alignment counted after the 4-byte header).
function poseFromCdr(buf) {
  const v = new DataView(buf.buffer, buf.byteOffset, buf.byteLength);
  const sec = v.getInt32(4, true), nsec = v.getUint32(8, true);
  const len = v.getUint32(12, true);
  let o = 16 + len;
  o = 4 + Math.ceil((o - 4) / 8) * 8;
  const f = (i) => v.getFloat64(o + 8 * i, true);
  return { stamp: sec + nsec * 1e-9, p: [f(0), f(1), f(2)], q: [f(3), f(4), f(5), f(6)] };
}

const state = { connected: false, poses: 0, last: null, screen: null, channels: [] };
window.quadsim = state;

function place(pose) {
  const [x, y, z] = pose.p;
  const [qx, qy, qz, qw] = pose.q;
  quad.position.set(x, y, z);
  quad.quaternion.set(qx, qy, qz, qw);
  if (trailCount === TRAIL) {
    trailPositions.copyWithin(0, 3);
    trailCount -= 1;
  }
  trailPositions.set([x, y, z], trailCount * 3);
  trailCount += 1;
  trailGeometry.setDrawRange(0, trailCount);
  trailGeometry.attributes.position.needsUpdate = true;
}

function connect() {
  const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
  ws.binaryType = "arraybuffer";
  const subs = new Map();
  ws.onopen = () => { state.connected = true; statusEl.textContent = `connected to ${url}`; };
  ws.onclose = () => { state.connected = false; statusEl.textContent = "disconnected"; setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") {
      const msg = JSON.parse(ev.data);
      if (msg.op === "advertise") {
        for (const c of msg.channels) {
          state.channels.push(c.topic);
          if (c.topic === `${ns}/pose`) {
            subs.set(1, c.topic);
            ws.send(JSON.stringify({ op: "subscribe", subscriptions: [{ id: 1, channelId: c.id }] }));
          }
        }
      }
      return;
    }
    const data = new Uint8Array(ev.data);
    if (data[0] !== 1) return; // Message Data
    const dv = new DataView(ev.data);
    if (!subs.has(dv.getUint32(1, true))) return;
    state.last = poseFromCdr(data.subarray(13));
    state.poses += 1;
  };
}
connect();

function frame() {
  requestAnimationFrame(frame);
  if (state.last) {
    place(state.last);
    const [x, y, z] = state.last.p;
    // A fixed camera that keeps the start in view; the vehicle moves across the picture.
    if (!state.origin) {
      state.origin = [x, y, z];
      camera.position.set(x + 2.0, y - 6.5, z + 2.8);
      camera.lookAt(x + 2.0, y, z + 0.2);
      camera.updateMatrixWorld();
    }
    const s = new THREE.Vector3(x, y, z).project(camera);
    state.screen = [(s.x + 1) / 2 * window.innerWidth, (1 - s.y) / 2 * window.innerHeight];
    statusEl.textContent = `${ns}/pose t=${state.last.stamp.toFixed(3)} s  ` +
      `p=(${x.toFixed(2)}, ${y.toFixed(2)}, ${z.toFixed(2)})  ${state.poses} poses`;
  }
  renderer.render(scene, camera);
}
frame();
window.addEventListener("resize", () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});
