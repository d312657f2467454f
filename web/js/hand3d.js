// The 21-DoF hand (SPEC §1) drawn from its joint positions, as the server computes them
// (points_cm: per station, its segment's start and end). Three.js when WebGL is there, orbitable
// with the mouse or the arrow keys; otherwise a flat dorsal view on a 2D canvas.
import * as THREE from '../vendor/three.module.js';

const COLOURS = [0x0072b2, 0xd55e00, 0x009e73, 0xcc79a7];  // Okabe–Ito
const DARK_COLOURS = [0x56b4e9, 0xe69f00, 0x009e73, 0xcc79a7];  // the same palette's light ones
const GHOST = 0x8c8c8c;  // a see-through hand over another
const SPACING_CM = 14;  // hands side by side, across the screen from whichever side it is seen
// Segment radii (cm) at the proximal and distal ends, by station (SPEC §1: 1 REF, then three a
// digit): digits taper towards their tips; REF is drawn as the palm instead.
const RADII = [null, [1.0, 0.9], [0.85, 0.75], [0.75, 0.65],
  ...[0, 1, 2, 3].flatMap((f) => [[0.85 - 0.05 * f, 0.75 - 0.05 * f], [0.75 - 0.05 * f, 0.65 - 0.05 * f], [0.65 - 0.05 * f, 0.5 - 0.04 * f]])];
const PALM_HALF_WIDTH_CM = 3.0;  // the wrist's half breadth, across the hand
// The nominal hand's span from the index to the little knuckle (api/src/figures/hand.cpp): a
// hand drawn broader or narrower (the participant's) has its segments and palm as much thicker.
const KNUCKLE_SPAN_CM = Math.hypot(8.5 - 7.5, 2.2 + 3.4);
// Standard views (orbit angles about the hand's own axes: +x fingers, +y thumb side, +z dorsum).
export const VIEWS = {
  dorsal: { theta: -Math.PI / 2, phi: 0.05 },  // from above the back of the hand
  radial: { theta: Math.PI / 2, phi: Math.PI / 2 - 0.15 },  // from the thumb side
  own: { theta: Math.PI, phi: 0.9 },  // the participant's: from behind the wrist, above
};

export class HandView {
  // `dark`: drawn on a dark ground (the cue screen), its hands in lighter colours.
  constructor(container, { dark = false } = {}) {
    this.container = container;
    this.ground = dark ? 0x161616 : 0xffffff;
    this.colours = dark ? DARK_COLOURS : COLOURS;
    this.hands = new Map();  // label → {index, points}
    this.slots = new Map();  // label → its place and colour, kept when it comes back
    this.framesDrawn = 0;
    this.legend = document.createElement('p');
    this.legend.className = 'legend';
    container.after(this.legend);
    this.empty = document.createElement('p');  // what the view waits for, when it shows nothing
    this.empty.className = 'hand-empty';
    this.empty.hidden = true;
    container.append(this.empty);
    try {
      this.renderer = new THREE.WebGLRenderer({ antialias: true });
      this.renderer.setPixelRatio(Math.min(2, window.devicePixelRatio || 1));
    } catch {
      this.renderer = null;
    }
    if (this.renderer) this.initGl();
    else this.init2d();
    this.resize();
    this.observer = new ResizeObserver(() => this.resize());
    this.observer.observe(container);
  }

  // Frees the WebGL context (browsers keep only a few) when the page goes.
  dispose() {
    this.observer.disconnect();
    for (const label of [...this.hands.keys()]) this.setHand(label, null);
    if (this.renderer) {
      for (const b of this.bones) b?.dispose();
      this.joint.dispose();
      this.renderer.dispose();
      this.renderer.forceContextLoss();
    }
  }

  initGl() {
    this.container.append(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(this.ground);
    this.scene.add(new THREE.AmbientLight(0xffffff, 0.6));
    const sun = new THREE.DirectionalLight(0xffffff, 0.9);
    sun.position.set(10, -10, 30);
    this.scene.add(sun);
    this.camera = new THREE.PerspectiveCamera(40, 1, 1, 500);
    this.orbit = { ...VIEWS.own, radius: 24 };
    const el = this.renderer.domElement;
    el.tabIndex = 0;
    el.setAttribute('aria-label', 'hand view: drag or use the arrow keys to turn it, + and - to zoom');
    let drag = null;
    el.addEventListener('pointerdown', (e) => { drag = [e.clientX, e.clientY]; el.setPointerCapture(e.pointerId); });
    el.addEventListener('pointerup', () => { drag = null; });
    el.addEventListener('pointermove', (e) => {
      if (!drag) return;
      this.turn((e.clientX - drag[0]) * 0.01, (e.clientY - drag[1]) * 0.01);
      drag = [e.clientX, e.clientY];
    });
    el.addEventListener('wheel', (e) => { e.preventDefault(); this.zoom(e.deltaY > 0 ? 1.1 : 0.9); }, { passive: false });
    el.addEventListener('keydown', (e) => {
      const keys = { ArrowLeft: [-0.1, 0], ArrowRight: [0.1, 0], ArrowUp: [0, -0.1], ArrowDown: [0, 0.1] };
      if (keys[e.key]) { this.turn(...keys[e.key]); e.preventDefault(); }
      if (e.key === '+') this.zoom(0.9);
      if (e.key === '-') this.zoom(1.1);
    });
    // One unit-length cylinder per station, tapered: its top (+y) is the segment's distal end.
    this.bones = RADII.map((r) => (r ? new THREE.CylinderGeometry(r[1], r[0], 1, 14) : null));
    this.joint = new THREE.SphereGeometry(1, 14, 10);
    const views = document.createElement('p');
    views.className = 'hand-views';
    for (const [name, label, said] of [['dorsal', 'Dorsal', 'dorsal'], ['radial', 'Radial', 'radial'],
      ['own', 'Own view', "the participant's own"]]) {
      const b = document.createElement('button');
      b.type = 'button';
      b.textContent = label;
      b.setAttribute('aria-label', `${said} view of the hand`);
      b.addEventListener('click', () => this.view(name));
      views.append(b);
    }
    this.legend.before(views);
  }

  // Turns to one of the standard views, keeping the zoom.
  view(name) {
    Object.assign(this.orbit, VIEWS[name]);
    this.draw();
  }

  // Says why nothing is drawn (e.g. before boresight); null when hands are shown.
  setEmpty(text) {
    this.empty.textContent = text ?? '';
    this.empty.hidden = !text;
  }

  init2d() {
    this.canvas = document.createElement('canvas');
    this.canvas.setAttribute('role', 'img');
    this.canvas.setAttribute('aria-label', 'hand, dorsal view');
    this.container.append(this.canvas);
  }

  turn(dTheta, dPhi) {
    this.orbit.theta += dTheta;
    this.orbit.phi = Math.min(Math.PI - 0.05, Math.max(0.05, this.orbit.phi + dPhi));
    this.draw();
  }

  zoom(f) {
    this.orbit.radius = Math.min(200, Math.max(10, this.orbit.radius * f));
    this.draw();
  }

  resize() {
    const w = this.container.clientWidth || 400;
    const h = this.container.clientHeight || 300;
    if (this.renderer) {
      this.renderer.setSize(w, h);
      this.camera.aspect = w / h;
      this.camera.updateProjectionMatrix();
    } else {
      this.canvas.width = w;
      this.canvas.height = h;
    }
    this.draw();
  }

  // Shows (or updates) one hand; points null removes it. `over`: the label of a hand this one is
  // drawn over, as a see-through ghost (the target posture over the measured hand).
  setHand(label, points, { over } = {}) {
    if (!points) {
      const h = this.hands.get(label);
      if (!h) return;
      if (h.group) {
        this.scene.remove(h.group);
        h.material.dispose();
        h.palm.geometry.dispose();
      }
      this.hands.delete(label);
    } else {
      let h = this.hands.get(label);
      if (!h) {
        if (!over && !this.slots.has(label)) this.slots.set(label, this.slots.size);
        h = { index: over ? -1 : this.slots.get(label), over, points };
        this.hands.set(label, h);
        if (this.renderer) this.buildGl(h);
      }
      h.points = points;
    }
    this.draw();
  }

  colourOf(h) {
    return h.over ? GHOST : this.colours[h.index % this.colours.length];
  }

  // Where a hand goes: its own place, or the place of the hand it is drawn over.
  placeOf(h) {
    return h.over ? (this.hands.get(h.over)?.index ?? 0) : h.index;
  }

  buildGl(h) {
    const material = new THREE.MeshLambertMaterial(h.over
      ? { color: GHOST, transparent: true, opacity: 0.45, depthWrite: false }
      : { color: this.colours[h.index % this.colours.length] });
    h.material = material;
    h.group = new THREE.Group();
    h.bones = [];
    h.joints = [];
    for (let s = 0; s < 16; ++s) {
      if (!this.bones[s]) {  // REF: the palm
        h.bones.push(null);
        h.joints.push(null);
        continue;
      }
      const bone = new THREE.Mesh(this.bones[s], material);
      const joint = new THREE.Mesh(this.joint, material);
      h.group.add(bone, joint);
      h.bones.push(bone);
      h.joints.push(joint);
    }
    // The palm: a fan from the wrist's middle over the wrist's corners, the thumb's base and the
    // four knuckles, redrawn from the points each frame.
    const palm = new THREE.BufferGeometry();
    palm.setAttribute('position', new THREE.BufferAttribute(new Float32Array(8 * 3), 3));
    palm.setIndex([...Array(6).keys()].flatMap((i) => [0, i + 1, i + 2]));
    material.side = THREE.DoubleSide;  // the palm is seen from both faces
    h.palm = new THREE.Mesh(palm, material);
    h.group.add(h.palm);
    this.scene.add(h.group);
  }

  // Draws at the next animation frame, once however many updates came before it.
  draw() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      if (this.renderer) this.drawGl();
      else this.draw2d();
      this.framesDrawn += 1;
      this.container.dataset.framesDrawn = String(this.framesDrawn);
      this.container.dataset.hands = [...this.hands.keys()].join(' ');
      this.legend.replaceChildren(...[...this.hands].map(([label, h]) => {
        const item = document.createElement('span');  // the label in the text's colour, for contrast
        const swatch = document.createElement('span');
        swatch.textContent = '■ ';
        swatch.setAttribute('aria-hidden', 'true');
        swatch.style.color = `#${this.colourOf(h).toString(16).padStart(6, '0')}`;
        item.append(swatch, h.over ? `${label} (over ${h.over}) ` : `${label} `);
        return item;
      }));
    });
  }

  drawGl() {
    const up = new THREE.Vector3(0, 1, 0);
    // The screen's right, level (the camera's up is +z): a second hand goes beside the first in
    // every view, never in front of or behind it.
    const right = new THREE.Vector3(-Math.sin(this.orbit.theta), Math.cos(this.orbit.theta), 0);
    for (const h of this.hands.values()) {
      h.group.position.copy(right).multiplyScalar(SPACING_CM * this.placeOf(h));
      const start = (s) => new THREE.Vector3(h.points[s][0], h.points[s][1], h.points[s][2]);
      const thick = start(4).distanceTo(start(13)) / KNUCKLE_SPAN_CM || 1;
      h.points.forEach((p, s) => {
        const bone = h.bones[s];
        if (!bone) return;
        const a = new THREE.Vector3(p[0], p[1], p[2]);
        const b = new THREE.Vector3(p[3], p[4], p[5]);
        const along = b.clone().sub(a);
        bone.position.copy(a.clone().add(b).multiplyScalar(0.5));
        bone.scale.set(thick, Math.max(along.length(), 0.01), thick);
        bone.quaternion.setFromUnitVectors(up, along.normalize());
        h.joints[s].position.copy(b);
        h.joints[s].scale.setScalar(RADII[s][1] * thick);
      });
      const wrist = start(0);
      const across = start(4).sub(start(13)).normalize().multiplyScalar(PALM_HALF_WIDTH_CM * thick);
      const rim = [wrist.clone().sub(across), start(13), start(10), start(7), start(4), start(1), wrist.clone().add(across)];
      const position = h.palm.geometry.getAttribute('position');
      [wrist, ...rim].forEach((v, i) => position.setXYZ(i, v.x, v.y, v.z));
      position.needsUpdate = true;
      h.palm.geometry.computeVertexNormals();
      h.palm.geometry.computeBoundingSphere();
    }
    const { theta, phi, radius } = this.orbit;
    const box = new THREE.Box3();  // look at the middle of what is drawn
    for (const h of this.hands.values()) box.expandByObject(h.group);
    const centre = box.isEmpty() ? new THREE.Vector3(7, 0, 0) : box.getCenter(new THREE.Vector3());
    // Far enough for everything drawn to fit, however the user zoomed.
    // 40° of view: a box of diagonal d fits from 1.4 d.
    const fit = box.isEmpty() ? 0 : box.getSize(new THREE.Vector3()).length() * 1.5;
    const distance = Math.max(radius, fit * (this.orbit.radius / 24));
    this.camera.position.set(
      centre.x + distance * Math.sin(phi) * Math.cos(theta),
      centre.y + distance * Math.sin(phi) * Math.sin(theta),
      centre.z + distance * Math.cos(phi));
    this.camera.up.set(0, 0, 1);
    this.camera.lookAt(centre);
    this.renderer.render(this.scene, this.camera);
  }

  draw2d() {
    const g = this.canvas.getContext('2d');
    const { width, height } = this.canvas;
    g.fillStyle = `#${this.ground.toString(16).padStart(6, '0')}`;
    g.fillRect(0, 0, width, height);
    const places = Math.max(1, this.slots.size);
    const scale = Math.min(width / (16 * places), height / 18);
    for (const h of this.hands.values()) {
      const ox = (this.placeOf(h) + 0.5) * width / places;
      g.strokeStyle = `#${this.colourOf(h).toString(16).padStart(6, '0')}${h.over ? '66' : ''}`;
      g.lineWidth = 3;
      for (const p of h.points) {  // dorsal: fingers (+x) up the page, thumb (+y) to the left
        g.beginPath();
        g.moveTo(ox - p[1] * scale, height - 10 - p[0] * scale);
        g.lineTo(ox - p[4] * scale, height - 10 - p[3] * scale);
        g.stroke();
      }
    }
  }
}
