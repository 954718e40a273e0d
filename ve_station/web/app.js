// The VE station's page: both styluses, their trails, the remote as received and as
// predicted, the guiding forces and the link figures, from frames the station pushes over
// its WebSocket (/ws). Renders at the display rate with the newest frame; reconnects by
// itself. Units: mm (1 scene unit = 1 mm), N. See docs/ve_station.md.
import * as THREE from './three.module.js';

const ROLES = ['mentor', 'trainee'];
const COLOURS = { mentor: 0x4ea1ff, trainee: 0xff9d3b };
const TRAIL_S = 3.0;         // trail length, s
const TRAIL_POINTS = 600;    // at most this many points a trail
const FORCE_MM_PER_N = 10;   // arrow length per newton
// The OMNI's nominal workspace (hrtc Workspace defaults, configs/*.yaml workspace_*_mm).
const WORKSPACE_MIN = [-80, -60, -35];
const WORKSPACE_MAX = [80, 60, 35];

const token = new URLSearchParams(location.search).get('token') || '';

// State the browser tests read (tests/ve_station/web_page_test.mjs).
const ve = {
  connected: false, connects: 0, frames: 0, hello: null, frame: null, lastReply: null, replies: [],
  fps: 0, styluses: {}, errors: [],
  send: null,  // (line) => Promise of the reply; set once connected
};
window.__ve = ve;

// ---- scene ----------------------------------------------------------------------------
const container = document.getElementById('scene');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
container.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x101418);
const camera = new THREE.PerspectiveCamera(45, window.innerWidth / window.innerHeight, 1, 5000);
scene.add(new THREE.AmbientLight(0xffffff, 0.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(100, 200, 150);
scene.add(sun);

const size = WORKSPACE_MAX.map((v, i) => v - WORKSPACE_MIN[i]);
const centre = WORKSPACE_MAX.map((v, i) => (v + WORKSPACE_MIN[i]) / 2);
const box = new THREE.LineSegments(new THREE.EdgesGeometry(new THREE.BoxGeometry(...size)),
                                   new THREE.LineBasicMaterial({ color: 0x5a6570 }));
box.position.set(...centre);
scene.add(box);
const grid = new THREE.GridHelper(size[0], 16, 0x3a444e, 0x262d34);
grid.scale.set(1, 1, size[2] / size[0]);
grid.position.set(centre[0], WORKSPACE_MIN[1], centre[2]);
scene.add(grid);
scene.add(new THREE.AxesHelper(20));

// A simple orbit: drag to turn, wheel to zoom (no extra module to serve).
const orbit = { azimuth: 0.6, elevation: 0.45, distance: 210 };
function placeCamera() {
  const c = Math.cos(orbit.elevation);
  camera.position.set(centre[0] + orbit.distance * c * Math.sin(orbit.azimuth),
                      centre[1] + orbit.distance * Math.sin(orbit.elevation),
                      centre[2] + orbit.distance * c * Math.cos(orbit.azimuth));
  camera.lookAt(centre[0], centre[1], centre[2]);
}
// The figures take the left of the window: the scene is drawn shifted right of them.
function frameView() {
  const w = window.innerWidth;
  const h = window.innerHeight;
  camera.aspect = w / h;
  camera.setViewOffset(w, h, -Math.min(230, w * 0.22), 0, w, h);
  camera.updateProjectionMatrix();
  renderer.setSize(w, h);
}
frameView();
placeCamera();
let drag = null;
renderer.domElement.addEventListener('pointerdown', (e) => { drag = { x: e.clientX, y: e.clientY }; });
window.addEventListener('pointerup', () => { drag = null; });
window.addEventListener('pointermove', (e) => {
  if (!drag) return;
  orbit.azimuth -= (e.clientX - drag.x) * 0.01;
  orbit.elevation = Math.max(-1.4, Math.min(1.4, orbit.elevation + (e.clientY - drag.y) * 0.01));
  drag = { x: e.clientX, y: e.clientY };
  placeCamera();
});
renderer.domElement.addEventListener('wheel', (e) => {
  e.preventDefault();
  orbit.distance = Math.max(60, Math.min(2000, orbit.distance * Math.exp(e.deltaY * 0.001)));
  placeCamera();
}, { passive: false });
window.addEventListener('resize', frameView);

function makeTrail(colour) {
  const positions = new Float32Array(TRAIL_POINTS * 3);
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  geometry.setDrawRange(0, 0);
  const line = new THREE.Line(geometry, new THREE.LineBasicMaterial({ color: colour, transparent: true, opacity: 0.8 }));
  line.frustumCulled = false;
  scene.add(line);
  return { line, positions, points: [] };  // points: [{t, p:[x,y,z]}], oldest first
}

// One site's objects: its stylus (from the DDS poses), trail, force arrow; and, as seen
// from the other site, where it arrives (delayed) and where that site predicts it.
function makeSite(role) {
  const colour = COLOURS[role];
  const stylus = new THREE.Mesh(new THREE.SphereGeometry(5, 24, 16),
                                new THREE.MeshStandardMaterial({ color: colour, roughness: 0.4 }));
  const ghost = new THREE.Mesh(new THREE.SphereGeometry(5.5, 16, 12),
                               new THREE.MeshBasicMaterial({ color: 0xb0b0b0, wireframe: true }));
  const predicted = new THREE.Mesh(new THREE.OctahedronGeometry(5),
                                   new THREE.MeshBasicMaterial({ color: 0x7dff9a, wireframe: true }));
  const arrow = new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(), 1, colour, 4, 3);
  for (const o of [stylus, ghost, predicted, arrow]) { o.visible = false; scene.add(o); }
  return { role, stylus, ghost, predicted, arrow, trail: makeTrail(colour), history: [] };
}
const sites = Object.fromEntries(ROLES.map((r) => [r, makeSite(r)]));

// ---- frames -------------------------------------------------------------------------
const el = (id) => document.getElementById(id);
const fmt = (v, d = 1) => (v === null || v === undefined || Number.isNaN(v) ? '-' : Number(v).toFixed(d));
const frameTimes = [];  // receive times (ms) over the last second

function updateTrail(site, t, p) {
  const tr = site.trail;
  tr.points.push({ t, p });
  while (tr.points.length > TRAIL_POINTS || (tr.points.length && tr.points[0].t < t - TRAIL_S)) tr.points.shift();
  tr.points.forEach((q, i) => tr.positions.set(q.p, i * 3));
  tr.line.geometry.setDrawRange(0, tr.points.length);
  tr.line.geometry.attributes.position.needsUpdate = true;
}

// Where the link delivers `site` now, when the HRTC does not say (an HRTC older than
// VeStatus.received_remote): its pose T_d^max ago (the jitter buffer plays out at that
// constant delay), from this page's own history of the site's poses.
function delayedPosition(site, t, delayS) {
  const h = site.history;
  for (let i = h.length - 1; i >= 0; --i) if (h[i].t <= t - delayS) return h[i].p;
  return null;
}

let nextHud = 0;
function onFrame(f) {
  ve.frames += 1;
  ve.frame = f;
  const now = performance.now();
  // The figures are read, not watched: 10 updates a second spare the page's layout work.
  const hudDue = now >= nextHud;
  if (hudDue) nextHud = now + 100;
  frameTimes.push(now);
  while (frameTimes.length && frameTimes[0] < now - 1000) frameTimes.shift();
  const t = f.now_ns * 1e-9;
  const seen = {};
  for (const p of f.participants) {
    if (!sites[p.role] || seen[p.role]) continue;  // mentor and trainee; the first of each (mentor first)
    seen[p.role] = p;
  }
  for (const role of ROLES) {
    const site = sites[role];
    const p = seen[role];
    const has = !!(p && p.has_tool);
    site.stylus.visible = has;
    ve.styluses[role] = has ? { visible: true, position_mm: p.position_mm } : { visible: false };
    if (has) {
      site.stylus.position.set(...p.position_mm);
      updateTrail(site, t, p.position_mm);
      site.history.push({ t, p: p.position_mm });
      while (site.history.length && site.history[0].t < t - 5) site.history.shift();
      const force = new THREE.Vector3(...p.force_n);
      const n = force.length();
      site.arrow.visible = n > 0.02;
      if (site.arrow.visible) {
        site.arrow.position.set(...p.position_mm);
        site.arrow.setDirection(force.clone().normalize());
        site.arrow.setLength(Math.max(n * FORCE_MM_PER_N, 6), 4, 3);
      }
    } else {
      site.arrow.visible = false;
    }
    if (!hudDue) continue;
    const link = p ? p.link : null;
    el(`${role}-name`).textContent = p ? `${p.name}${p.local ? ' (here)' : ''}` : 'not in the session';
    el(`${role}-link`).textContent = p ? p.link_status : '-';
    el(`${role}-link`).className = p && p.link_status === 'up' ? 'good' : 'bad';
    el(`${role}-delay`).textContent = link ? `${fmt(link.delay_ms, 2)} ms ± ${fmt(link.jitter_ms, 2)}` : '-';
    el(`${role}-tdmax`).textContent = link ? `${fmt(link.td_max_ms, 2)} ms` : '-';
    const lossPct = link && link.received + link.lost > 0 ? (100 * link.lost) / (link.received + link.lost) : 0;
    el(`${role}-loss`).textContent = link ? `${link.lost} (${fmt(lossPct, 2)} %)` : '-';
    el(`${role}-late`).textContent = link ? `${link.late}` : '-';
    el(`${role}-predictor`).textContent = p && p.predictor ? p.predictor : '-';
    el(`${role}-force`).textContent = p ? `${fmt(Math.hypot(...p.force_n), 2)} N` : '-';
    el(`${role}-overruns`).textContent = p ? `${p.servo.overruns}` : '-';
    el(`${role}-dds`).textContent = p && !p.local ? `${fmt(p.rate_hz, 0)} Hz / ${fmt(p.dds_latency_ms.p99, 2)} ms` : p ? 'local' : '-';
  }
  // The remote as this site's HRTC receives it (measured: the sample its playout released,
  // before prediction) and as it predicts it.
  const h = f.hrtc;
  const remoteRole = h ? (h.role === 'mentor' ? 'trainee' : 'mentor') : null;
  ve.received = null;
  for (const role of ROLES) {
    const site = sites[role];
    const isRemote = role === remoteRole;
    site.predicted.visible = isRemote;
    site.ghost.visible = false;
    if (!isRemote) continue;
    site.predicted.position.set(...h.predicted_remote_mm);
    let delayed = h.received_remote_mm;
    ve.received = delayed ? { source: 'measured', position_mm: delayed, age_ms: h.received_remote_age_ms } : null;
    if (!delayed) {
      delayed = delayedPosition(site, t, (h.link.td_max_ms || h.link.delay_ms || 0) * 1e-3);
      if (delayed) ve.received = { source: 'reconstructed', position_mm: delayed, age_ms: null };
    }
    if (delayed) { site.ghost.position.set(...delayed); site.ghost.visible = true; }
  }
  ve.fps = frameTimes.length;
  if (!hudDue) return;
  el('received').textContent = !ve.received ? '-' : ve.received.source === 'measured'
    ? `${fmt(ve.received.age_ms, 1)} ms old (as the HRTC received it)`
    : 'reconstructed (this HRTC does not report it)';
  el('station').textContent = `telementor VE · ${f.station.role} '${f.station.name}'` +
    (f.station.observe ? ' (observer)' : f.station.hrtc_connected ? ' · HRTC connected' : ' · HRTC NOT connected');
  const s = f.session;
  el('mentoring').textContent = s.mentoring ? 'mentoring (guiding force on)' : 'not mentoring';
  el('mentoring').className = s.mentoring ? 'good' : '';
  el('tracking').textContent = f.tracking_error_mm === null ? '-' : `${fmt(f.tracking_error_mm, 2)} mm`;
  el('fps').textContent = `${ve.fps}/s`;
}

// ---- connection and commands ----------------------------------------------------------
let socket = null;
let nextId = 1;
const pending = new Map();  // id -> resolve
let retryMs = 250;

function logReply(text, ok) {
  const line = document.createElement('div');
  line.textContent = text;
  line.className = ok ? 'good' : 'bad';
  const box = el('replies');
  box.prepend(line);
  while (box.childElementCount > 20) box.lastChild.remove();
}

function send(line) {
  return new Promise((resolve) => {
    if (!socket || socket.readyState !== WebSocket.OPEN) { resolve({ ok: false, text: 'not connected' }); return; }
    const id = nextId++;
    pending.set(id, resolve);
    socket.send(JSON.stringify({ type: 'command', id, line }));
  });
}
ve.send = send;

function connect() {
  const url = `ws://${location.host}/ws${token ? `?token=${encodeURIComponent(token)}` : ''}`;
  socket = new WebSocket(url);
  socket.onopen = () => {
    ve.connected = true;
    ve.connects += 1;
    retryMs = 250;
    el('conn').textContent = 'live';
    el('conn').className = 'good';
  };
  socket.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === 'frame') onFrame(m);
    else if (m.type === 'hello') {
      ve.hello = m;
      el('commands').hidden = !m.commands;
      el('readonly').hidden = m.commands;
      el('readonly').textContent = `read-only: ${m.read_only_reason}`;
    } else if (m.type === 'reply') {
      ve.lastReply = m;
      ve.replies.push(m);
      logReply(m.text, m.ok);
      const resolve = pending.get(m.id);
      if (resolve) { pending.delete(m.id); resolve(m); }
    }
  };
  socket.onclose = () => {
    ve.connected = false;
    el('conn').textContent = 'reconnecting…';
    el('conn').className = 'bad';
    for (const resolve of pending.values()) resolve({ ok: false, text: 'connection lost' });
    pending.clear();
    setTimeout(connect, retryMs);
    retryMs = Math.min(retryMs * 2, 2000);
  };
}

el('cmd-start').onclick = () => send('start');
el('cmd-stop').onclick = () => send('stop');
el('cmd-set-predictor').onclick = () => send(`predictor ${el('cmd-predictor').value}`);
el('cmd-gains').onclick = () => send(`gains ${el('cmd-kp').value} ${el('cmd-kd').value}`);
el('cmd-form').onsubmit = (e) => {
  e.preventDefault();
  const line = el('cmd-line').value.trim();
  if (line) send(line);
};

function render() {
  renderer.render(scene, camera);
  requestAnimationFrame(render);
}
connect();
requestAnimationFrame(render);
