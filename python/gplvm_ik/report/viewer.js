// The report's pose viewer: stick figures of every solved method side by
// side on one canvas, the hand target path (and the ball's, when known),
// play/pause, a frame slider, orbit by dragging, zoom with the wheel.
// Plain canvas 2D: no library, nothing loaded. Data: the JSON in
// <script id="viewer-data">: {"up": "y", "trajectories": [{"label", "fps",
// "parents": [J], "targets": [T][3], "ball": [T][3] | null,
// "figures": [{"name", "colour", "joints": [T][J][3], "pose_err_deg": [T] | null}]}]}.
(function () {
  "use strict";
  const root = document.getElementById("viewer");
  const data = JSON.parse(document.getElementById("viewer-data").textContent);
  const canvas = root.querySelector("canvas");
  const ctx = canvas.getContext("2d");
  const play = root.querySelector("[data-role=play]");
  const slider = root.querySelector("[data-role=frame]");
  const choice = root.querySelector("[data-role=trajectory]");
  const readout = root.querySelector("[data-role=readout]");

  let traj = 0, frame = 0, playing = true, last = null, clock = 0;
  let yaw = -0.6, pitch = 0.35, zoom = 1.0;

  data.trajectories.forEach(function (t, i) {
    const o = document.createElement("option");
    o.value = String(i);
    o.textContent = t.label + " (" + t.targets.length + " frames)";
    choice.appendChild(o);
  });

  // World to a y-up frame (files may be z-up).
  function upright(p) {
    return data.up === "z" ? [p[0], p[2], -p[1]] : p;
  }

  // Per trajectory: figure spacing and the scene's centre and size.
  function layout(t) {
    let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    const grow = function (p) {
      for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[k]); hi[k] = Math.max(hi[k], p[k]); }
    };
    t.figures[0].joints.forEach(function (f) { f.forEach(function (p) { grow(upright(p)); }); });
    t.targets.forEach(function (p) { grow(upright(p)); });
    const height = Math.max(hi[1] - lo[1], 1e-9);
    const width = Math.max(hi[0] - lo[0], hi[2] - lo[2], 0.5 * height);
    const spacing = 1.25 * width;
    const n = t.figures.length;
    const centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])];
    return { spacing: spacing, centre: centre, floor: lo[1], size: Math.max(height, n * spacing),
             shift: function (i) { return (i - 0.5 * (n - 1)) * spacing; } };
  }

  function projector(L) {
    const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    const dist = 2.2 * L.size / zoom, f = Math.min(canvas.width, canvas.height) * 1.1 * dist / L.size;
    return function (p, dx) {
      const q = upright(p);
      const x = q[0] + dx - L.centre[0], y = q[1] - L.centre[1], z = q[2] - L.centre[2];
      const x1 = cy * x + sy * z, z1 = -sy * x + cy * z;        // yaw about the vertical
      const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;       // pitch about the screen's x
      const w = f / (dist - z2);
      return [canvas.width / 2 + w * x1, canvas.height / 2 - w * y2];
    };
  }

  function polyline(pts, colour, widthPx, dash) {
    ctx.strokeStyle = colour;
    ctx.lineWidth = widthPx;
    ctx.setLineDash(dash || []);
    ctx.beginPath();
    pts.forEach(function (p, i) { if (i === 0) ctx.moveTo(p[0], p[1]); else ctx.lineTo(p[0], p[1]); });
    ctx.stroke();
    ctx.setLineDash([]);
  }

  function dot(p, r, colour) {
    ctx.fillStyle = colour;
    ctx.beginPath();
    ctx.arc(p[0], p[1], r, 0, 2 * Math.PI);
    ctx.fill();
  }

  function draw() {
    const t = data.trajectories[traj];
    const L = layout(t);
    const P = projector(L);
    ctx.fillStyle = "#fbfbfb";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    // The floor under the figures: a grid at the lowest point.
    const half = 0.5 * t.figures.length * L.spacing + 0.3 * L.spacing;
    for (let k = -4; k <= 4; k++) {
      const a = L.centre[0] + (k / 4) * half, b = L.centre[2] + (k / 4) * half;
      const fl = L.floor;
      polyline([P(data.up === "z" ? [a, L.centre[2] - half, fl] : [a, fl, L.centre[2] - half], 0),
                P(data.up === "z" ? [a, L.centre[2] + half, fl] : [a, fl, L.centre[2] + half], 0)], "#e2e2e2", 1);
      polyline([P(data.up === "z" ? [L.centre[0] - half, b, fl] : [L.centre[0] - half, fl, b], 0),
                P(data.up === "z" ? [L.centre[0] + half, b, fl] : [L.centre[0] + half, fl, b], 0)], "#e2e2e2", 1);
    }
    ctx.font = "13px sans-serif";
    ctx.textAlign = "center";
    t.figures.forEach(function (fig, i) {
      const dx = L.shift(i);
      // The hand target's whole path, and the ball's.
      if (t.ball) polyline(t.ball.map(function (p) { return P(p, dx); }), "#f0b070", 1, [4, 4]);
      polyline(t.targets.map(function (p) { return P(p, dx); }), "#d04040", 1, [2, 3]);
      const J = fig.joints[frame];
      t.parents.forEach(function (par, j) {
        if (par >= 0) polyline([P(J[par], dx), P(J[j], dx)], fig.colour, 3);
      });
      J.forEach(function (p) { dot(P(p, dx), 2.5, fig.colour); });
      if (t.ball) dot(P(t.ball[frame], dx), 6, "#f08020");
      dot(P(t.targets[frame], dx), 4, "#d04040");
      // The caption above the figure's root, at the top of the canvas.
      ctx.fillStyle = fig.colour;
      let caption = fig.name;
      if (fig.pose_err_deg) caption += " (pose error " + fig.pose_err_deg[frame].toFixed(1) + "\u00b0)";
      ctx.fillText(caption, P(J[0], dx)[0], 20);
    });
    slider.value = String(frame);
    readout.textContent = "frame " + (frame + 1) + " / " + t.targets.length + "  (" +
      (frame / t.fps).toFixed(2) + " s)";
  }

  function select(i) {
    traj = i;
    const T = data.trajectories[i].targets.length;
    frame = Math.min(frame, T - 1);
    slider.max = String(T - 1);
    root.setAttribute("data-viewer-frames", String(T));
    draw();
  }

  function tick(now) {
    if (playing && last !== null) {
      const t = data.trajectories[traj];
      clock += (now - last) / 1000;
      const step = Math.floor(clock * t.fps);
      if (step > 0) {
        clock -= step / t.fps;
        frame = (frame + step) % t.targets.length;
        draw();
      }
    }
    last = now;
    window.requestAnimationFrame(tick);
  }

  play.addEventListener("click", function () {
    playing = !playing;
    play.textContent = playing ? "pause" : "play";
  });
  slider.addEventListener("input", function () {
    frame = parseInt(slider.value, 10);
    playing = false;
    play.textContent = "play";
    draw();
  });
  choice.addEventListener("change", function () { select(parseInt(choice.value, 10)); });
  let drag = null;
  canvas.addEventListener("pointerdown", function (e) {
    drag = [e.clientX, e.clientY];
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointermove", function (e) {
    if (!drag) return;
    yaw += 0.01 * (e.clientX - drag[0]);
    pitch = Math.max(-1.5, Math.min(1.5, pitch + 0.01 * (e.clientY - drag[1])));
    drag = [e.clientX, e.clientY];
    draw();
  });
  canvas.addEventListener("pointerup", function () { drag = null; });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    zoom = Math.max(0.3, Math.min(5, zoom * Math.exp(-0.001 * e.deltaY)));
    draw();
  }, { passive: false });

  select(0);
  window.requestAnimationFrame(tick);
})();
