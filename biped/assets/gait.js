// gait.html's view (written into the page by `biped::svg::animation`): the recorded frames of
// a walk as boxes (every link's visual box) in three views drawn by three.js into one canvas:
// a 3-D view with an orbit camera (drag to turn, wheel to zoom, right-drag to pan), a top
// view (the trunk twist about z and the arms' counter-swing) and a side view, all following
// the robot; a time slider, play / pause and the speed. Reads window.GAIT:
//   {fps, sizes: [[x, y, z] m per link], colors: [css per link], t: [s per frame],
//    support: ["right" | "left" per frame], frames: [[x, y, z, qw, qx, qy, qz] * links]}
(() => {
  const D = window.GAIT;
  const T = THREE;
  const L = D.sizes.length;
  const n = D.frames.length;
  const cv = document.getElementById('view');
  const orbitArea = document.getElementById('orbit-area');
  const slider = document.getElementById('time');
  const readout = document.getElementById('readout');
  const playButton = document.getElementById('play');
  const speedSelect = document.getElementById('speed');
  slider.max = String(Math.max(0, n - 1));

  const renderer = new T.WebGLRenderer({ canvas: cv, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setScissorTest(true);
  const scene = new T.Scene();
  scene.background = new T.Color(0xffffff);
  scene.add(new T.HemisphereLight(0xffffff, 0x8888aa, 2.2));
  const sun = new T.DirectionalLight(0xffffff, 1.8);
  sun.position.set(2, -3, 5);
  scene.add(sun);

  // The floor: a 0.25 m grid over the walked range (z = 0 is the floor, x forward).
  let xmin = Infinity, xmax = -Infinity;
  for (const f of D.frames) {
    xmin = Math.min(xmin, f[0]);
    xmax = Math.max(xmax, f[0]);
  }
  const span = Math.ceil((xmax - xmin + 6) / 2) * 2;
  const grid = new T.GridHelper(span, span * 4, 0x999999, 0xdddddd);
  grid.rotation.x = Math.PI / 2;
  grid.position.set((xmin + xmax) / 2, 0, 0);
  scene.add(grid);

  const links = D.sizes.map((s, i) => {
    const m = new T.Mesh(
      new T.BoxGeometry(s[0], s[1], s[2]),
      new T.MeshStandardMaterial({ color: D.colors[i], roughness: 0.7 }),
    );
    scene.add(m);
    return m;
  });

  const orbit = new T.PerspectiveCamera(35, 1, 0.01, 200);
  orbit.up.set(0, 0, 1);
  orbit.position.set(2.7, -3.9, 1.7);
  const controls = new T.OrbitControls(orbit, orbitArea);
  controls.target.set(0, 0, 0.85);
  controls.update();
  // Half the height each orthographic view shows, m.
  const top = new T.OrthographicCamera(-0.5, 0.5, 0.5, -0.5, 0.01, 50);
  top.userData.half = 0.5;
  const side = new T.OrthographicCamera(-1, 1, 1, -1, 0.01, 50);
  side.userData.half = 1.0;
  side.up.set(0, 0, 1);

  const center = new T.Vector3();
  const followed = new T.Vector3();
  let k = 0, playing = true, last = null, acc = 0, first = true;

  function pose(j) {
    const f = D.frames[j];
    center.set(0, 0, 0);
    for (let i = 0; i < L; i++) {
      const o = i * 7;
      links[i].position.set(f[o], f[o + 1], f[o + 2]);
      links[i].quaternion.set(f[o + 4], f[o + 5], f[o + 6], f[o + 3]);
      center.x += f[o] / L;
      center.y += f[o + 1] / L;
    }
    center.z = 0.85;
  }

  function viewport(x, y, w, h, camera) {
    renderer.setViewport(x, y, w, h);
    renderer.setScissor(x, y, w, h);
    if (camera.isPerspectiveCamera) {
      camera.aspect = w / h;
    } else {
      const a = w / h, half = camera.userData.half;
      camera.left = -half * a;
      camera.right = half * a;
      camera.top = half;
      camera.bottom = -half;
    }
    camera.updateProjectionMatrix();
    renderer.render(scene, camera);
  }

  function render() {
    const w = cv.clientWidth, h = cv.clientHeight;
    if (cv.width !== w || cv.height !== h) renderer.setSize(w, h, false);
    // The orbit camera moves with the robot; the user's turn and zoom stay.
    if (first) {
      followed.copy(center);
      orbit.position.add(center).sub(controls.target);
      controls.target.copy(center);
      first = false;
    }
    const d = center.clone().sub(followed);
    orbit.position.add(d);
    controls.target.add(d);
    followed.copy(center);
    controls.update();
    top.position.set(center.x, center.y, 5);
    top.lookAt(center.x, center.y, 0);
    side.position.set(center.x, center.y - 5, center.z);
    side.lookAt(center.x, center.y, center.z);
    const wl = Math.round(w * 0.6), wr = w - wl, hh = Math.round(h / 2);
    viewport(0, 0, wl, h, orbit);
    viewport(wl, h - hh, wr, hh, top);
    viewport(wl, 0, wr, h - hh, side);
  }

  function show() {
    pose(k);
    render();
    readout.textContent = `t = ${D.t[k].toFixed(2)} s, frame ${k + 1} / ${n}, support ${D.support[k]}`;
  }

  slider.addEventListener('input', () => {
    k = Number(slider.value);
    playing = false;
    playButton.textContent = 'play';
  });
  playButton.addEventListener('click', () => {
    playing = !playing;
    playButton.textContent = playing ? 'pause' : 'play';
  });

  function tick(now) {
    if (last !== null && playing && n > 0) {
      acc += ((now - last) / 1000) * D.fps * Number(speedSelect.value);
      const step = Math.floor(acc);
      if (step > 0) {
        acc -= step;
        k = (k + step) % n;
        slider.value = String(k);
      }
    }
    last = now;
    if (n > 0) show();
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
})();
