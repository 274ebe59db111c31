// The HTML report's 3-D view (fixverify/report/page.py embeds the bundle built from this
// file). Everything it shows comes from the page: the scene as a GLB (base64) and a JSON
// block with the contacts and trials. It makes no request.
//
//   FV.start(container, glbBase64, meta) -> viewer
//
// meta = {size, unit, pin_length, colours: {locator, clamp, hole}, contacts: [{name, role, point, normal,
//         radius, colour, node, end, label}], trials: [{label, forces: [N per contact]}]}
// The scene's nodes are named "part" and by the contacts' names (c1..c7), as the table,
// the pictures, the fixture file and the JSON report name them; ``node``, when given, is
// the node's name as three.js keeps it (it drops . : / [ ] from names). ``end`` is where
// the contact's label goes (default: pin_length out along the normal); a contact of a pin
// in a hole is a stretch of that pin, and only its last stretch has a ``label`` (the
// pin's name; the others have label "").
import {
  AmbientLight, ArrowHelper, Box3, Color, DirectionalLight, DoubleSide, Group,
  MeshStandardMaterial, PerspectiveCamera, Raycaster, Scene, Vector2, Vector3,
  WebGLRenderer,
} from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';

function decode(b64) {
  const s = atob(b64);
  const out = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
  return out.buffer;
}

function el(tag, attrs, text) {
  const e = document.createElement(tag);
  Object.entries(attrs || {}).forEach(([k, v]) => e.setAttribute(k, v));
  if (text !== undefined) e.textContent = text;
  return e;
}

export function start(container, glbBase64, meta) {
  const state = { ready: false, frames: 0, error: null, framed: null, trial: -1 };
  window.fixverifyViewer = state;
  const width = container.clientWidth || 800;
  const height = Math.round(width * 0.6);
  const stage = el('div', { class: 'fv-stage', style: `position:relative;width:${width}px;height:${height}px` });
  container.appendChild(stage);
  let renderer;
  try {
    renderer = new WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  } catch (err) {
    state.error = 'WebGL is not available in this browser: ' + err.message;
    stage.appendChild(el('p', {}, state.error + ' (the pictures below show the fixture).'));
    return state;
  }
  renderer.setPixelRatio(1);
  renderer.setSize(width, height);
  renderer.setClearColor(new Color(0xf4f5f7));
  renderer.domElement.setAttribute('data-fv', 'canvas');
  stage.appendChild(renderer.domElement);

  const scene = new Scene();
  const camera = new PerspectiveCamera(35, width / height, meta.size * 0.01, meta.size * 100);
  scene.add(new AmbientLight(0xffffff, 1.1));
  const key = new DirectionalLight(0xffffff, 1.8);
  camera.add(key);  // the key light moves with the camera: every face the user looks at is lit
  key.position.set(0.4, 0.6, 1.0);
  scene.add(camera);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.enableDamping = false;

  const labels = el('div', { style: 'position:absolute;left:0;top:0;pointer-events:none' });
  stage.appendChild(labels);
  const tip = el('div', { class: 'fv-tip', style: 'position:absolute;display:none;background:#fff;border:1px solid #888;padding:2px 6px;font-size:12px;pointer-events:none' });
  stage.appendChild(tip);

  const pins = [];
  const partMeshes = [];
  const normals = new Group();
  const forces = new Group();
  scene.add(normals, forces);

  // Arrows are drawn through the part (an inward normal lies inside it).
  function xray(arrow) {
    arrow.traverse((o) => {
      if (o.material) { o.material.depthTest = false; o.material.transparent = true; o.material.opacity = 0.85; }
      o.renderOrder = 10;
    });
    return arrow;
  }

  function render() {
    renderer.render(scene, camera);
    placeLabels();
    state.frames += 1;
  }

  // A label is solid where its pin's outer end is in sight, faint where the part hides it.
  const sight = new Raycaster();
  function placeLabels() {
    const v = new Vector3();
    pins.forEach((p) => {
      v.copy(p.end).project(camera);
      p.label.style.left = `${((v.x + 1) / 2) * width + 4}px`;
      p.label.style.top = `${((1 - v.y) / 2) * height - 8}px`;
      p.label.style.display = v.z < 1 && !p.hidden ? 'block' : 'none';
      const to = p.end.clone().sub(camera.position);
      const far = to.length();
      sight.set(camera.position, to.normalize());
      sight.far = far * 0.999;
      p.label.style.opacity = partMeshes.length && sight.intersectObjects(partMeshes, false).length ? '0.35' : '1';
    });
  }

  function frameAll() {
    const box = new Box3().setFromObject(scene);
    const centre = box.getCenter(new Vector3());
    const radius = box.getSize(new Vector3()).length() / 2;
    const dir = new Vector3(1.0, -1.4, 0.9).normalize();
    controls.target.copy(centre);
    camera.position.copy(centre).addScaledVector(dir, radius / Math.tan((camera.fov * Math.PI) / 360));
    camera.up.set(0, 0, 1);
    controls.update();
    state.framed = null;
    render();
  }

  function framePin(k) {
    const c = meta.contacts[k];
    const p = new Vector3(...c.point);
    const out = new Vector3(...c.normal).negate();
    // look at the contact from outside, a little off its axis so the pin shows its length
    const side = Math.abs(out.z) < 0.9 ? new Vector3(0, 0, 1) : new Vector3(1, 0, 0);
    const dir = out.clone().multiplyScalar(0.8).add(side.cross(out).normalize().multiplyScalar(0.6)).normalize();
    controls.target.copy(p);
    camera.position.copy(p).addScaledVector(dir, meta.size * 0.9);
    controls.update();
    state.framed = k;
    render();
  }

  function showTrial(t) {
    forces.clear();
    state.trial = t;
    if (t >= 0) {
      const f = meta.trials[t].forces;
      const top = Math.max(...f, 1e-300);
      meta.contacts.forEach((c, k) => {
        if (!(f[k] > 0)) return;
        const n = new Vector3(...c.normal);
        const len = (0.05 + 0.3 * (f[k] / top)) * meta.size;
        const from = new Vector3(...c.point).addScaledVector(n, -len);
        forces.add(xray(new ArrowHelper(n, from, len, 0x1565c0, 0.25 * len, 0.12 * len)));
      });
    }
    render();
  }

  function hover(ev) {
    const r = renderer.domElement.getBoundingClientRect();
    const ray = new Raycaster();
    ray.setFromCamera(new Vector2(((ev.clientX - r.left) / width) * 2 - 1, -((ev.clientY - r.top) / height) * 2 + 1), camera);
    const hit = ray.intersectObjects(pins.map((p) => p.object), true)[0];
    const k = hit ? pins.findIndex((p) => p.object === hit.object || p.object.getObjectById(hit.object.id)) : -1;
    if (k < 0) { tip.style.display = 'none'; return; }
    const c = meta.contacts[k];
    let text = `${c.name}: ${c.role}, pin radius ${c.radius.toPrecision(3)} ${meta.unit}`;
    if (state.trial >= 0) text += `, force ${meta.trials[state.trial].forces[k].toPrecision(3)} N`;
    tip.textContent = text;
    tip.style.left = `${ev.clientX - r.left + 12}px`;
    tip.style.top = `${ev.clientY - r.top + 12}px`;
    tip.style.display = 'block';
  }

  // Show or hide a layer: 'part', 'pins', 'normals' or 'forces'.
  function show(which, visible) {
    const layers = { part: partMeshes, pins: pins.map((p) => p.object), normals: [normals], forces: [forces] };
    layers[which].forEach((o) => { o.visible = visible; });
    render();
  }

  function buildControls() {
    const bar = el('div', { class: 'fv-bar', style: 'margin:6px 0' });
    const all = el('button', { type: 'button', 'data-fv': 'all' }, 'whole part');
    all.onclick = frameAll;
    bar.appendChild(all);
    meta.contacts.forEach((c, k) => {
      const b = el('button', { type: 'button', 'data-fv': 'pin', 'data-pin': c.name, title: `frame ${c.name} (${c.role})` }, c.name);
      b.style.borderColor = c.colour;
      b.onclick = () => framePin(k);
      bar.appendChild(b);
    });
    const nlab = el('label', { style: 'margin-left:1em' });
    const nbox = el('input', { type: 'checkbox', 'data-fv': 'normals' });
    nbox.checked = true;
    nbox.onchange = () => show('normals', nbox.checked);
    nlab.append(nbox, ' contact normals');
    bar.appendChild(nlab);
    if (meta.trials.length) {
      const sel = el('select', { 'data-fv': 'trial', style: 'margin-left:1em' });
      sel.appendChild(el('option', { value: '-1' }, 'contact forces: none'));
      meta.trials.forEach((t, i) => sel.appendChild(el('option', { value: String(i) }, `forces: ${t.label}`)));
      sel.onchange = () => showTrial(Number(sel.value));
      bar.appendChild(sel);
    }
    container.insertBefore(bar, stage);
    const key = el('div', { style: 'font-size:85%;color:#444;margin:4px 0' });
    key.innerHTML = `<span style="color:${meta.colours.locator}">&#9632;</span> locator pin &nbsp; `
      + `<span style="color:${meta.colours.clamp}">&#9632;</span> clamp pin &nbsp; `
      + (meta.colours.hole ? `<span style="color:${meta.colours.hole}">&#9632;</span> pin in a hole &nbsp; ` : '')
      + '<span style="color:#2e7d32">&#8594;</span> inward normal (drawn through the part) &nbsp; '
      + '<span style="color:#1565c0">&#8594;</span> contact force of the chosen trial (length by force, largest 0.35 L)';
    container.appendChild(key);
  }

  const onLoad = (gltf) => {
    const root = gltf.scene;
    scene.add(root);
    const part = root.getObjectByName('part');
    if (part) {
      part.traverse((o) => {
        if (!o.isMesh) return;
        o.material = new MeshStandardMaterial({ color: 0xa8b5c7, flatShading: true, side: DoubleSide, metalness: 0.0, roughness: 0.8 });
        partMeshes.push(o);
      });
    }
    meta.contacts.forEach((c) => {
      const object = root.getObjectByName(c.node || c.name);
      if (!object) throw new Error(`the scene has no node ${c.node || c.name}`);
      object.traverse((o) => {
        if (o.isMesh) o.material = new MeshStandardMaterial({ color: new Color(c.colour), emissive: new Color(c.colour), emissiveIntensity: 0.45, roughness: 0.6 });
      });
      const n = new Vector3(...c.normal);
      const text = c.label === undefined ? c.name : c.label;
      const label = el('span', { style: `position:absolute;font:bold 12px sans-serif;color:#222;background:rgba(255,255,255,.8);border:1px solid ${c.colour};padding:0 3px` }, text);
      labels.appendChild(label);
      const end = c.end ? new Vector3(...c.end) : new Vector3(...c.point).addScaledVector(n, -meta.pin_length);
      pins.push({ object, label, end, hidden: text === '' });
      const len = 0.12 * meta.size;
      normals.add(xray(new ArrowHelper(n, new Vector3(...c.point), len, 0x2e7d32, 0.25 * len, 0.12 * len)));
    });
    buildControls();
    controls.addEventListener('change', render);
    renderer.domElement.addEventListener('pointermove', hover);
    frameAll();
    state.ready = true;
  };
  const onError = (err) => {
    state.error = String(err && err.message ? err.message : err);
    stage.appendChild(el('p', {}, 'The 3-D view could not be built: ' + state.error));
  };
  try {
    new GLTFLoader().parse(decode(glbBase64), '', (g) => { try { onLoad(g); } catch (e) { onError(e); } }, onError);
  } catch (err) {
    onError(err);
  }
  state.frame = framePin;
  state.frameAll = frameAll;
  state.showTrial = showTrial;
  state.show = show;
  state.camera = () => camera.position.toArray().concat(controls.target.toArray());
  return state;
}
