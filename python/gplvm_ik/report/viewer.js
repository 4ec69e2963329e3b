// The report's pose viewer: stick figures of every solved method side by
// side on one canvas, the hand target path (and the ball's, when known),
// play/pause, a frame slider, orbit by dragging, zoom with the wheel.
// Plain canvas 2D (scene.js: the camera and the drawing): no library, nothing loaded. Data: the JSON in
// <script id="viewer-data">: {"up": "y", "trajectories": [{"label", "fps",
// "parents": [J], "targets": [T][3], "ball": [T][3] | null,
// "figures": [{"name", "colour", "joints": [T][J][3], "pose_err_deg": [T] | null}]}]}.
(function () {
  "use strict";
  const root = document.getElementById("viewer");
  const data = JSON.parse(document.getElementById("viewer-data").textContent);
  const canvas = root.querySelector("canvas");
  const play = root.querySelector("[data-role=play]");
  const slider = root.querySelector("[data-role=frame]");
  const choice = root.querySelector("[data-role=trajectory]");
  const readout = root.querySelector("[data-role=readout]");

  let traj = 0, frame = 0, playing = true, last = null, clock = 0;
  const scene = window.GplvmScene.create(canvas, data.up);

  data.trajectories.forEach(function (t, i) {
    const o = document.createElement("option");
    o.value = String(i);
    o.textContent = t.label + " (" + t.targets.length + " frames)";
    choice.appendChild(o);
  });

  // Per trajectory: figure spacing and the scene's centre and size.
  function layout(t) {
    const points = t.targets.slice();
    t.figures[0].joints.forEach(function (f) { f.forEach(function (p) { points.push(p); }); });
    return scene.layout(points, t.figures.length);
  }

  function draw() {
    const t = data.trajectories[traj];
    const L = layout(t);
    const P = scene.camera(L);
    const ctx = scene.ctx;
    const at = function (p, dx) { return P.project(p, dx); };
    scene.background(L, P);
    ctx.font = "13px sans-serif";
    ctx.textAlign = "center";
    t.figures.forEach(function (fig, i) {
      const dx = L.shift(i);
      // The hand target's whole path, and the ball's.
      if (t.ball) scene.polyline(t.ball.map(function (p) { return at(p, dx); }), "#f0b070", 1, [4, 4]);
      scene.polyline(t.targets.map(function (p) { return at(p, dx); }), "#d04040", 1, [2, 3]);
      const J = fig.joints[frame];
      scene.figure(P, J, t.parents, fig.colour, dx);
      if (t.ball) scene.dot(at(t.ball[frame], dx), 6, "#f08020");
      scene.dot(at(t.targets[frame], dx), 4, "#d04040");
      // The caption above the figure's root, at the top of the canvas.
      ctx.fillStyle = fig.colour;
      let caption = fig.name;
      if (fig.pose_err_deg) caption += " (pose error " + fig.pose_err_deg[frame].toFixed(1) + "\u00b0)";
      ctx.fillText(caption, at(J[0], dx)[0], 20);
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
  scene.controls(draw);

  select(0);
  window.requestAnimationFrame(tick);
})();
