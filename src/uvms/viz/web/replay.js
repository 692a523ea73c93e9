// The replay page of a uvms run (uvms.viz.replay): the data of the page's "uvms-data" script drawn with meshcat's
// three.js viewer (3-D, inertial NED shown z up), a 2-D canvas for the image plane and one for each time series,
// all driven by one timeline. No network: everything is in this file.
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("uvms-data").textContent);
  const S = D.scene, COLORS = D.colors;
  const A = {}, SHAPE = {};
  for (const [name, spec] of Object.entries(D.arrays)) {
    const bin = atob(spec.data), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    A[name] = spec.dtype === "uint32" ? new Uint32Array(bytes.buffer) : new Float32Array(bytes.buffer);
    SHAPE[name] = spec.shape;
  }
  const N = D.n_frames, T = A.t_s;
  const t0 = N ? T[0] : 0, t1 = N ? T[N - 1] : 0;
  const finite = Number.isFinite;
  const row = (name, k) => {  // the values of frame k of an array (n, ...) as a subarray
    const w = SHAPE[name].slice(1).reduce((a, b) => a * b, 1);
    return A[name].subarray(k * w, (k + 1) * w);
  };

  // --- header ------------------------------------------------------------------------------------------------
  document.getElementById("title").textContent = S.title + (S.name ? ` (${S.name})` : "");
  const status = document.getElementById("status");
  status.textContent = S.status === "ok" ? "ok" : `${S.status}: ${S.reason}`;
  status.classList.toggle("failed", S.status !== "ok");
  document.getElementById("facts").textContent =
    `${(t1 - t0).toFixed(1)} s simulated · ${N} frames of ${D.n_rows} logged rows`;

  // --- 3-D view ----------------------------------------------------------------------------------------------
  const THREE = MeshCat.THREE;
  const pane = document.getElementById("meshcat");
  const viewer = new MeshCat.Viewer(pane);
  const paneSize = viewer.set_3d_pane_size.bind(viewer);  // meshcat sizes to the window's height; we fill the pane
  viewer.set_3d_pane_size = (w, h) => paneSize(w === undefined ? pane.clientWidth : w,
                                               h === undefined ? pane.clientHeight : h);
  viewer.set_3d_pane_size();
  viewer.set_property(["Background"], "top_color", [0.64, 0.80, 0.90]);
  viewer.set_property(["Background"], "bottom_color", [0.10, 0.23, 0.36]);
  viewer.set_transform(["uvms"], [1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1]);  // NED → z up: x turned by π
  const put = (path, object) => { viewer.set_object(["uvms"].concat(path), object); return object; };
  const sceneDirty = () => viewer.set_dirty();

  const phong = (color, opacity = 1, extra = {}) => new THREE.MeshPhongMaterial(Object.assign(
    { color, transparent: opacity < 1, opacity, depthWrite: opacity >= 0.5, side: THREE.DoubleSide }, extra));
  const vec = (a) => new THREE.Vector3(a[0], a[1], a[2]);
  const quatOfRotation = (R) => new THREE.Quaternion().setFromRotationMatrix(new THREE.Matrix4().set(
    R[0][0], R[0][1], R[0][2], 0, R[1][0], R[1][1], R[1][2], 0, R[2][0], R[2][1], R[2][2], 0, 0, 0, 0, 1));
  const place = (object, position, quaternion) => {
    if (position) object.position.copy(vec(position));
    if (quaternion) object.quaternion.copy(quaternion);
    return object;
  };

  // A shape of uvms.model.shapes in its own frame (capsule and funnel about x, plane: solid below its xy plane).
  function shapeGeometry(s, extent) {
    const lathe = (points) => {  // profile (radius, x) turned about x
      const g = new THREE.LatheGeometry(points.map(([r, x]) => new THREE.Vector2(r, x)), 32);
      g.rotateZ(-Math.PI / 2);  // the lathe's axis y onto x
      return g;
    };
    switch (s.shape) {
      case "sphere": return new THREE.SphereGeometry(s.radius_m, 32, 16);
      case "box": return new THREE.BoxGeometry(...s.half_extents_m.map((h) => 2 * h));
      case "capsule": {
        const r = s.radius_m, h = s.half_length_m, profile = [];
        for (let i = 0; i <= 8; i++) { const a = -Math.PI / 2 + (i / 8) * (Math.PI / 2); profile.push([r * Math.cos(a), -h + r * Math.sin(a)]); }
        for (let i = 0; i <= 8; i++) { const a = (i / 8) * (Math.PI / 2); profile.push([r * Math.cos(a), h + r * Math.sin(a)]); }
        return lathe(profile);
      }
      case "cone": return lathe([[s.seat_radius_m, 0], [s.mouth_radius_m, s.depth_m]]);
      case "plane": return new THREE.PlaneGeometry(extent, extent);
      default: return null;
    }
  }

  // the extent of the scene, for the view and the size of planes
  const box = new THREE.Box3();
  const grow = (p) => { if (p && finite(p[0]) && finite(p[1]) && finite(p[2])) box.expandByPoint(vec(p)); };
  for (const name of ["base_m", "camera_m"]) if (A[name]) for (let k = 0; k < N; k++) grow(row(name, k));
  (S.markers_world_m || []).forEach(grow);
  grow(S.target_m);
  if (S.station) grow(S.station.position_m);
  for (const b of S.bodies) if (b.shape !== "plane") {
    const r = b.radius_m || b.mouth_radius_m || (b.half_extents_m ? Math.max(...b.half_extents_m) : 0.3);
    grow(b.position_m.map((x) => x - r)); grow(b.position_m.map((x) => x + r));
  }
  if (box.isEmpty()) box.expandByPoint(new THREE.Vector3(0, 0, 0));
  const extent = Math.max(box.getSize(new THREE.Vector3()).length(), 1);

  // vehicle: one group a link (its frame, moved every frame), holding its shapes and the camera
  const links = [];
  if (D.vehicle && A.link_pose) {
    const vehicle = new THREE.Group();
    const names = new Set(D.vehicle.links.map((l) => l.name));
    D.vehicle.links.forEach(() => { const g = new THREE.Group(); vehicle.add(g); links.push(g); });
    for (const s of D.vehicle.shapes) {
      const link = D.vehicle.links[s.link];
      const color = !names.has(s.name) ? "#8a8f96" : link.module ? COLORS.module : COLORS.vehicle;
      const q = s.quaternion;
      links[s.link].add(place(new THREE.Mesh(shapeGeometry(s, extent), phong(color, 1, { shininess: 40 })),
                              s.position_m, new THREE.Quaternion(q[0], q[1], q[2], q[3])));
    }
    const cam = D.vehicle.camera;
    if (cam) {  // a frustum 0.2 m deep along the optical axis z
      const c = S.camera, d = 0.2, x = d * c.width_px / 2 / c.fx_px, y = d * c.height_px / 2 / c.fy_px;
      const corners = [[-x, -y, d], [x, -y, d], [x, y, d], [-x, y, d]];
      const pts = [];
      corners.forEach((p, i) => { pts.push([0, 0, 0], p, p, corners[(i + 1) % 4]); });
      const g = new THREE.BufferGeometry().setFromPoints(pts.map(vec));
      const q = cam.quaternion;
      links[cam.link].add(place(new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: COLORS.camera_path })),
                                cam.position_m, new THREE.Quaternion(q[0], q[1], q[2], q[3])));
    }
    put(["vehicle"], vehicle);
  }

  // station face, markers, the docked (or held) camera position
  if (S.station || S.markers_world_m) {
    const station = new THREE.Group();
    if (S.station) {
      const h = S.station.face_half_m;
      const g = new THREE.PlaneGeometry(2 * h, 2 * h);
      g.rotateY(Math.PI / 2);  // the face spans the station's y and z axes, its normal along x
      g.translate(0.004, 0, 0);  // just in front of a station body's face (no z-fighting with it)
      station.add(place(new THREE.Mesh(g, phong(COLORS.station, 0.45)), S.station.position_m,
                        quatOfRotation(S.station.rotation)));
    }
    if (S.markers_world_m) {
      const m = S.markers_world_m;
      for (const p of m) station.add(place(new THREE.Mesh(new THREE.SphereGeometry(0.025, 16, 8), phong("#ffd700")), p));
      const loop = new THREE.BufferGeometry().setFromPoints(m.concat([m[0]]).map(vec));
      station.add(new THREE.Line(loop, new THREE.LineBasicMaterial({ color: "#333333" })));
    }
    put(["station"], station);
  }
  if (S.target_m) {
    put([S.target_label], place(new THREE.Mesh(new THREE.OctahedronGeometry(0.045), phong(COLORS.camera_path)), S.target_m));
  }

  // environment bodies (the obstacle with its translucent d_min sphere); a body in contact is lit
  const touched = [];
  for (const b of S.bodies) {
    const g = shapeGeometry(b, 3 * extent);
    if (!g) { console.warn(`uvms replay: body ${b.name} has an unknown shape ${b.shape}`); continue; }
    const group = new THREE.Group();
    const color = b.name === "obstacle" ? COLORS.obstacle : b.shape === "plane" ? "#b9a77c" : "#7d8791";
    const mesh = new THREE.Mesh(g, phong(color, b.shape === "plane" ? 0.55 : 0.7));
    group.add(mesh);
    if (b.d_min_m) group.add(new THREE.Mesh(new THREE.SphereGeometry(b.d_min_m, 32, 16), phong(COLORS.obstacle, 0.12)));
    place(group, b.position_m, b.rotation ? quatOfRotation(b.rotation) : null);
    put(["bodies", b.name], group);
    const force = A[`series_${b.name}_contact_force_N`];
    if (force) touched.push({ mesh, force });
  }

  // paths: the whole path faint, the part travelled so far strong
  const paths = [];
  function addPath(name, color, dashed) {
    if (!A[name]) return;
    const pos = new Float32Array(3 * N);
    let last = [0, 0, 0];
    for (let k = 0; k < N; k++) {
      const p = row(name, k);
      if (finite(p[0]) && finite(p[1]) && finite(p[2])) last = p;
      pos.set(last, 3 * k);
    }
    const group = new THREE.Group();
    const line = (opacity) => {
      const g = new THREE.BufferGeometry();
      g.setAttribute("position", new THREE.BufferAttribute(pos, 3));
      const material = dashed ? new THREE.LineDashedMaterial({ color, dashSize: 0.06, gapSize: 0.04, transparent: true, opacity })
                              : new THREE.LineBasicMaterial({ color, transparent: true, opacity });
      const l = new THREE.Line(g, material);
      if (dashed) l.computeLineDistances();
      l.frustumCulled = false;
      group.add(l);
      return l;
    };
    line(0.45);
    const now = line(1.0);
    const dot = new THREE.Mesh(new THREE.SphereGeometry(0.03, 12, 8), phong(color));
    group.add(dot);
    put(["paths", name === "base_m" ? "base" : "camera"], group);
    paths.push({ now, dot, name });
  }
  addPath("base_m", COLORS.base_path, false);
  addPath("camera_m", COLORS.camera_path, true);

  // contact forces: an arrow a body, 0.5 m for the largest force of the run
  const arrows = [];
  for (const body of S.contacts) {
    const a = A[`contact_${body}`];
    let max = 0;
    for (let k = 0; k < N; k++) { const f = row(`contact_${body}`, k); const m = Math.hypot(f[3], f[4], f[5]); if (m > max) max = m; }
    const arrow = new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(), 0.1, 0xff2d55, 0.06, 0.04);
    arrow.visible = false;
    put(["contact forces", body], arrow);
    arrows.push({ body, arrow, scale: max > 0 ? 0.5 / max : 0, a });
  }

  // grid below the scene (none over a seabed), and the view of the whole scene from the north-east, above
  viewer.set_transform(["Grid"], [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -(box.max.z + 0.3), 1]);
  if (S.bodies.some((b) => b.shape === "plane")) viewer.set_property(["Grid"], "visible", false);
  {
    const c = box.getCenter(new THREE.Vector3()), r = 0.5 * extent;
    const up = (p) => new THREE.Vector3(p.x, -p.y, -p.z);  // NED → z up
    const target = up(c), eye = target.clone().add(new THREE.Vector3(0.55, 1.0, 0.75).normalize().multiplyScalar(2.6 * r + 1.0));
    const local = (p) => new THREE.Vector3(p.x, p.z, -p.y);  // z up → meshcat's camera frame (turned about x)
    viewer.camera.fov = 45;
    viewer.camera.position.copy(local(eye));
    viewer.controls.target.copy(local(target));
    viewer.controls.update();
  }

  // --- image plane -------------------------------------------------------------------------------------------
  const cam = S.camera, pStar = S.p_star;
  const nFeatures = A.features ? SHAPE.features[1] : 0;
  const image = document.getElementById("image");
  let featuresDrawn = 0, cameraImage = -1;
  const cameraImages = (D.camera_images || []).map((f) => {  // the rendered camera's saved frames
    const img = new Image();
    img.onload = () => { if (frame >= 0) drawImage(frame); };
    img.src = f.src;
    return { t: f.t_s, img };
  });
  function nearestCameraImage(t) {
    let best = -1;
    cameraImages.forEach((f, i) => { if (best < 0 || Math.abs(f.t - t) < Math.abs(cameraImages[best].t - t)) best = i; });
    return best;
  }
  function drawImage(k) {
    const dpr = window.devicePixelRatio || 1, w = image.clientWidth, h = w * cam.height_px / cam.width_px;
    if (image.width !== Math.round(w * dpr)) { image.width = Math.round(w * dpr); image.height = Math.round(h * dpr); image.style.height = `${h}px`; }
    const g = image.getContext("2d");
    const s = (image.width / cam.width_px);
    const px = (x, y) => [s * (cam.fx_px * x + cam.cx_px), s * (cam.fy_px * y + cam.cy_px)];
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.fillStyle = "#fafbfc"; g.fillRect(0, 0, image.width, image.height);
    cameraImage = k >= 0 ? nearestCameraImage(T[k]) : -1;
    if (cameraImage >= 0 && cameraImages[cameraImage].img.complete) {
      g.drawImage(cameraImages[cameraImage].img, 0, 0, image.width, image.height);
    } else {
      cameraImage = -1;
    }
    g.strokeStyle = "#000"; g.lineWidth = 1.5 * dpr; g.strokeRect(0, 0, image.width, image.height);
    g.font = `${11 * dpr}px system-ui, sans-serif`;
    for (let i = 0; i < pStar.length / 2; i++) {  // desired p*: red crosses
      const [u, v] = px(pStar[2 * i], pStar[2 * i + 1]), a = 6 * dpr;
      g.strokeStyle = COLORS.desired; g.lineWidth = 2 * dpr;
      g.beginPath(); g.moveTo(u - a, v - a); g.lineTo(u + a, v + a); g.moveTo(u - a, v + a); g.lineTo(u + a, v - a); g.stroke();
      g.fillStyle = COLORS.desired; g.fillText(String(i + 1), u + 8 * dpr, v - 6 * dpr);
    }
    featuresDrawn = 0;
    if (!nFeatures) {
      g.fillStyle = "#59636e"; g.textAlign = "center";
      g.fillText("no image features in this run", image.width / 2, image.height / 2);
      g.textAlign = "start";
      return;
    }
    if (k < 0) return;
    g.globalAlpha = 0.35; g.strokeStyle = COLORS.feature; g.lineWidth = 1 * dpr;
    for (let i = 0; i < nFeatures; i++) {  // trails up to now
      g.beginPath();
      let pen = false;
      for (let j = 0; j <= k; j++) {
        const f = row("features", j);
        if (!finite(f[2 * i]) || !finite(f[2 * i + 1])) { pen = false; continue; }
        const [u, v] = px(f[2 * i], f[2 * i + 1]);
        if (pen) g.lineTo(u, v); else g.moveTo(u, v);
        pen = true;
      }
      g.stroke();
    }
    g.globalAlpha = 1;
    const f = row("features", k);
    g.fillStyle = COLORS.feature;
    for (let i = 0; i < nFeatures; i++) {  // p now: blue dots
      if (!finite(f[2 * i]) || !finite(f[2 * i + 1])) continue;
      const [u, v] = px(f[2 * i], f[2 * i + 1]);
      g.beginPath(); g.arc(u, v, 5 * dpr, 0, 2 * Math.PI); g.fill();
      featuresDrawn++;
    }
    g.fillStyle = cameraImage >= 0 ? "#fafbfc" : "#39424c";
    const shot = cameraImage >= 0 ? `   frame at t = ${cameraImages[cameraImage].t.toFixed(2)} s` : "";
    g.fillText(`p (blue) → p* (red)   ${cam.width_px}×${cam.height_px} px${shot}`, 6 * dpr, image.height - 6 * dpr);
  }

  // --- set tasks ---------------------------------------------------------------------------------------------
  const tasksDiv = document.getElementById("tasks");
  const taskRows = D.set_tasks.map((task) => {
    const div = document.createElement("div");
    div.className = "task";
    div.innerHTML = '<span class="chip"></span><span class="name"></span><span class="value"></span>';
    div.querySelector(".name").textContent = task.name;
    tasksDiv.appendChild(div);
    return { task, chip: div.querySelector(".chip"), value: div.querySelector(".value") };
  });
  const excluded = document.createElement("div");
  if (A.excluded_joint) tasksDiv.appendChild(excluded);
  if (!taskRows.length) tasksDiv.innerHTML = '<span class="none">no set-based tasks in this run</span>';
  function drawTasks(k) {
    for (const r of taskRows) {
      const on = k >= 0 && A[r.task.active][k] > 0.5;
      r.chip.textContent = on ? "active" : "inactive";
      r.chip.classList.toggle("on", on);
      const v = k >= 0 ? A[r.task.value][k] : NaN;
      r.value.textContent = finite(v) ? `${r.task.value} = ${v.toFixed(3)}` : "";
    }
    if (A.excluded_joint) {
      const j = k >= 0 ? A.excluded_joint[k] : 0;
      excluded.textContent = j > 0 ? `joint task ${j} excluded` : "no joint task excluded";
    }
  }

  // --- time series -------------------------------------------------------------------------------------------
  const seriesDiv = document.getElementById("series");
  const plots = D.series.map((spec) => {
    const canvas = document.createElement("canvas");
    seriesDiv.appendChild(canvas);
    const plot = { spec, canvas, background: null };
    const seek = (e) => { const rect = canvas.getBoundingClientRect(); setFrameAt(plot.timeOf(e.clientX - rect.left)); };
    canvas.addEventListener("pointerdown", (e) => { canvas.setPointerCapture(e.pointerId); pause(); seek(e); });
    canvas.addEventListener("pointermove", (e) => { if (e.buttons & 1) seek(e); });
    return plot;
  });
  const niceTicks = (lo, hi, count) => {
    const step0 = (hi - lo) / Math.max(count, 1), mag = Math.pow(10, Math.floor(Math.log10(step0)));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= step0) || step0;
    const ticks = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) ticks.push(Math.abs(v) < 1e-12 * step ? 0 : v);
    return ticks;
  };
  function drawBackground(plot) {
    const { spec, canvas } = plot;
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.round(canvas.clientWidth * dpr); canvas.height = Math.round(canvas.clientHeight * dpr);
    const W = canvas.width, H = canvas.height, L = 46 * dpr, R = 6 * dpr, TOP = 16 * dpr, B = 16 * dpr;
    const values = spec.arrays.map((name) => A[name]);
    let lo = Infinity, hi = -Infinity;
    const tr = spec.log ? (v) => (v > 0 ? Math.log10(v) : NaN) : (v) => v * spec.scale;
    for (const a of values) for (let k = 0; k < N; k++) { const v = tr(a[k]); if (finite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; } }
    for (const r of spec.refs) { const v = tr(r.value); if (finite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }
    if (!finite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-12) { lo -= 0.5; hi += 0.5; }
    const pad = 0.06 * (hi - lo); lo -= pad; hi += pad;
    const x = (t) => L + (W - L - R) * (t1 > t0 ? (t - t0) / (t1 - t0) : 0);
    const y = (v) => TOP + (H - TOP - B) * (1 - (v - lo) / (hi - lo));
    plot.x = x; plot.timeOf = (cssX) => t0 + (cssX * dpr - L) / (W - L - R) * (t1 - t0);
    const g = canvas.getContext("2d");
    g.fillStyle = "#fff"; g.fillRect(0, 0, W, H);
    if (spec.shade && A[spec.shade]) {  // where the set task is active
      g.fillStyle = "rgba(255,127,14,0.18)";
      for (let k = 0; k < N - 1; k++) if (A[spec.shade][k] > 0.5) g.fillRect(x(T[k]), TOP, Math.max(x(T[k + 1]) - x(T[k]), 1), H - TOP - B);
    }
    g.font = `${10 * dpr}px system-ui, sans-serif`; g.lineWidth = 1;
    g.strokeStyle = "#e3e6ea"; g.fillStyle = "#59636e"; g.textAlign = "right"; g.textBaseline = "middle";
    const yTicks = spec.log ? niceTicks(Math.floor(lo), Math.ceil(hi), Math.min(4, Math.ceil(hi) - Math.floor(lo))).filter((v) => v >= lo && v <= hi)
                            : niceTicks(lo, hi, 4);
    for (const v of yTicks) {
      g.beginPath(); g.moveTo(L, y(v)); g.lineTo(W - R, y(v)); g.stroke();
      g.fillText(spec.log ? `1e${Math.round(v)}` : String(+v.toPrecision(3)), L - 4 * dpr, y(v));
    }
    g.textAlign = "center"; g.textBaseline = "top";
    for (const t of niceTicks(t0, t1, 6)) g.fillText(String(+t.toPrecision(4)), x(t), H - B + 3 * dpr);
    for (const r of spec.refs) {
      const v = tr(r.value);
      if (!finite(v)) continue;
      g.strokeStyle = r.color; g.setLineDash([5 * dpr, 4 * dpr]); g.lineWidth = 1 * dpr;
      g.beginPath(); g.moveTo(L, y(v)); g.lineTo(W - R, y(v)); g.stroke();
    }
    g.setLineDash([]);
    values.forEach((a, i) => {
      g.strokeStyle = spec.colors[i % spec.colors.length]; g.lineWidth = 1.2 * dpr;
      g.beginPath();
      let pen = false;
      for (let k = 0; k < N; k++) {
        const v = tr(a[k]);
        if (!finite(v)) { pen = false; continue; }
        if (pen) g.lineTo(x(T[k]), y(v)); else g.moveTo(x(T[k]), y(v));
        pen = true;
      }
      g.stroke();
    });
    g.textAlign = "left"; g.textBaseline = "top"; g.fillStyle = "#1b1f24";
    g.font = `600 ${11 * dpr}px system-ui, sans-serif`;
    const title = spec.title + (spec.unit ? ` [${spec.unit}]` : "");
    g.fillText(title, L, 2 * dpr);
    let lx = L + g.measureText(title).width + 10 * dpr;
    g.font = `${10 * dpr}px system-ui, sans-serif`;
    if (spec.labels.length > 1) spec.labels.forEach((label, i) => {
      g.fillStyle = spec.colors[i % spec.colors.length]; g.fillText(label, lx, 3 * dpr); lx += g.measureText(label).width + 6 * dpr;
    });
    for (const r of spec.refs) if (r.label !== "limit") { g.fillStyle = r.color; g.fillText(`- - ${r.label}`, lx, 3 * dpr); lx += g.measureText(`- - ${r.label}`).width + 6 * dpr; }
    plot.background = g.getImageData(0, 0, W, H);
  }
  function drawPlots(k) {
    for (const plot of plots) {
      if (!plot.background || plot.canvas.width !== Math.round(plot.canvas.clientWidth * (window.devicePixelRatio || 1))) drawBackground(plot);
      const g = plot.canvas.getContext("2d");
      g.putImageData(plot.background, 0, 0);
      if (k < 0) continue;
      const xc = plot.x(T[k]);
      g.strokeStyle = "#d62728"; g.lineWidth = 1.5 * (window.devicePixelRatio || 1);
      g.beginPath(); g.moveTo(xc, 0); g.lineTo(xc, plot.canvas.height); g.stroke();
    }
  }

  // --- the timeline ------------------------------------------------------------------------------------------
  const slider = document.getElementById("time"), clock = document.getElementById("clock");
  const playButton = document.getElementById("play"), speedSelect = document.getElementById("speed");
  slider.max = String(Math.max(N - 1, 0));
  let frame = -1, playing = false, playTime = t0, lastTick = null;
  const frameAt = (t) => {  // the last frame at or before t
    let lo = 0, hi = N - 1;
    if (N === 0) return -1;
    if (t <= T[0]) return 0;
    while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (T[mid] <= t) lo = mid; else hi = mid - 1; }
    return lo;
  };
  function show(k) {
    frame = k;
    if (k >= 0) {
      const pose = A.link_pose;
      links.forEach((g, i) => {
        const p = pose ? row("link_pose", k).subarray(7 * i, 7 * i + 7) : null;
        g.visible = !!p && finite(p[0]);
        if (g.visible) { g.position.set(p[0], p[1], p[2]); g.quaternion.set(p[3], p[4], p[5], p[6]); }
      });
      for (const path of paths) {
        path.now.geometry.setDrawRange(0, k + 1);
        const p = row(path.name, k);
        path.dot.visible = finite(p[0]);
        if (path.dot.visible) path.dot.position.set(p[0], p[1], p[2]);
      }
      for (const c of touched) c.mesh.material.emissive.setHex(c.force[k] > 0 ? 0x992200 : 0x000000);
      for (const c of arrows) {
        const f = row(`contact_${c.body}`, k), m = Math.hypot(f[3], f[4], f[5]);
        c.arrow.visible = finite(m) && m > 1e-9 && c.scale > 0;
        if (c.arrow.visible) {
          c.arrow.position.set(f[0], f[1], f[2]);
          c.arrow.setDirection(new THREE.Vector3(f[3] / m, f[4] / m, f[5] / m));
          c.arrow.setLength(Math.max(m * c.scale, 0.08), 0.06, 0.04);
        }
      }
      slider.value = String(k);
    }
    const t = k >= 0 ? T[k] : 0;
    const err = A.series_feature_error_norm || A.feature_error_norm;
    clock.textContent = `t = ${t.toFixed(2)} s / ${t1.toFixed(2)} s` + (err && k >= 0 && finite(err[k]) ? `   ‖p − p*‖ = ${err[k].toExponential(2)}` : "");
    drawImage(k);
    drawTasks(k);
    drawPlots(k);
    sceneDirty();
  }
  function setFrameAt(t) { playTime = Math.min(Math.max(t, t0), t1); show(frameAt(playTime)); }
  function play() {
    if (N < 2) return;
    if (frame >= N - 1) playTime = t0;
    playing = true; lastTick = null; playButton.innerHTML = "&#10074;&#10074;";
  }
  function pause() { playing = false; playButton.innerHTML = "&#9654;"; }
  playButton.addEventListener("click", () => (playing ? pause() : play()));
  slider.addEventListener("input", () => { pause(); const k = Number(slider.value); playTime = T[k]; show(k); });
  document.addEventListener("keydown", (e) => {
    if (e.target === speedSelect) return;
    if (e.code === "Space") { e.preventDefault(); playing ? pause() : play(); }
    else if (e.code === "ArrowRight" || e.code === "ArrowLeft") {
      if (e.target === slider) return;  // the slider steps itself
      pause(); const k = Math.min(Math.max(frame + (e.code === "ArrowRight" ? 1 : -1), 0), N - 1); playTime = T[k]; show(k);
    }
  });
  function tick(now) {
    if (playing) {
      if (lastTick !== null) playTime += (now - lastTick) / 1000 * Number(speedSelect.value);
      lastTick = now;
      if (playTime >= t1) { playTime = t1; pause(); }
      const k = frameAt(playTime);
      if (k !== frame) show(k);
    }
    requestAnimationFrame(tick);
  }
  window.addEventListener("resize", () => { for (const p of plots) p.background = null; show(frame); });

  const params = new URLSearchParams(window.location.search);
  setFrameAt(params.has("t") ? Number(params.get("t")) : t0);
  if (params.get("play") === "1") play();
  requestAnimationFrame(tick);

  // --- for scripts and the browser test ----------------------------------------------------------------------
  const afterFrames = () => new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(resolve)));
  function vehicleBox() {  // the vehicle's bounding box on the page, in CSS pixels (null without a vehicle)
    if (!links.length || !links.some((g) => g.visible)) return null;
    viewer.scene.updateMatrixWorld(true);
    viewer.camera.updateMatrixWorld(true);
    const rect = viewer.renderer.domElement.getBoundingClientRect();
    const b = new THREE.Box3();
    for (const g of links) if (g.visible) b.expandByObject(g);
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (let i = 0; i < 8; i++) {
      const p = new THREE.Vector3(i & 1 ? b.max.x : b.min.x, i & 2 ? b.max.y : b.min.y, i & 4 ? b.max.z : b.min.z).project(viewer.camera);
      const u = rect.left + (p.x + 1) / 2 * rect.width, v = rect.top + (1 - p.y) / 2 * rect.height;
      x0 = Math.min(x0, u); x1 = Math.max(x1, u); y0 = Math.min(y0, v); y1 = Math.max(y1, v);
    }
    return { x0, y0, x1, y1 };
  }
  const rectOf = (el) => { const r = el.getBoundingClientRect(); return { x0: r.left, y0: r.top, x1: r.right, y1: r.bottom }; };
  window.uvmsReplay = {
    ready: true,
    nFrames: N,
    setTime(t) { pause(); setFrameAt(t); return this.settle(); },
    settle() { viewer.render(); return afterFrames(); },  // resolves once the current frame is on the screen
    frameAt(t) { return frameAt(t); },
    play() { play(); },
    pause() { pause(); },
    state() {
      return { t: frame >= 0 ? T[frame] : null, frame, playing, featuresDrawn, cameraImage,
               cameraImageTime: cameraImage >= 0 ? cameraImages[cameraImage].t : null, vehicleBox: vehicleBox(),
               viewBox: rectOf(viewer.renderer.domElement), imageBox: rectOf(image) };
    },
  };
})();
