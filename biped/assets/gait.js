// gait.html's view (written into the page by `biped::svg::animation`): the recorded frames of
// a walk as boxes (every link's visual box) in three views drawn into one canvas: a 3-D view
// with an orbit camera (drag to turn, wheel to zoom, right-drag to pan), a top view (the trunk
// twist about z and the arms' counter-swing) and a side view, all following the robot; a time
// slider, play / pause and the speed. three.js draws the views with WebGL; in a browser
// without WebGL the canvas's 2-D context draws the top and side views (the same boxes, from
// the same cameras) and a notice stands in place of the 3-D view. Reads window.GAIT:
//   {fps, sizes: [[x, y, z] m per link], colors: [css per link], t: [s per frame],
//    support: ["right" | "left" per frame], frames: [[x, y, z, qw, qx, qy, qz] * links]}
(() => {
  const D = window.GAIT;
  const L = D.sizes.length;
  const n = D.frames.length;
  const slider = document.getElementById('time');
  const readout = document.getElementById('readout');
  const playButton = document.getElementById('play');
  const speedSelect = document.getElementById('speed');
  slider.max = String(Math.max(0, n - 1));

  // The floor: a 0.25 m grid over the walked range (z = 0 is the floor, x forward).
  let xmin = Infinity, xmax = -Infinity;
  for (const f of D.frames) {
    xmin = Math.min(xmin, f[0]);
    xmax = Math.max(xmax, f[0]);
  }
  const gridX = (xmin + xmax) / 2;
  const span = Math.ceil((xmax - xmin + 6) / 2) * 2;
  // Half the height each orthographic view shows, m.
  const TOP_HALF = 0.5, SIDE_HALF = 1.0;

  // The point the views follow at frame j: the links' mean x and y, at the trunk's height.
  function centerOf(j, c) {
    const f = D.frames[j];
    c.x = 0;
    c.y = 0;
    for (let i = 0; i < L; i++) {
      c.x += f[i * 7] / L;
      c.y += f[i * 7 + 1] / L;
    }
    c.z = 0.85;
    return c;
  }

  // Whether the browser makes WebGL 2 contexts (three.js needs one), asked of a canvas of its
  // own so that a failure leaves the page's canvas free for a 2-D context.
  function hasWebGL() {
    try {
      return !!document.createElement('canvas').getContext('webgl2');
    } catch (e) {
      return false;
    }
  }

  // The three views by three.js into the canvas; a function drawing frame j, or null if
  // three.js could not make its renderer.
  function threeView(cv) {
    const T = THREE;
    let renderer;
    try {
      renderer = new T.WebGLRenderer({ canvas: cv, antialias: true, preserveDrawingBuffer: true });
    } catch (e) {
      return null;
    }
    renderer.setPixelRatio(1);
    renderer.setScissorTest(true);
    const scene = new T.Scene();
    scene.background = new T.Color(0xffffff);
    scene.add(new T.HemisphereLight(0xffffff, 0x8888aa, 2.2));
    const sun = new T.DirectionalLight(0xffffff, 1.8);
    sun.position.set(2, -3, 5);
    scene.add(sun);

    const grid = new T.GridHelper(span, span * 4, 0x999999, 0xdddddd);
    grid.rotation.x = Math.PI / 2;
    grid.position.set(gridX, 0, 0);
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
    const controls = new T.OrbitControls(orbit, document.getElementById('orbit-area'));
    controls.target.set(0, 0, 0.85);
    controls.update();
    const top = new T.OrthographicCamera(-0.5, 0.5, 0.5, -0.5, 0.01, 50);
    top.userData.half = TOP_HALF;
    const side = new T.OrthographicCamera(-1, 1, 1, -1, 0.01, 50);
    side.userData.half = SIDE_HALF;
    side.up.set(0, 0, 1);

    const center = new T.Vector3();
    const followed = new T.Vector3();
    let first = true;

    function pose(j) {
      const f = D.frames[j];
      for (let i = 0; i < L; i++) {
        const o = i * 7;
        links[i].position.set(f[o], f[o + 1], f[o + 2]);
        links[i].quaternion.set(f[o + 4], f[o + 5], f[o + 6], f[o + 3]);
      }
      centerOf(j, center);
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

    return (j) => {
      pose(j);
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
    };
  }

  // The top and side views by the canvas's 2-D context, for a browser without WebGL: each
  // box's faces that look at the camera, filled with the link's colour (darker the more they
  // turn away), boxes nearer the camera over farther ones; the floor grid in the top view and
  // the floor line in the side view. The notice replaces the 3-D view and its label. A
  // function drawing frame j.
  function flatView(page) {
    // A fresh canvas: the page's may hold a WebGL context three.js made before it failed.
    const cv = page.cloneNode(false);
    page.replaceWith(cv);
    document.getElementById('no-webgl').hidden = false;
    document.getElementById('orbit-area').hidden = true;
    document.getElementById('label-3d').hidden = true;
    const ctx = cv.getContext('2d');
    const rgb = D.colors.map((c) => [1, 3, 5].map((k) => parseInt(c.slice(k, k + 2), 16)));
    // The corners of a box, ±1 per axis, and its faces: the axis and sign of the outward
    // normal and the four corners around it.
    const corners = [];
    for (let c = 0; c < 8; c++) corners.push([c & 1 ? 1 : -1, c & 2 ? 1 : -1, c & 4 ? 1 : -1]);
    const faces = [];
    for (let a = 0; a < 3; a++) {
      for (const s of [-1, 1]) {
        const b = (a + 1) % 3, c = (a + 2) % 3;
        const ring = [[-1, -1], [1, -1], [1, 1], [-1, 1]].map(([u, v]) => {
          const p = [0, 0, 0];
          p[a] = s;
          p[b] = u;
          p[c] = v;
          return corners.findIndex((q) => q[0] === p[0] && q[1] === p[1] && q[2] === p[2]);
        });
        faces.push({ a, s, ring });
      }
    }
    // Rotates v by the unit quaternion (w, x, y, z).
    function rotate(w, x, y, z, v) {
      const tx = 2 * (y * v[2] - z * v[1]), ty = 2 * (z * v[0] - x * v[2]), tz = 2 * (x * v[1] - y * v[0]);
      return [
        v[0] + w * tx + (y * tz - z * ty),
        v[1] + w * ty + (z * tx - x * tz),
        v[2] + w * tz + (x * ty - y * tx),
      ];
    }
    // The boxes of frame j: the world corners, the axes' directions and the centre of each.
    function boxes(j) {
      const f = D.frames[j];
      return D.sizes.map((s, i) => {
        const o = i * 7, q = [f[o + 3], f[o + 4], f[o + 5], f[o + 6]];
        const axes = [0, 1, 2].map((a) => rotate(...q, [a === 0 ? 1 : 0, a === 1 ? 1 : 0, a === 2 ? 1 : 0]));
        const pts = corners.map((c) => {
          const r = rotate(...q, [c[0] * s[0] / 2, c[1] * s[1] / 2, c[2] * s[2] / 2]);
          return [f[o] + r[0], f[o + 1] + r[1], f[o + 2] + r[2]];
        });
        return { i, pts, axes, at: [f[o], f[o + 1], f[o + 2]] };
      });
    }
    // One orthographic view into (x0, y0, w, h): world point → pixel by `px`, `toward` the
    // unit vector from the scene to the camera, `floor` the floor's drawing.
    function view(x0, y0, w, h, bs, px, toward, floor) {
      ctx.save();
      ctx.beginPath();
      ctx.rect(x0, y0, w, h);
      ctx.clip();
      floor();
      const depth = (p) => p[0] * toward[0] + p[1] * toward[1] + p[2] * toward[2];
      for (const b of [...bs].sort((p, q) => depth(p.at) - depth(q.at))) {
        for (const face of faces) {
          const nrm = b.axes[face.a];
          const facing = face.s * depth(nrm);
          if (facing <= 1e-6) continue;
          const k = 0.65 + 0.35 * facing;
          const [r, g, bl] = rgb[b.i];
          ctx.fillStyle = `rgb(${Math.round(r * k)},${Math.round(g * k)},${Math.round(bl * k)})`;
          ctx.beginPath();
          face.ring.forEach((c, m) => {
            const [u, v] = px(b.pts[c]);
            if (m === 0) ctx.moveTo(u, v);
            else ctx.lineTo(u, v);
          });
          ctx.closePath();
          ctx.fill();
        }
      }
      ctx.restore();
    }
    function line(color, a, b) {
      ctx.strokeStyle = color;
      ctx.beginPath();
      ctx.moveTo(a[0], a[1]);
      ctx.lineTo(b[0], b[1]);
      ctx.stroke();
    }

    const center = {};
    return (j) => {
      const w = cv.width, h = cv.height;
      const wl = Math.round(w * 0.6), wr = w - wl, hh = Math.round(h / 2);
      ctx.fillStyle = '#ffffff';
      ctx.fillRect(0, 0, w, h);
      centerOf(j, center);
      const bs = boxes(j);
      ctx.lineWidth = 1;
      // Top view: x to the right, y up, seen from above.
      {
        const s = hh / (2 * TOP_HALF), ox = wl + wr / 2, oy = hh / 2;
        const px = (p) => [ox + (p[0] - center.x) * s, oy - (p[1] - center.y) * s];
        view(wl, 0, wr, hh, bs, px, [0, 0, 1], () => {
          for (let m = 0; m <= span * 4; m++) {
            const c = -span / 2 + m * 0.25, mid = m === span * 2;
            line(mid ? '#999999' : '#dddddd', px([gridX + c, -span / 2, 0]), px([gridX + c, span / 2, 0]));
            line(mid ? '#999999' : '#dddddd', px([gridX - span / 2, c, 0]), px([gridX + span / 2, c, 0]));
          }
        });
      }
      // Side view: x to the right, z up, seen from -y.
      {
        const sh = h - hh, s = sh / (2 * SIDE_HALF), ox = wl + wr / 2, oy = hh + sh / 2;
        const px = (p) => [ox + (p[0] - center.x) * s, oy - (p[2] - center.z) * s];
        view(wl, hh, wr, sh, bs, px, [0, -1, 0], () => {
          line('#999999', px([gridX - span / 2, 0, 0]), px([gridX + span / 2, 0, 0]));
        });
      }
    };
  }

  const canvas = document.getElementById('view');
  const draw = (hasWebGL() && threeView(canvas)) || flatView(canvas);

  let k = 0, playing = true, last = null, acc = 0;

  function show() {
    draw(k);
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
