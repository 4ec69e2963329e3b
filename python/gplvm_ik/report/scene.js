// The 3D scene shared by the report's viewer and the posing page: a camera
// that orbits (drag) and zooms (wheel) about the scene's centre, the
// perspective projection and its inverse on a plane facing the camera, and
// stick figures, dots and lines on a plain canvas 2D. No library, nothing
// loaded. window.GplvmScene.create(canvas, up) returns the scene.
(function () {
  "use strict";

  function create(canvas, up) {
    const ctx = canvas.getContext("2d");
    const view = { yaw: -0.6, pitch: 0.35, zoom: 1.0 };

    // World to a y-up frame (files may be z-up), and back.
    function upright(p) { return up === "z" ? [p[0], p[2], -p[1]] : p; }
    function world(q) { return up === "z" ? [q[0], -q[2], q[1]] : q; }

    // The scene's centre and size from points [[x, y, z], ...] and the
    // number of figures placed side by side.
    function layout(points, figures) {
      const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
      points.forEach(function (p) {
        const q = upright(p);
        for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], q[k]); hi[k] = Math.max(hi[k], q[k]); }
      });
      const n = figures || 1;
      const height = Math.max(hi[1] - lo[1], 1e-9);
      const width = Math.max(hi[0] - lo[0], hi[2] - lo[2], 0.5 * height);
      const spacing = 1.25 * width;
      const centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])];
      return { spacing: spacing, centre: centre, floor: lo[1], size: Math.max(height, n * spacing), figures: n,
               shift: function (i) { return (i - 0.5 * (n - 1)) * spacing; } };
    }

    // The camera for a layout: project(p, dx) -> [screen x, screen y, depth]
    // (dx shifts a figure sideways) and unproject(screen, depth) -> p, the
    // world point at that screen position on the plane of that depth.
    function camera(L) {
      const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw), cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
      // Zooming moves the camera in: at zoom 1 the scene's size spans 1.1 times the canvas's shorter side.
      const dist = 2.2 * L.size / view.zoom, f = Math.min(canvas.width, canvas.height) * 1.1 * 2.2;
      function project(p, dx) {
        const q = upright(p);
        const x = q[0] + (dx || 0) - L.centre[0], y = q[1] - L.centre[1], z = q[2] - L.centre[2];
        const x1 = cy * x + sy * z, z1 = -sy * x + cy * z;        // yaw about the vertical
        const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;       // pitch about the screen's x
        const w = f / (dist - z2);
        return [canvas.width / 2 + w * x1, canvas.height / 2 - w * y2, z2];
      }
      function unproject(s, z2) {
        const w = f / (dist - z2);
        const x1 = (s[0] - canvas.width / 2) / w, y2 = (canvas.height / 2 - s[1]) / w;
        // The inverse rotation: screen right (cy, 0, sy), up (sp sy, cp, -sp cy), depth (-cp sy, sp, cp cy).
        return world([L.centre[0] + cy * x1 + sp * sy * y2 - cp * sy * z2,
                      L.centre[1] + cp * y2 + sp * z2,
                      L.centre[2] + sy * x1 - sp * cy * y2 + cp * cy * z2]);
      }
      return { project: project, unproject: unproject };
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

    function dot(p, r, colour, hollow) {
      ctx.beginPath();
      ctx.arc(p[0], p[1], r, 0, 2 * Math.PI);
      if (hollow) {
        ctx.strokeStyle = colour;
        ctx.lineWidth = 2;
        ctx.stroke();
      } else {
        ctx.fillStyle = colour;
        ctx.fill();
      }
    }

    // A clear canvas with the floor grid under the layout's figures.
    function background(L, P) {
      ctx.fillStyle = "#fbfbfb";
      ctx.fillRect(0, 0, canvas.width, canvas.height);
      const half = 0.5 * L.figures * L.spacing + 0.3 * L.spacing;
      const at = function (a, b) { return world([a, L.floor, b]); };
      for (let k = -4; k <= 4; k++) {
        const a = L.centre[0] + (k / 4) * half, b = L.centre[2] + (k / 4) * half;
        polyline([P.project(at(a, L.centre[2] - half)), P.project(at(a, L.centre[2] + half))], "#e2e2e2", 1);
        polyline([P.project(at(L.centre[0] - half, b)), P.project(at(L.centre[0] + half, b))], "#e2e2e2", 1);
      }
    }

    // Bones from each joint to its parent, and a dot per joint (one path
    // each: a figure costs two strokes, whatever its joint count).
    function figure(P, joints, parents, colour, dx) {
      const S = joints.map(function (p) { return P.project(p, dx); });
      ctx.strokeStyle = colour;
      ctx.lineWidth = 3;
      ctx.beginPath();
      parents.forEach(function (par, j) {
        if (par < 0) return;
        ctx.moveTo(S[par][0], S[par][1]);
        ctx.lineTo(S[j][0], S[j][1]);
      });
      ctx.stroke();
      ctx.fillStyle = colour;
      ctx.beginPath();
      S.forEach(function (s) { ctx.moveTo(s[0] + 2.5, s[1]); ctx.arc(s[0], s[1], 2.5, 0, 2 * Math.PI); });
      ctx.fill();
    }

    // Drag to orbit and wheel to zoom, then redraw(). hooks.down(e) may
    // claim a pointer-down (returning true): its moves and the release go
    // to hooks.move(e) and hooks.up(e) instead of the orbit. A claimed drag
    // follows pointerrawupdate where the browser has it: every move as it
    // arrives, not only the one aligned to the next display frame.
    function controls(redraw, hooks) {
      hooks = hooks || {};
      let drag = null, claimed = false;
      const raw = "onpointerrawupdate" in window;
      canvas.addEventListener("pointerdown", function (e) {
        claimed = hooks.down ? hooks.down(e) === true : false;
        drag = [e.clientX, e.clientY];
        canvas.setPointerCapture(e.pointerId);
      });
      if (raw) canvas.addEventListener("pointerrawupdate", function (e) { if (drag && claimed) hooks.move(e); });
      canvas.addEventListener("pointermove", function (e) {
        if (!drag) return;
        if (claimed) { if (!raw) hooks.move(e); return; }
        view.yaw += 0.01 * (e.clientX - drag[0]);
        view.pitch = Math.max(-1.5, Math.min(1.5, view.pitch + 0.01 * (e.clientY - drag[1])));
        drag = [e.clientX, e.clientY];
        redraw();
      });
      const end = function (e) {
        if (drag && claimed && hooks.up) hooks.up(e);
        drag = null;
        claimed = false;
      };
      canvas.addEventListener("pointerup", end);
      canvas.addEventListener("pointercancel", end);
      canvas.addEventListener("wheel", function (e) {
        e.preventDefault();
        view.zoom = Math.max(0.3, Math.min(5, view.zoom * Math.exp(-0.001 * e.deltaY)));
        redraw();
      }, { passive: false });
    }

    // Canvas pixels of a pointer event (the canvas may be scaled by CSS).
    function pixel(e) {
      const r = canvas.getBoundingClientRect();
      return [(e.clientX - r.left) * canvas.width / r.width, (e.clientY - r.top) * canvas.height / r.height];
    }

    return { ctx: ctx, view: view, upright: upright, layout: layout, camera: camera, polyline: polyline, dot: dot,
             background: background, figure: figure, controls: controls, pixel: pixel };
  }

  window.GplvmScene = { create: create };
})();
