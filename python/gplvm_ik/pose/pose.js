// The posing page: the character in 3D (scene.js: camera, orbit, zoom, stick
// figure) with a handle per effector, pins, an orientation goal for the
// head, keyframes and their solved path, the latent point with the
// model's variance, and, when the server has two models (init.blend), a
// slider for the blend weight s. Every pose comes from the server's IKStream over the
// WebSocket at /ws; the page only draws. window.gplvmPose exposes what it
// showed (log: every pose message drawn; latencies: drag event to pose
// drawn, ms) for tests and benchmarks.
(function () {
  "use strict";
  const root = document.getElementById("pose");
  const canvas = root.querySelector("canvas.view");
  const latent = document.getElementById("latent");
  const lctx = latent.getContext("2d");
  const el = function (role) { return root.querySelector("[data-role=" + role + "]"); };
  const scene = window.GplvmScene.create(canvas, "y");
  scene.view.zoom = 0.8;  // one figure: room around it to drag the hands
  const HIT_PX = 16;

  let init = null, pose = null, L = null, path = null, frame = 0, playing = false, clock = 0, last = null;
  let seq = 0, dragging = null, depth = 0, grab = [0, 0];
  // targets: where each pinned or dragged handle's goal is; remembered: the
  // last target of a free handle (a ghost ring), where pinning it puts the pin.
  const pinned = new Set(), targets = {}, remembered = {}, pending = [], trail = [];
  let held = null;  // the head orientation captured when its goal was switched on
  const state = { log: [], latencies: [], stages: [], drawMs: [], errors: [], ready: false, handles: screenHandles, path: null,
                  exportUrl: null, sent: -1, blend: null };
  window.gplvmPose = state;

  const ws = new WebSocket("ws://" + location.host + "/ws");
  function send(msg) {
    if (ws.readyState !== WebSocket.OPEN) return;
    if (msg.seq !== undefined) state.sent = msg.seq;
    ws.send(JSON.stringify(msg));
  }

  // -- drawing --------------------------------------------------------------
  function handlePoint(name) {
    if (pinned.has(name) || dragging === name) return targets[name];
    return pose ? pose.effector_positions[name] : null;
  }

  function draw() {
    if (!init) return;
    const t0 = performance.now();
    paint();
    state.drawMs.push(performance.now() - t0);
    if (state.drawMs.length > 1000) state.drawMs.shift();
  }

  function paint() {
    const P = scene.camera(L);
    const ctx = scene.ctx;
    scene.background(L, P);
    const playingPath = path && (playing || el("frame").dataset.scrubbed === "1");
    if (playingPath) {
      init.effectors.forEach(function (name, e) {
        const k = path.effectors.indexOf(name);
        if (k >= 0) scene.polyline(path.targets.map(function (t) { return P.project(t[k]); }), "#d04040", 1, [2, 3]);
      });
      scene.figure(P, path.joints[frame], init.parents, "#1f5fbf");
      path.effectors.forEach(function (name, k) { scene.dot(P.project(path.targets[frame][k]), 5, "#d04040"); });
    } else if (pose) {
      scene.figure(P, pose.joints, init.parents, "#1f5fbf");
      ctx.font = "12px sans-serif";
      ctx.textAlign = "left";
      init.effectors.forEach(function (name) {
        const p = handlePoint(name);
        if (!p) return;
        const s = P.project(p);
        const colour = dragging === name ? "#e07010" : (pinned.has(name) ? "#d04040" : "#2a7ad0");
        scene.dot(s, 7, colour, !(pinned.has(name) || dragging === name));
        if (remembered[name] && !pinned.has(name) && dragging !== name)
          scene.polyline(circle(P.project(remembered[name]), 5), "#2a7ad0", 1, [2, 2]);
        ctx.fillStyle = colour;
        ctx.fillText(name, s[0] + 10, s[1] - 8);
      });
    }
    if (playingPath) drawLatent(path.view, path.view_x[frame], path.sigma2[frame]);
    else drawLatent(pose ? pose.view : 0, pose ? pose.view_x : null, pose ? pose.sigma2 : null);
  }

  // The latent figure shows one model's plane: with a blend, the model of
  // the larger weight (its part of x; the server says which, "view").
  let latentImage = null, latentView = -1;
  function latentOf(view) { return init.blend ? init.blend.latents[view] : init.latent; }
  function latentPixel(x) {
    const g = latentOf(latentView);
    const a = x[0], b = x.length > 1 ? x[1] : 0;
    return [(a - g.x0) / (g.x1 - g.x0) * latent.width, latent.height - (b - g.y0) / (g.y1 - g.y0) * latent.height];
  }

  function buildLatentImage(view) {
    latentView = view;
    const g = latentOf(view), n = g.n;
    const off = document.createElement("canvas");
    off.width = n;
    off.height = n;
    const octx = off.getContext("2d");
    const img = octx.createImageData(n, n);
    let lo = Infinity, hi = -Infinity;
    g.log_precision.forEach(function (v) { lo = Math.min(lo, v); hi = Math.max(hi, v); });
    for (let r = 0; r < n; r++) {
      for (let c = 0; c < n; c++) {
        const v = Math.round(40 + 200 * (g.log_precision[r * n + c] - lo) / Math.max(hi - lo, 1e-12));
        const i = 4 * ((n - 1 - r) * n + c);  // row 0 of the grid is the bottom
        img.data[i] = img.data[i + 1] = img.data[i + 2] = v;
        img.data[i + 3] = 255;
      }
    }
    octx.putImageData(img, 0, 0);
    // The figure's fixed part, once: the variance image at the canvas's size and the training points.
    latentImage = document.createElement("canvas");
    latentImage.width = latent.width;
    latentImage.height = latent.height;
    const bg = latentImage.getContext("2d");
    bg.imageSmoothingEnabled = true;
    bg.drawImage(off, 0, 0, latent.width, latent.height);
    bg.strokeStyle = "#d02020";
    bg.lineWidth = 1;
    bg.beginPath();
    g.points.forEach(function (p) {
      const s = latentPixel(p);
      bg.moveTo(s[0] - 2, s[1] - 2); bg.lineTo(s[0] + 2, s[1] + 2);
      bg.moveTo(s[0] - 2, s[1] + 2); bg.lineTo(s[0] + 2, s[1] - 2);
    });
    bg.stroke();
  }

  function drawLatent(view, x, s2) {
    if (view !== latentView) { buildLatentImage(view); trail.length = 0; }
    lctx.drawImage(latentImage, 0, 0);
    const pts = path && state.showPathLatent && path.view === view ? path.view_x : trail;
    if (pts.length > 1) {
      lctx.strokeStyle = "#10a0c0";
      lctx.beginPath();
      pts.forEach(function (p, i) { const s = latentPixel(p); if (i) lctx.lineTo(s[0], s[1]); else lctx.moveTo(s[0], s[1]); });
      lctx.stroke();
    }
    if (!x) return;
    const s = latentPixel(x);
    lctx.fillStyle = "#00e0ff";
    lctx.strokeStyle = "#003040";
    lctx.beginPath();
    lctx.arc(s[0], s[1], 5, 0, 2 * Math.PI);
    lctx.fill();
    lctx.stroke();
    const t = latentOf(view).sigma2_train;
    const out = el("model");
    out.textContent = (init.blend ? init.blend.names[view] + ": " : "") +
      "latent point (" + x.map(function (v) { return v.toFixed(3); }).join(", ") + ")\n" +
      "model variance \u03c3\u00b2(x) = " + s2.toPrecision(4) + "\n" + "(" + (s2 / t.median).toFixed(2) +
      "x the training points' median; their largest is " + (t.max / t.median).toFixed(2) + "x)" +
      (s2 > t.max ? "\nthis pose has left the data" : "");
    out.className = "readout" + (s2 > t.max ? " warn" : "");
  }

  // -- handles ---------------------------------------------------------------
  // Each handle's position on the page (CSS pixels from the viewport's corner).
  function screenHandles() {
    if (!init || !pose) return {};
    const P = scene.camera(L), r = canvas.getBoundingClientRect(), out = {};
    init.effectors.forEach(function (name) {
      const p = handlePoint(name);
      if (!p) return;
      const s = P.project(p);
      out[name] = { x: r.left + s[0] * r.width / canvas.width, y: r.top + s[1] * r.height / canvas.height,
                    pinned: pinned.has(name) };
    });
    return out;
  }

  function hit(e) {
    if (!init || !pose || playing) return null;
    const P = scene.camera(L), px = scene.pixel(e);
    let best = null, bestD = HIT_PX;
    init.effectors.forEach(function (name) {
      const p = handlePoint(name);
      if (!p) return;
      const s = P.project(p), d = Math.hypot(s[0] - px[0], s[1] - px[1]);
      if (d < bestD) { best = name; bestD = d; }
    });
    return best;
  }

  function circle(c, r) {
    const out = [];
    for (let k = 0; k <= 16; k++) out.push([c[0] + r * Math.cos(k * Math.PI / 8), c[1] + r * Math.sin(k * Math.PI / 8)]);
    return out;
  }

  function setPinned(name, on) {
    if (on) {
      targets[name] = (remembered[name] || handlePoint(name)).slice();
      delete remembered[name];
      pinned.add(name);
      send({ type: "pin", effector: name, pinned: true, target: targets[name], seq: ++seq });
    } else {
      pinned.delete(name);
      delete targets[name];
      send({ type: "pin", effector: name, pinned: false, seq: ++seq });
      if (name === "head" && el("orient").checked) { el("orient").checked = false; held = null; }
    }
    const box = root.querySelector("input[data-effector='" + name + "']");
    if (box) box.checked = on;
    el("orient").disabled = !pinned.has("head");
    draw();
  }

  scene.controls(draw, {
    down: function (e) {
      const name = hit(e);
      if (!name) return false;
      const P = scene.camera(L), p = handlePoint(name), s = P.project(p), px = scene.pixel(e);
      dragging = name;
      depth = s[2];
      grab = [px[0] - s[0], px[1] - s[1]];
      targets[name] = p.slice();
      draw();
      return true;
    },
    move: function (e) {
      const P = scene.camera(L), px = scene.pixel(e);
      const t = P.unproject([px[0] - grab[0], px[1] - grab[1]], depth);
      targets[dragging] = t;
      seq += 1;
      pending.push([seq, e.timeStamp, performance.now()]);
      send({ type: "drag", effector: dragging, target: t, seq: seq });
      draw();
    },
    up: function () {
      const name = dragging;
      dragging = null;
      if (!pinned.has(name)) remembered[name] = targets[name];
      send({ type: "release", effector: name, seq: ++seq });
      draw();
    },
  });
  canvas.addEventListener("dblclick", function (e) {
    const name = hit(e);
    if (name) setPinned(name, !pinned.has(name));
  });

  // -- the head's orientation goal ------------------------------------------
  function quatMul(a, b) {
    return [a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]];
  }
  function sendOrientation() {
    if (!el("orient").checked || !held) { send({ type: "orient", effector: "head", orientation: null, seq: ++seq }); return; }
    const a = parseFloat(el("turn").value) * Math.PI / 360;  // half the angle
    const turn = init.up === "z" ? [Math.cos(a), 0, 0, Math.sin(a)] : [Math.cos(a), 0, Math.sin(a), 0];
    send({ type: "orient", effector: "head", orientation: quatMul(turn, held), seq: ++seq });
  }
  el("orient").addEventListener("change", function () {
    held = el("orient").checked && pose ? pose.effector_orientations.head.slice() : null;
    sendOrientation();
  });
  el("turn").addEventListener("input", sendOrientation);
  el("home").addEventListener("click", function () {
    pinned.clear();
    Object.keys(targets).forEach(function (k) { delete targets[k]; });
    Object.keys(remembered).forEach(function (k) { delete remembered[k]; });
    root.querySelectorAll("input[data-effector]").forEach(function (b) { b.checked = false; });
    el("orient").checked = false;
    el("orient").disabled = true;
    held = null;
    send({ type: "home", seq: ++seq });
  });

  // -- the style blend (two models) ---------------------------------------------
  function showBlend(s) {
    const b = init.blend;
    el("blend-readout").textContent = "s = " + s.toFixed(2) + ": " + b.names[0] + " weighted " + (1 - s).toFixed(2) +
      ", " + b.names[1] + " " + s.toFixed(2);
  }
  el("blend").addEventListener("input", function () {
    const s = parseFloat(el("blend").value);
    if (!init || !init.blend || !isFinite(s) || s < 0 || s > 1) return;
    state.blend = s;
    showBlend(s);
    send({ type: "blend", s: s, seq: ++seq });
  });

  // -- keyframes and the path -------------------------------------------------
  el("add-key").addEventListener("click", function () {
    send({ type: "keyframe", time: parseFloat(el("time").value) || 0 });
    el("time").value = String(Math.round(10 * ((parseFloat(el("time").value) || 0) + 1)) / 10);
  });
  el("solve-path").addEventListener("click", function () { send({ type: "path" }); el("path").textContent = "solving..."; });
  el("play").addEventListener("click", function () {
    playing = !playing;
    el("play").textContent = playing ? "pause" : "play";
    state.showPathLatent = playing;
    last = null;
    draw();
  });
  el("frame").addEventListener("input", function () {
    frame = parseInt(el("frame").value, 10);
    playing = false;
    el("play").textContent = "play";
    el("frame").dataset.scrubbed = "1";
    state.showPathLatent = true;
    draw();
  });

  function showKeyframes(list) {
    const ol = el("keys");
    ol.textContent = "";
    list.forEach(function (k, i) {
      const li = document.createElement("li");
      li.textContent = k.time.toFixed(2) + " s: " + Object.keys(k.targets).join(", ") +
        (Object.keys(k.orientations).length ? " (head oriented)" : "") + " ";
      const del = document.createElement("button");
      del.type = "button";
      del.textContent = "delete";
      del.addEventListener("click", function () { send({ type: "keyframe_delete", index: i }); });
      li.appendChild(del);
      ol.appendChild(li);
    });
  }

  function tick(now) {
    if (playing && path && last !== null) {
      clock += (now - last) / 1000;
      const step = Math.floor(clock * init.fps);
      if (step > 0) {
        clock -= step / init.fps;
        frame = (frame + step) % path.times.length;
        el("frame").value = String(frame);
        draw();
      }
    }
    last = now;
    window.requestAnimationFrame(tick);
  }

  // -- messages ------------------------------------------------------------------
  function status(text) { el("status").textContent = text; }

  ws.addEventListener("message", function (ev) {
    const msg = JSON.parse(ev.data);
    if (msg.type === "init") {
      init = msg;
      L = scene.layout(init.bounds, 1);
      buildLatentImage(0);
      if (init.blend) {
        el("blend-a").textContent = init.blend.names[0];
        el("blend-b").textContent = init.blend.names[1];
        el("blend").value = String(init.blend.s);
        state.blend = init.blend.s;
        showBlend(init.blend.s);
        el("blend-box").hidden = false;
      }
      const box = el("handles");
      init.effectors.forEach(function (name) {
        const label = document.createElement("label");
        const input = document.createElement("input");
        input.type = "checkbox";
        input.dataset.effector = name;
        input.addEventListener("change", function () { if (pose) setPinned(name, input.checked); });
        label.appendChild(input);
        label.appendChild(document.createTextNode(" " + name + " pinned"));
        box.appendChild(label);
      });
      el("orient").disabled = true;
      if (init.effectors.indexOf("head") < 0) el("orient").parentNode.hidden = true;
    } else if (msg.type === "pose") {
      pose = msg;
      if (msg.view === latentView) trail.push(msg.view_x);
      if (trail.length > 60) trail.shift();
      if (!playing) { el("frame").dataset.scrubbed = "0"; state.showPathLatent = false; }
      draw();
      const drawn = performance.now();
      while (pending.length && pending[0][0] <= msg.seq) {
        const ev = pending.shift();
        state.latencies.push(drawn - ev[1]);
        state.stages.push([ev[2] - ev[1], drawn - ev[2]]);  // event to handler, handler to pose drawn
      }
      state.log.push({ seq: msg.seq, solved: msg.solved, start: msg.start, x: msg.x, y: msg.y, joints: msg.joints,
                       blend: msg.blend, view: msg.view, status: msg.status, error_mm: msg.error_mm, sigma2: msg.sigma2,
                       ms: msg.ms, drawn: drawn });
      status(msg.status + ": goals " + (msg.solved.effectors.join(", ") || "none (home pose)") +
             (msg.blend !== null ? " at s = " + msg.blend.toFixed(2) : "") + ", largest error " + msg.error_mm.toExponential(2) + " mm, solved in " + msg.ms.toFixed(2) + " ms");
      if (!state.ready) { state.ready = true; root.dataset.state = "ready"; }
    } else if (msg.type === "keyframes") {
      showKeyframes(msg.keyframes);
    } else if (msg.type === "path") {
      path = msg;
      state.path = msg;
      frame = 0;
      el("frame").max = String(msg.times.length - 1);
      el("frame").disabled = false;
      el("play").disabled = false;
      el("path").textContent = msg.times.length + " frames at " + init.fps + " Hz; largest goal error " +
        Math.max.apply(null, msg.errors_mm).toExponential(2) + " mm";
      send({ type: "export" });
    } else if (msg.type === "export") {
      el("export").href = msg.url;
      el("export").hidden = false;
      state.exportUrl = msg.url;
    } else if (msg.type === "error") {
      state.errors.push(msg.message);
      status("server: " + msg.message);
    }
  });
  ws.addEventListener("close", function () { root.dataset.state = "closed"; status("disconnected from the server"); });

  window.requestAnimationFrame(tick);
})();
