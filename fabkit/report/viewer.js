// fabkit fold viewer: folds the structure between the stacked state (t = 0) and the 3D state
// (t = 1). With an unfolding plan (unfold.json, data.plan) t runs through the plan's frames and
// each hinge turns by the plan's angle q_h (the tree kinematics of fabkit.unfold/1); without
// one, the straight unfolding of fabkit.kinematics.unfold_frames (q_h = t * (folded - stacked)):
//   T_c(t) = T_p(t) T_p(0)^-1 R(axis, q_h) T_c(0), breadth-first from the root (a plan's
//   root, when it is another panel, is then moved back to where it was printed).
// Data (computed in Python, embedded as JSON in #fabkit-data): row-major 4x4 stacked frames of
// every panel, each hinge's axis point, direction and angles, the panel box and colours.
// URL hash: #t=0.5 sets the slider; #input=0.5 sets it as a user would (an "input" event);
// #step=3 shows the state after step 3 of the plan;
// "&probe" writes the panel centres at the current t into data-probe (for tests).
import * as THREE from "three";

const root = document.documentElement;
const data = JSON.parse(document.getElementById("fabkit-data").textContent);
const canvas = document.getElementById("fold-canvas");
const slider = document.getElementById("fold-slider");
const label = document.getElementById("fold-value");
const play = document.getElementById("fold-play");
const n = data.frames.length;
const stepText = document.getElementById("fold-step");

function matrixOf(rowMajor) {
  const m = new THREE.Matrix4();
  m.set(...rowMajor);
  return m;
}

const frames0 = data.frames.map(matrixOf);
const inverse0 = frames0.map((m) => m.clone().invert());
const byParent = Array.from({ length: n }, () => []);
data.hinges.forEach((h, index) => {
  byParent[h.parent].push({
    index,
    child: h.child,
    point: new THREE.Vector3(...h.point),
    axis: new THREE.Vector3(...h.direction).normalize(),
    delta: h.folded - h.stacked,
  });
});

// The unfolding plan (unfold.json, thinned): t in [0, 1] runs through its frames; every
// hinge turns as the plan says, step by step. Without a plan, all hinges turn together.
const plan = data.plan || null;
const angles = new Float64Array(data.hinges.length);
function anglesAt(t) {
  if (!plan) {
    for (const list of byParent) for (const h of list) angles[h.index] = t * h.delta;
    return angles;
  }
  const last = plan.frames.length - 1;
  const u = t * last;
  const i = Math.min(last, Math.floor(u));
  const j = Math.min(last, i + 1);
  const w = u - i;
  const a = plan.frames[i], b = plan.frames[j];
  plan.columns.forEach((h, c) => { angles[h] = a[c] + (b[c] - a[c]) * w; });
  return angles;
}
function stepAt(t) {
  if (!plan || !plan.steps.length) return -1;
  const u = t * (plan.frames.length - 1);
  for (let k = 0; k < plan.steps.length; k++) if (u <= plan.steps[k].end + 1e-9) return k;
  return plan.steps.length - 1;
}

const current = frames0.map((m) => m.clone());
const tmpR = new THREE.Matrix4();
const tmpT = new THREE.Matrix4();

// Rotation by `angle` about the line through `point` along unit `axis`.
function rotationAbout(point, axis, angle, out) {
  out.makeTranslation(point.x, point.y, point.z);
  out.multiply(tmpR.makeRotationAxis(axis, angle));
  out.multiply(tmpT.makeTranslation(-point.x, -point.y, -point.z));
  return out;
}

const rot = new THREE.Matrix4();
const anchor = new THREE.Matrix4();
const tmpA = new THREE.Matrix4();
export function framesAt(t) {
  const ang = anglesAt(t);
  current[data.root].copy(frames0[data.root]);
  const order = [data.root];
  for (let i = 0; i < order.length; i++) {
    const p = order[i];
    for (const h of byParent[p]) {
      rotationAbout(h.point, h.axis, ang[h.index], rot);
      // T_c(t) = T_p(t) T_p(0)^-1 R T_c(0)
      current[h.child].copy(current[p]).multiply(inverse0[p]).multiply(rot).multiply(frames0[h.child]);
      order.push(h.child);
    }
  }
  // a plan keeps its own root where it was printed: move the whole so that it is there
  // (T_i' = T_r(0) T_r(t)^-1 T_i(t); fabkit.unfold/1 fixes the plan's root)
  if (plan && plan.root !== data.root) {
    anchor.copy(frames0[plan.root]).multiply(tmpA.copy(current[plan.root]).invert());
    for (const m of current) m.premultiply(anchor);
  }
  return current;
}

// --- scene ---------------------------------------------------------------------------
let renderer;
try {
  renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
} catch (err) {
  root.setAttribute("data-status", "nowebgl");
  document.getElementById("fold-message").textContent =
    "This browser has no WebGL, so the fold viewer cannot draw; the pictures below show the same states.";
  throw err;
}
renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf4f5f7);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8f99, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(0.4, -0.7, 1.0);
scene.add(sun);

const { edge, thickness } = data.box;
const geometry = new THREE.BoxGeometry(edge, edge, thickness);
geometry.translate(edge / 2, edge / 2, thickness / 2);
// BoxGeometry groups: +x, -x, +y, -y, +z (the panel's front), -z (its back)
const front = new THREE.MeshLambertMaterial({ color: 0xffffff });
const other = new THREE.MeshLambertMaterial({ color: 0x9a9a9a });
const materials = [other, other, other, other, front, other];
const mesh = new THREE.InstancedMesh(geometry, materials, n);
const color = new THREE.Color();
for (let i = 0; i < n; i++) {
  color.setRGB(...data.colors[i], THREE.SRGBColorSpace);
  mesh.setColorAt(i, color);
}
mesh.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
// The world group turns by a growing part of `upright` so that the 3D state ends in the
// model's own orientation (a view rotation only: the frames are those of unfold_frames).
const world = new THREE.Group();
world.add(mesh);
scene.add(world);
// with a plan, the shape the plan ends in (its root kept where it was printed)
const u = (data.plan && data.plan.upright) || data.upright;
const uprightQ = new THREE.Quaternion().setFromRotationMatrix(
  new THREE.Matrix4().set(u[0], u[1], u[2], 0, u[3], u[4], u[5], 0, u[6], u[7], u[8], 0, 0, 0, 0, 1));
const identityQ = new THREE.Quaternion();

const camera = new THREE.PerspectiveCamera(35, 1, 0.01, 1000);
camera.up.set(0, 0, 1);
const target = new THREE.Vector3(...data.bounds.center);
const fitDistance = (radius) => Math.max(radius, edge) / Math.sin((35 / 2) * Math.PI / 180) * 1.08;
const view = { azim: -0.95, elev: 0.5, zoom: 1, dist: fitDistance(data.bounds.radius) };

// Frame what is there at this t: the centre and radius of the panels' corners.
const corner = new THREE.Vector3();
function fit(fr) {
  const lo = [Infinity, Infinity, Infinity];
  const hi = [-Infinity, -Infinity, -Infinity];
  const pts = [];
  world.updateMatrixWorld(true);
  for (let i = 0; i < n; i++) {
    for (const [x, y] of [[0, 0], [edge, edge]]) {
      corner.set(x, y, thickness / 2).applyMatrix4(fr[i]).applyMatrix4(world.matrixWorld);
      pts.push(corner.x, corner.y, corner.z);
      lo[0] = Math.min(lo[0], corner.x); hi[0] = Math.max(hi[0], corner.x);
      lo[1] = Math.min(lo[1], corner.y); hi[1] = Math.max(hi[1], corner.y);
      lo[2] = Math.min(lo[2], corner.z); hi[2] = Math.max(hi[2], corner.z);
    }
  }
  target.set((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
  let r2 = 0;
  for (let k = 0; k < pts.length; k += 3) {
    const dx = pts[k] - target.x, dy = pts[k + 1] - target.y, dz = pts[k + 2] - target.z;
    r2 = Math.max(r2, dx * dx + dy * dy + dz * dz);
  }
  view.dist = fitDistance(Math.sqrt(r2));
}

function placeCamera() {
  const ce = Math.cos(view.elev);
  const dist = view.dist * view.zoom;
  camera.position.set(
    target.x + dist * ce * Math.cos(view.azim),
    target.y + dist * ce * Math.sin(view.azim),
    target.z + dist * Math.sin(view.elev),
  );
  camera.lookAt(target);
}

function resize() {
  const w = canvas.clientWidth || 800;
  const h = canvas.clientHeight || 500;
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}

let t = 0;
function draw() {
  placeCamera();
  renderer.render(scene, camera);
}

// The one function every control calls: the slider's input handler, the hash and Play.
function setT(value) {
  t = Math.min(1, Math.max(0, Number(value) || 0));
  const fr = framesAt(t);
  for (let i = 0; i < n; i++) mesh.setMatrixAt(i, fr[i]);
  mesh.instanceMatrix.needsUpdate = true;
  world.quaternion.slerpQuaternions(identityQ, uprightQ, t);
  fit(fr);
  slider.value = String(t);
  label.textContent = t.toFixed(2);
  root.setAttribute("data-t", t.toFixed(4));
  const k = stepAt(t);
  if (stepText) {
    stepText.textContent = k < 0 ? "" : (t <= 0 ? "Stacked, as printed. " : "") +
      `Step ${k + 1} of ${plan.steps.length}: ${plan.steps[k].text}`;
    root.setAttribute("data-step", String(k + 1));
  }
  root.setAttribute("data-set-count", String(Number(root.getAttribute("data-set-count") || 0) + 1));
  draw();
  if (probing) writeProbe();
}
window.fabkitSetT = setT;
window.fabkitFramesAt = framesAt;

slider.addEventListener("input", () => {
  root.setAttribute("data-last-call", "input");
  setT(slider.value);
});

// Play: fold back and forth.
let playing = false;
let last = 0;
function step(now) {
  if (!playing) return;
  const dt = last ? (now - last) / 1000 : 0;
  last = now;
  let next = t + dt * 0.25 * direction;
  if (next >= 1 || next <= 0) direction = -direction;
  next = Math.min(1, Math.max(0, next));
  setT(next);
  requestAnimationFrame(step);
}
let direction = 1;
play.addEventListener("click", () => {
  playing = !playing;
  play.textContent = playing ? "Pause" : "Play";
  if (playing) {
    if (t >= 1) direction = -1;
    if (t <= 0) direction = 1;
    last = 0;
    requestAnimationFrame(step);
  }
});

// Orbit: drag turns, wheel zooms, double click resets; the camera frames the panels at every t.
let dragging = null;
canvas.addEventListener("pointerdown", (e) => {
  dragging = { x: e.clientX, y: e.clientY };
  canvas.setPointerCapture(e.pointerId);
});
canvas.addEventListener("pointermove", (e) => {
  if (!dragging) return;
  view.azim -= (e.clientX - dragging.x) * 0.01;
  view.elev = Math.min(1.55, Math.max(-1.55, view.elev + (e.clientY - dragging.y) * 0.01));
  dragging = { x: e.clientX, y: e.clientY };
  draw();
});
canvas.addEventListener("pointerup", () => { dragging = null; });
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  view.zoom = Math.min(20, Math.max(0.05, view.zoom * Math.exp(e.deltaY * 0.001)));
  draw();
}, { passive: false });
canvas.addEventListener("dblclick", () => {
  view.azim = -0.95; view.elev = 0.5; view.zoom = 1;
  draw();
});
window.addEventListener("resize", () => { resize(); draw(); });

// --- URL hash --------------------------------------------------------------------------
let probing = false;
function writeProbe() {
  const fr = framesAt(t);
  const c = new THREE.Vector3();
  const out = [];
  for (let i = 0; i < n; i++) {
    c.set(edge / 2, edge / 2, thickness / 2).applyMatrix4(fr[i]);
    out.push([+c.x.toFixed(5), +c.y.toFixed(5), +c.z.toFixed(5)]);
  }
  root.setAttribute("data-probe", JSON.stringify(out));
}

// t at the end of step k (1-based), the state its guide picture shows
function stepEndT(k) {
  return plan.steps[k - 1].end / Math.max(1, plan.frames.length - 1);
}

function applyHash() {
  const params = new URLSearchParams(location.hash.replace(/^#/, ""));
  probing = params.has("probe");
  if (params.has("step") && plan) {
    root.setAttribute("data-last-call", "hash");
    const k = Math.min(plan.steps.length, Math.max(1, Number(params.get("step")) || 1));
    setT(stepEndT(k));
  } else if (params.has("input")) {
    slider.value = params.get("input");
    slider.dispatchEvent(new Event("input", { bubbles: true }));
  } else if (params.has("t")) {
    root.setAttribute("data-last-call", "hash");
    setT(params.get("t"));
  } else if (probing) {
    writeProbe();
  }
}
window.addEventListener("hashchange", applyHash);

// The unfolding guide: a small picture of the state after every step, drawn once with a
// second renderer into each <img class="guide-pic" data-step="k">.
function drawGuide() {
  const pics = document.querySelectorAll("img.guide-pic");
  if (!plan || !pics.length) return;
  const small = document.createElement("canvas");
  small.width = 240;
  small.height = 170;
  const r2 = new THREE.WebGLRenderer({ canvas: small, antialias: true, preserveDrawingBuffer: true });
  const cam = camera.clone();
  cam.aspect = small.width / small.height;
  cam.updateProjectionMatrix();
  const keep = t;
  let drawn = 0;
  for (const img of pics) {
    const k = Number(img.getAttribute("data-step"));
    const tk = stepEndT(k);
    const fr = framesAt(tk);
    for (let i = 0; i < n; i++) mesh.setMatrixAt(i, fr[i]);
    mesh.instanceMatrix.needsUpdate = true;
    world.quaternion.slerpQuaternions(identityQ, uprightQ, tk);
    fit(fr);
    const ce = Math.cos(view.elev);
    cam.position.set(target.x + view.dist * ce * Math.cos(view.azim),
      target.y + view.dist * ce * Math.sin(view.azim), target.z + view.dist * Math.sin(view.elev));
    cam.lookAt(target);
    r2.render(scene, cam);
    img.src = small.toDataURL("image/png");
    drawn++;
  }
  r2.dispose();
  root.setAttribute("data-guide", String(drawn));
  setT(keep);
}

resize();
setT(0);
drawGuide();
applyHash();
const r = canvas.getBoundingClientRect();
root.setAttribute("data-canvas-rect",
  JSON.stringify([Math.round(r.left), Math.round(r.top), Math.round(r.width), Math.round(r.height)]));
root.setAttribute("data-status", "ready");
