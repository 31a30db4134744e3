// The interactive part of splatdeform's before/after page (--html), bundled with its npm viewer
// (@mkkellogg/gaussian-splats-3d on three.js) into one script by scripts/install-deps.sh
// --with-node-tools (esbuild), and inlined into every page so it works from file:// offline.
// The page carries its data in elements the C++ writer fills:
//   #sd-data       JSON: {views: [...], up, camera: {position, target, fov}, cages: {before, after}}
//   #sd-scene-before, #sd-scene-after   base64 .splat bytes (antimatter15 layout)
// Status for tests and users goes to document.body.dataset.viewer ("loading", "drawn", "error: …")
// and every error to #sd-errors.
import * as THREE from 'three';
import * as GS from '@mkkellogg/gaussian-splats-3d';

const errors = [];
function report(msg) {
  errors.push(String(msg));
  const el = document.getElementById('sd-errors');
  if (el) el.textContent = errors.join('\n');
  document.body.dataset.viewer = 'error: ' + errors[0];
}
window.addEventListener('error', (e) => report(e.message || e));
window.addEventListener('unhandledrejection', (e) => report((e.reason && e.reason.message) || e.reason));

function bytesOf(id) {
  const text = document.getElementById(id).textContent.trim();
  const bin = atob(text);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; ++i) out[i] = bin.charCodeAt(i);
  return out;
}

function cageLines(cage, color) {
  const pos = new Float32Array(cage.edges.length * 6);
  cage.edges.forEach(([a, b], k) => {
    pos.set(cage.vertices[a], 6 * k);
    pos.set(cage.vertices[b], 6 * k + 3);
  });
  const geom = new THREE.BufferGeometry();
  geom.setAttribute('position', new THREE.BufferAttribute(pos, 3));
  return new THREE.LineSegments(geom, new THREE.LineBasicMaterial({ color, depthTest: false, transparent: true, opacity: 0.8 }));
}

function countDrawn(canvas) {
  const probe = document.createElement('canvas');
  probe.width = canvas.width;
  probe.height = canvas.height;
  const ctx = probe.getContext('2d');
  ctx.drawImage(canvas, 0, 0);
  const px = ctx.getImageData(0, 0, probe.width, probe.height).data;
  let drawn = 0;
  for (let i = 3; i < px.length; i += 4) drawn += px[i] > 0;
  return drawn;
}

async function makeViewer(which, data) {
  const root = document.getElementById('sd-view-' + which);
  const width = root.clientWidth || 480, height = root.clientHeight || 360;
  const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
  renderer.setSize(width, height);
  renderer.setClearColor(new THREE.Color(0x000000), 0.0);
  root.appendChild(renderer.domElement);
  const camera = new THREE.PerspectiveCamera(data.camera.fov, width / height, 0.01, 1000);
  camera.up.set(...data.up);
  camera.position.set(...data.camera.position);
  camera.lookAt(new THREE.Vector3(...data.camera.target));
  const scene = new THREE.Scene();
  const showCage = document.getElementById('sd-show-cage');
  const lines = data.cages[which] ? cageLines(data.cages[which], 0xff00ff) : null;
  if (lines) scene.add(lines);
  const viewer = new GS.Viewer({
    rootElement: root, renderer, camera, threeScene: scene,
    cameraUp: data.up, initialCameraPosition: data.camera.position, initialCameraLookAt: data.camera.target,
    sharedMemoryForWorkers: false, gpuAcceleratedSort: false, useBuiltInControls: true,
    sphericalHarmonicsDegree: 0, logLevel: GS.LogLevel.None, sceneRevealMode: GS.SceneRevealMode.Instant,
  });
  if (viewer.controls) viewer.controls.target.set(...data.camera.target);
  const url = URL.createObjectURL(new Blob([bytesOf('sd-scene-' + which)]));
  await viewer.addSplatScene(url, { format: GS.SceneFormat.Splat, showLoadingUI: false, progressiveLoad: false,
                                    splatAlphaRemovalThreshold: 1 });
  viewer.start();
  if (lines && showCage) showCage.addEventListener('change', () => { lines.visible = showCage.checked; viewer.forceRenderNextFrame(); });
  return { viewer, renderer, camera };
}

async function main() {
  document.body.dataset.viewer = 'loading';
  const data = JSON.parse(document.getElementById('sd-data').textContent);
  if (!document.getElementById('sd-scene-before')) { document.body.dataset.viewer = 'no 3D view'; return; }
  const views = [await makeViewer('before', data), await makeViewer('after', data)];
  // One camera for both: moving either view moves the other.
  for (const [a, b] of [[0, 1], [1, 0]]) {
    const ca = views[a].viewer.controls;
    if (!ca) continue;
    ca.addEventListener('change', () => {
      if (views[b].syncing) return;
      views[a].syncing = true;
      views[b].camera.position.copy(views[a].camera.position);
      views[b].camera.quaternion.copy(views[a].camera.quaternion);
      if (views[b].viewer.controls) views[b].viewer.controls.target.copy(ca.target);
      views[b].viewer.forceRenderNextFrame();
      views[a].syncing = false;
    });
  }
  // Drawn once both canvases show splats (tests read this; users see the frames).
  const started = performance.now();
  const check = () => {
    const counts = views.map((v) => countDrawn(v.renderer.domElement));
    if (counts.every((c) => c > 100)) {
      if (!errors.length) document.body.dataset.viewer = 'drawn';
      document.body.dataset.drawnPixels = counts.join(',');
    } else if (performance.now() - started > 60000) {
      report('the 3D views drew nothing within 60 s (drawn pixels: ' + counts.join(', ') + ')');
    } else {
      setTimeout(check, 250);
    }
  };
  setTimeout(check, 250);
}

main().catch((e) => report(e && e.message ? e.message : e));
