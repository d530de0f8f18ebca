// Drawing the arena on a canvas, and a live stream of frames. Shared by the child's page and the
// therapist's page. Plain JS, no libraries.
"use strict";

const Arena = (() => {
  const COLORS = {
    floor: "#fdfbf3", wall: "#1f2a44", grid: "#ece7d6", box: "#2f5d8a", circle: "#2f5d8a",
    star: "#f2b705", starEdge: "#7a5a00", robot: "#ffffff", robotEdge: "#1f2a44", nose: "#d9480f",
    trail: "#6c8ebf", ghost: "rgba(120,120,120,0.55)", fan: "32, 140, 120",
  };

  function reducedMotion() {
    return window.matchMedia && window.matchMedia("(prefers-reduced-motion: reduce)").matches;
  }

  class View {
    constructor(canvas, level, angles) {
      this.canvas = canvas;
      this.ctx = canvas.getContext("2d");
      this.level = level;
      this.angles = angles;
      this.frame = null;       // the latest frame
      this.previous = null;    // the one before it (for smooth motion)
      this.arrivedAt = 0;
      this.interval = 1000 / 30;
      this.trail = [];
      this.ghostTrail = [];
      this.events = new Map();
      this.dragging = null;    // {kind, x, y} drawn while the child drags something
      this.selected = null;    // an item id chosen by keyboard
      this.resize();
      window.addEventListener("resize", () => this.resize());
    }

    resize() {
      const rect = this.canvas.getBoundingClientRect();
      const ratio = window.devicePixelRatio || 1;
      this.canvas.width = Math.max(1, Math.round(rect.width * ratio));
      this.canvas.height = Math.max(1, Math.round(rect.height * ratio));
      const a = this.level.arena;
      const pad = 12 * ratio;
      this.scale = Math.min((this.canvas.width - 2 * pad) / (a.xmax - a.xmin), (this.canvas.height - 2 * pad) / (a.ymax - a.ymin));
      this.ox = (this.canvas.width - this.scale * (a.xmax - a.xmin)) / 2;
      this.oy = (this.canvas.height - this.scale * (a.ymax - a.ymin)) / 2;
      this.ratio = ratio;
    }

    // world (m) <-> canvas pixels; y points up in the world
    px(x, y) {
      const a = this.level.arena;
      return [this.ox + (x - a.xmin) * this.scale, this.canvas.height - this.oy - (y - a.ymin) * this.scale];
    }
    world(clientX, clientY) {
      const rect = this.canvas.getBoundingClientRect();
      const cx = (clientX - rect.left) * this.ratio, cy = (clientY - rect.top) * this.ratio;
      const a = this.level.arena;
      return [a.xmin + (cx - this.ox) / this.scale, a.ymin + (this.canvas.height - this.oy - cy) / this.scale];
    }
    inside(x, y) {
      const a = this.level.arena;
      return x > a.xmin && x < a.xmax && y > a.ymin && y < a.ymax;
    }

    // a frame applies idempotently: trail points from trail_from on, events by seq
    push(frame) {
      this.trail.length = Math.min(this.trail.length, frame.trail_from);
      for (const p of frame.trail) this.trail.push(p);
      if (frame.ghost) {
        this.ghostTrail.length = Math.min(this.ghostTrail.length, frame.ghost.trail_from);
        for (const p of frame.ghost.trail) this.ghostTrail.push(p);
      } else {
        this.ghostTrail = [];
      }
      for (const e of frame.events) this.events.set(e.seq, e);
      this.previous = this.frame;
      this.frame = frame;
      const now = performance.now();
      if (this.arrivedAt) this.interval = 0.8 * this.interval + 0.2 * Math.min(200, now - this.arrivedAt);
      this.arrivedAt = now;
    }

    itemAt(x, y) {
      if (!this.frame) return null;
      for (const item of [...this.frame.items].reverse()) {
        if (item.collected) continue;
        const r = item.kind === "box" ? Math.max(item.width, item.height) / 2 + 0.02 : item.radius + 0.02;
        if (Math.hypot(item.x - x, item.y - y) <= r) return item;
      }
      return null;
    }

    robotPose() {
      const f = this.frame;
      if (!f) return null;
      const p = this.previous;
      if (!p || reducedMotion() || p.attempt !== f.attempt) return f.robot;
      // draw between the last two frames, one frame behind: smooth at any display rate
      const k = Math.min(1, (performance.now() - this.arrivedAt) / this.interval);
      let dh = f.robot.heading_deg - p.robot.heading_deg;
      dh = ((dh + 540) % 360) - 180;
      return { x: p.robot.x + k * (f.robot.x - p.robot.x), y: p.robot.y + k * (f.robot.y - p.robot.y), heading_deg: p.robot.heading_deg + k * dh };
    }

    draw() {
      const ctx = this.ctx, a = this.level.arena, s = this.scale;
      ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
      const [x0, y0] = this.px(a.xmin, a.ymax);
      ctx.fillStyle = COLORS.floor;
      ctx.fillRect(x0, y0, (a.xmax - a.xmin) * s, (a.ymax - a.ymin) * s);
      ctx.strokeStyle = COLORS.grid;
      ctx.lineWidth = this.ratio;
      for (let gx = Math.ceil(a.xmin * 10) / 10; gx < a.xmax; gx += 0.1) {
        const [p] = this.px(gx, 0); ctx.beginPath(); ctx.moveTo(p, y0); ctx.lineTo(p, y0 + (a.ymax - a.ymin) * s); ctx.stroke();
      }
      for (let gy = Math.ceil(a.ymin * 10) / 10; gy < a.ymax; gy += 0.1) {
        const [, q] = this.px(0, gy); ctx.beginPath(); ctx.moveTo(x0, q); ctx.lineTo(x0 + (a.xmax - a.xmin) * s, q); ctx.stroke();
      }
      ctx.strokeStyle = COLORS.wall;
      ctx.lineWidth = 6 * this.ratio;
      ctx.strokeRect(x0, y0, (a.xmax - a.xmin) * s, (a.ymax - a.ymin) * s);

      const items = this.frame ? this.frame.items : this.level.items.map((item, i) => ({ id: i + 1, ...item }));
      for (const item of items) if (!item.collected) this.drawItem(item, item.id === this.selected);
      if (this.dragging) this.drawItem(this.dragging, true, 0.6);

      this.drawTrail(this.ghostTrail, COLORS.ghost, 2);
      this.drawTrail(this.trail, COLORS.trail, 3);
      const pose = this.robotPose() || { x: this.level.start.x, y: this.level.start.y, heading_deg: this.level.start.heading_deg };
      if (this.frame) this.drawFan(pose, this.frame.field.u);
      if (this.frame && this.frame.ghost) this.drawRobot(this.frame.ghost.robot, true);
      this.drawRobot(pose, false);
    }

    drawTrail(points, color, width) {
      if (points.length < 2) return;
      const ctx = this.ctx;
      ctx.strokeStyle = color;
      ctx.lineWidth = width * this.ratio;
      ctx.lineJoin = "round";
      ctx.beginPath();
      points.forEach(([x, y], i) => { const [px, py] = this.px(x, y); i ? ctx.lineTo(px, py) : ctx.moveTo(px, py); });
      ctx.stroke();
    }

    // the field's 36 activations as a soft fan of wedges around the robot: what it attends to
    drawFan(pose, u) {
      const ctx = this.ctx, [cx, cy] = this.px(pose.x, pose.y);
      const step = this.angles.length > 1 ? this.angles[1] - this.angles[0] : 5;
      for (let j = 0; j < u.length; j++) {
        const act = 1 / (1 + Math.exp(-u[j]));
        if (act < 0.02) continue;
        const r = (0.05 + 0.14 * act) * this.scale;
        const mid = -this.angles[j] * Math.PI / 180; // canvas angles run clockwise
        const half = step * Math.PI / 360;
        ctx.fillStyle = `rgba(${COLORS.fan}, ${0.08 + 0.45 * act})`;
        ctx.beginPath(); ctx.moveTo(cx, cy); ctx.arc(cx, cy, r, mid - half, mid + half); ctx.closePath(); ctx.fill();
      }
    }

    drawRobot(pose, ghost) {
      const ctx = this.ctx, [cx, cy] = this.px(pose.x, pose.y), r = 0.037 * this.scale;
      const h = -pose.heading_deg * Math.PI / 180;
      ctx.globalAlpha = ghost ? 0.45 : 1;
      ctx.fillStyle = COLORS.robot; ctx.strokeStyle = COLORS.robotEdge; ctx.lineWidth = 3 * this.ratio;
      ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      ctx.strokeStyle = ghost ? COLORS.robotEdge : COLORS.nose; ctx.lineWidth = 4 * this.ratio;
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(cx + Math.cos(h) * r * 1.5, cy + Math.sin(h) * r * 1.5); ctx.stroke();
      ctx.globalAlpha = 1;
    }

    drawItem(item, highlight, alpha = 1) {
      const ctx = this.ctx, [cx, cy] = this.px(item.x, item.y), s = this.scale;
      ctx.globalAlpha = alpha;
      ctx.lineWidth = (highlight ? 5 : 2) * this.ratio;
      if (item.kind === "target") {
        const r = Math.max((item.radius || 0.03) * s * 1.4, 14 * this.ratio);
        ctx.fillStyle = COLORS.star; ctx.strokeStyle = highlight ? COLORS.nose : COLORS.starEdge;
        ctx.beginPath();
        for (let k = 0; k < 10; k++) {
          const rr = k % 2 ? r * 0.45 : r, t = -Math.PI / 2 + k * Math.PI / 5;
          k ? ctx.lineTo(cx + rr * Math.cos(t), cy + rr * Math.sin(t)) : ctx.moveTo(cx + rr * Math.cos(t), cy + rr * Math.sin(t));
        }
        ctx.closePath(); ctx.fill(); ctx.stroke();
      } else if (item.kind === "box") {
        ctx.save(); ctx.translate(cx, cy); ctx.rotate(-(item.angle_deg || 0) * Math.PI / 180);
        ctx.fillStyle = COLORS.box; ctx.strokeStyle = highlight ? COLORS.nose : COLORS.wall;
        const w = (item.width || 0.06) * s, hh = (item.height || 0.06) * s;
        ctx.fillRect(-w / 2, -hh / 2, w, hh); ctx.strokeRect(-w / 2, -hh / 2, w, hh);
        ctx.restore();
      } else {
        ctx.fillStyle = COLORS.circle; ctx.strokeStyle = highlight ? COLORS.nose : COLORS.wall;
        ctx.beginPath(); ctx.arc(cx, cy, (item.radius || 0.04) * s, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      }
      ctx.globalAlpha = 1;
    }
  }

  // A socket that delivers hello / frame / reply messages to callbacks and reconnects calmly.
  function stream(url, handlers) {
    let socket = null, stopped = false, ref = 0;
    const pending = new Map();
    function open() {
      socket = new WebSocket(url);
      socket.onmessage = (message) => {
        const data = JSON.parse(message.data);
        if (data.type === "frame") handlers.frame && handlers.frame(data);
        else if (data.type === "hello") handlers.hello && handlers.hello(data);
        else if (data.type === "closed") { stopped = true; handlers.closed && handlers.closed(data); }
        else {
          const done = pending.get(data.ref); pending.delete(data.ref);
          if (done) done(data);
          handlers.reply && handlers.reply(data);
        }
      };
      socket.onclose = (event) => {
        if (event.code >= 4000) { stopped = true; handlers.refused && handlers.refused(event); return; }
        if (!stopped) setTimeout(open, 1500);
      };
    }
    open();
    return {
      send(command) {
        return new Promise((resolve) => {
          if (!socket || socket.readyState !== WebSocket.OPEN) return resolve({ type: "error", error: "not connected" });
          ref += 1; pending.set(ref, resolve);
          socket.send(JSON.stringify({ ref, command }));
        });
      },
      close() { stopped = true; if (socket) socket.close(); },
    };
  }

  return { View, stream, reducedMotion };
})();
