// Drawing the arena on a canvas, and a live stream of frames. Shared by the child's page and the
// therapist's page. Plain JS, no libraries.
"use strict";

const Arena = (() => {
  const COLORS = {
    floor: "#fdfbf3", wall: "#1f2a44", grid: "#ece7d6", box: "#2f5d8a", circle: "#2f5d8a",
    star: "#f2b705", starEdge: "#7a5a00", robot: "#ffffff", robotEdge: "#1f2a44", nose: "#d9480f",
    trail: "#6c8ebf", ghost: "rgba(120,120,120,0.55)", fan: "32, 140, 120", fanEdge: "rgba(14, 92, 78, 0.85)",
    bump: "#c92a2a", pulse: "#ffb38a", glow: "rgba(255, 196, 0, 0.55)", glowEdge: "#e67700", start: "#8a94a6",
    // the arm at a table: plain light oak, a shirt of muted blue, skin
    table: "#e3cba8", tableGrid: "#d8bd96", tableEdge: "#9c7a52", shirt: "#7f9cbb", shirtEdge: "#3f5670",
    hair: "#7a5b43", hairEdge: "#4a3526", skin: "#f5d7b9", skinEdge: "#8a5a3a", goal: "rgba(31, 42, 68, 0.45)",
    cupInside: "#a9c4de",
  };
  const ROBOT_RADIUS_M = 0.037;
  // The arm at a table, seen from above (level.body "arm"): the right shoulder at (0, 0), +y
  // forward. Its segments' lengths and radii (m) come from the hello's "arm" (the engine's own
  // shapes); these are only the defaults.
  const ARM = {
    upper_m: 0.32, forearm_m: 0.33, shoulder: [0, 0], upper_radius_m: 0.045, forearm_radius_m: 0.035, palm_radius_m: 0.04,
    shoulder_deg: [-20, 160], elbow_deg: [0, 145], grasp_clearance_m: 0.02,
  };
  // the child's body at the table's near edge, as capsules {a, b, r}: the shoulders and the head
  const BODY = [
    { a: [-0.36, -0.11], b: [-0.04, -0.11], r: 0.1, part: "torso" },
    { a: [-0.2, -0.06], b: [-0.2, -0.06], r: 0.08, part: "head" },
  ];
  // the arm in a posture {shoulder, elbow, hand} as capsules {a, b, r}: upper arm, forearm, palm
  function armShapes(pose, arm = ARM) {
    return [
      { a: pose.shoulder, b: pose.elbow, r: arm.upper_radius_m },
      { a: pose.elbow, b: pose.hand, r: arm.forearm_radius_m },
      { a: pose.hand, b: pose.hand, r: arm.palm_radius_m },
    ];
  }
  // how far (x, y) is from a capsule's axis (m)
  function segmentDistance(x, y, c) {
    const [ax, ay] = c.a, [bx, by] = c.b, dx = bx - ax, dy = by - ay, n = dx * dx + dy * dy;
    const k = n > 0 ? Math.max(0, Math.min(1, ((x - ax) * dx + (y - ay) * dy) / n)) : 0;
    return Math.hypot(x - (ax + k * dx), y - (ay + k * dy));
  }
  const angleBetween = (from, to, k) => from + k * ((((to - from) % (2 * Math.PI)) + 3 * Math.PI) % (2 * Math.PI) - Math.PI);
  // the attention fan's strengths: opacity = base + gain * activation, radius (m) = r0 + r1 * activation
  const FANS = {
    off: null,
    soft: { base: 0.32, gain: 0.45, r0: 0.08, r1: 0.16, edge: false },
    clear: { base: 0.45, gain: 0.5, r0: 0.09, r1: 0.24, edge: true },
  };
  const WOBBLE_MS = 700, PULSE_MS = 900, BURST_MS = 1200;

  function reducedMotion() {
    return !!(window.matchMedia && window.matchMedia("(prefers-reduced-motion: reduce)").matches);
  }
  const nonNegative = (r) => (Number.isFinite(r) ? Math.max(0, r) : 0);

  class View {
    // options: fan ("off" | "soft" | "clear"), marks (draw each bump as a small ×, default true),
    // effects (a wobble or pulse at a bump, a celebration at a star; default false),
    // observe (follow the canvas's own size with a ResizeObserver; default false), showStart (a
    // dashed ring where the robot starts), arm (the hello's arm geometry, for a level whose body
    // is the arm), armField (draw the arm's field by azimuth round the shoulder; default true; the
    // palm's steering field is the arm's fan, drawn as the e-puck's is, with `fan`)
    constructor(canvas, level, angles, options = {}) {
      this.canvas = canvas;
      this.ctx = canvas.getContext("2d");
      this.fan = options.fan || "soft";
      this.marks = options.marks !== false;
      this.effects = !!options.effects;
      this.showStart = !!options.showStart;
      this.armField = options.armField !== false;  // the arm's field round its shoulder (the child's page: none)
      this.setLevel(level, angles, options.arm);
      this.resize();
      window.addEventListener("resize", () => this.resize());
      if (options.observe && window.ResizeObserver) {
        this.observer = new ResizeObserver(() => this.resize(true));
        this.observer.observe(canvas);
      }
    }

    // a new level (a plan's next step): everything drawn from frames starts afresh. `arm`: the
    // hello's arm geometry for a level whose body is the arm (defaults otherwise)
    setLevel(level, angles, arm = null) {
      this.level = level;
      this.angles = angles || [];
      this.arm = { ...ARM, ...(arm || {}) };
      this.restShapes = null;  // the arm at its start and the child's body, as capsules (made once)
      this.frame = null;       // the latest frame
      this.previous = null;    // the one before it (for smooth motion)
      this.arrivedAt = 0;
      this.interval = 1000 / 30;
      this.trail = [];
      this.ghostTrail = [];
      this.events = new Map();
      this.dragging = null;    // {kind, x, y} drawn while the child drags something
      this.selected = null;    // an item id chosen by keyboard
      this.bumpMarks = [];     // {x, y, seq, attempt}: every bump of this attempt, where it happened
      this.celebrations = [];  // {item, x, y, seq, attempt, at, kind: "burst" | "highlight"}
      this.shakes = [];        // {seq, at, kind: "wobble" | "pulse"}
      if (this.canvas.width > 1) this.resize();
    }

    resize(onlyIfChanged = false) {
      const rect = this.canvas.getBoundingClientRect();
      const ratio = window.devicePixelRatio || 1;
      const width = Math.max(1, Math.round(rect.width * ratio)), height = Math.max(1, Math.round(rect.height * ratio));
      if (onlyIfChanged && width === this.canvas.width && height === this.canvas.height && ratio === this.ratio) return;
      this.canvas.width = width;
      this.canvas.height = height;
      const a = this.level.arena;
      const pad = 12 * ratio;
      this.scale = Math.max(1e-6, Math.min((width - 2 * pad) / (a.xmax - a.xmin), (height - 2 * pad) / (a.ymax - a.ymin)));
      this.ox = (width - this.scale * (a.xmax - a.xmin)) / 2;
      this.oy = (height - this.scale * (a.ymax - a.ymin)) / 2;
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
    // metres per CSS pixel
    metresPerPixel() { return this.ratio / this.scale; }

    // a frame applies idempotently: trail points from trail_from on, events by seq. Returns the
    // events not seen before (the page's sounds follow them).
    push(frame) {
      const newAttempt = this.frame && this.frame.attempt !== frame.attempt;
      if (newAttempt) { this.bumpMarks = []; this.celebrations = []; this.shakes = []; }
      this.trail.length = Math.min(this.trail.length, frame.trail_from);
      for (const p of frame.trail) this.trail.push(p);
      if (frame.ghost) {
        this.ghostTrail.length = Math.min(this.ghostTrail.length, frame.ghost.trail_from);
        for (const p of frame.ghost.trail) this.ghostTrail.push(p);
      } else {
        this.ghostTrail = [];
      }
      const fresh = [];
      for (const e of frame.events) {
        if (this.events.has(e.seq)) continue;
        this.events.set(e.seq, e);
        fresh.push(e);
      }
      const now = performance.now();
      for (const e of fresh) {
        if (e.attempt !== undefined && e.attempt !== frame.attempt) continue;
        if (e.type === "bump") {
          // the robot's centre when it bumped (older servers: where the robot is now)
          const x = Number.isFinite(e.x) ? e.x : frame.robot.x, y = Number.isFinite(e.y) ? e.y : frame.robot.y;
          this.bumpMarks.push({ x, y, seq: e.seq, attempt: frame.attempt, at: now });
          this.shakes.push({ seq: e.seq, at: now, kind: reducedMotion() ? "pulse" : "wobble" });
        } else if (e.type === "reached") {
          const item = (frame.items || []).find((i) => i.id === e.item);
          const x = item ? item.x : frame.robot.x, y = item ? item.y : frame.robot.y;
          this.celebrations.push({ item: e.item, x, y, seq: e.seq, attempt: frame.attempt, at: now, kind: reducedMotion() ? "highlight" : "burst" });
        }
      }
      this.previous = this.frame;
      this.frame = frame;
      if (this.arrivedAt) this.interval = 0.8 * this.interval + 0.2 * Math.min(200, now - this.arrivedAt);
      this.arrivedAt = now;
      return fresh;
    }

    // the item under a point; the hit area is at least 26 CSS pixels round (a finger's width)
    itemAt(x, y) {
      if (!this.frame) return null;
      const least = 26 * this.metresPerPixel();
      let best = null, bestD = Infinity;
      for (const item of this.frame.items) {
        if (item.collected) continue;
        const own = item.kind === "box" ? Math.hypot(item.width, item.height) / 2 + 0.01 : item.radius + 0.02;
        const d = Math.hypot(item.x - x, item.y - y);
        if (d <= Math.max(own, least) && d < bestD) { best = item; bestD = d; }
      }
      return best;
    }

    // how far an item reaches from its centre as drawn (m): the star is drawn at least 14 px round
    reach(item) {
      if (item.kind === "box") return Math.hypot(item.width || 0.06, item.height || 0.06) / 2;
      if (item.kind === "target") return Math.max((item.radius || 0.03) * 1.4, 14 * this.metresPerPixel());
      return (item.radius || 0.04) * (this.isArm ? 1.43 : 1);  // the arm's cup: its handle too
    }

    // how far between the previous frame and the latest one to draw now (0..1)
    between() { return Math.min(1, (performance.now() - this.arrivedAt) / this.interval); }

    robotPose() {
      const f = this.frame;
      if (!f || !f.robot) return null;
      const p = this.previous;
      if (!p || !p.robot || reducedMotion() || p.attempt !== f.attempt) return f.robot;
      // draw between the last two frames, one frame behind: smooth at any display rate
      const k = this.between();
      let dh = f.robot.heading_deg - p.robot.heading_deg;
      dh = ((dh + 540) % 360) - 180;
      return { x: p.robot.x + k * (f.robot.x - p.robot.x), y: p.robot.y + k * (f.robot.y - p.robot.y), heading_deg: p.robot.heading_deg + k * dh };
    }

    get isArm() { return !!this.level && this.level.body === "arm"; }

    // what a piece must keep off at a table whatever the arm does: the start arm and the body
    startShapes() {
      if (!this.restShapes) this.restShapes = [...armShapes(this.startArm(), this.arm), ...BODY];
      return this.restShapes;
    }

    // the arm at the level's start: the palm where level.start is, the forearm along its heading
    startArm() {
      const st = this.level.start, h = st.heading_deg * Math.PI / 180, l2 = this.arm.forearm_m;
      return { shoulder: this.arm.shoulder, elbow: [st.x - l2 * Math.cos(h), st.y - l2 * Math.sin(h)], hand: [st.x, st.y] };
    }

    // a frame's arm {shoulder, elbow, hand} (the start's before any frame)
    armOf(frame) {
      if (!frame || !frame.arm) return this.startArm();
      return { shoulder: this.arm.shoulder, elbow: frame.arm.elbow, hand: frame.arm.hand };
    }

    // the arm to draw now: between the last two frames by joint angles (the segments keep their
    // lengths), as the robot is; reduced motion: the latest frame's
    armPose() {
      const f = this.frame, p = this.previous, now = this.armOf(f);
      if (!f || !f.arm || !p || !p.arm || reducedMotion() || p.attempt !== f.attempt) return now;
      const before = this.armOf(p), k = this.between(), [sx, sy] = this.arm.shoulder;
      const polar = (q) => ({
        a1: Math.atan2(q.elbow[1] - sy, q.elbow[0] - sx), a2: Math.atan2(q.hand[1] - q.elbow[1], q.hand[0] - q.elbow[0]),
      });
      const a = polar(before), b = polar(now);
      const a1 = angleBetween(a.a1, b.a1, k), a2 = angleBetween(a.a2, b.a2, k);
      const l1 = this.arm.upper_m, l2 = this.arm.forearm_m;  // the segments keep their lengths
      const elbow = [sx + l1 * Math.cos(a1), sy + l1 * Math.sin(a1)];
      return { shoulder: this.arm.shoulder, elbow, hand: [elbow[0] + l2 * Math.cos(a2), elbow[1] + l2 * Math.sin(a2)] };
    }

    // what is being shown now beside the plain scene (the browser tests read it)
    activeEffects(now = performance.now()) {
      const out = [];
      for (const s of this.shakes) if (now - s.at < (s.kind === "wobble" ? WOBBLE_MS : PULSE_MS)) out.push(s.kind);
      for (const c of this.celebrations) out.push(c.kind === "burst" && now - c.at >= BURST_MS ? "highlight" : c.kind);
      return out;
    }

    draw() {
      const ctx = this.ctx, a = this.level.arena, s = this.scale;
      const now = performance.now();
      ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
      const [x0, y0] = this.px(a.xmin, a.ymax);
      const arm = this.isArm;
      ctx.fillStyle = arm ? COLORS.table : COLORS.floor;
      ctx.fillRect(x0, y0, (a.xmax - a.xmin) * s, (a.ymax - a.ymin) * s);
      ctx.strokeStyle = arm ? COLORS.tableGrid : COLORS.grid;
      ctx.lineWidth = this.ratio;
      for (let gx = Math.ceil(a.xmin * 10) / 10; gx < a.xmax; gx += 0.1) {
        const [p] = this.px(gx, 0); ctx.beginPath(); ctx.moveTo(p, y0); ctx.lineTo(p, y0 + (a.ymax - a.ymin) * s); ctx.stroke();
      }
      for (let gy = Math.ceil(a.ymin * 10) / 10; gy < a.ymax; gy += 0.1) {
        const [, q] = this.px(0, gy); ctx.beginPath(); ctx.moveTo(x0, q); ctx.lineTo(x0 + (a.xmax - a.xmin) * s, q); ctx.stroke();
      }
      if (arm) this.drawBody();
      ctx.strokeStyle = arm ? COLORS.tableEdge : COLORS.wall;
      ctx.lineWidth = 6 * this.ratio;
      ctx.strokeRect(x0, y0, (a.xmax - a.xmin) * s, (a.ymax - a.ymin) * s);
      if (this.showStart && this.level.start) this.drawStart(this.level.start);

      const items = this.frame && this.frame.items ? this.frame.items : this.level.items.map((item, i) => ({ id: i + 1, ...item }));
      for (const c of this.celebrations) if (this.effects) this.drawGlow(c, now);
      for (const item of items) if (!item.collected) this.drawItem(item, item.id === this.selected);
      if (this.dragging) this.drawItem(this.dragging, true, 0.6);

      this.drawTrail(this.ghostTrail, COLORS.ghost, 2);
      this.drawTrail(this.trail, COLORS.trail, 3);
      if (arm) {
        // the arm: its field faintly round the shoulder, the goal it reaches for, a ghost's palm, the arm
        if (this.armField && this.frame && this.frame.arm && this.frame.arm.field_by_azimuth) this.drawArmField(this.frame.arm.field_by_azimuth);
        if (this.frame && this.frame.arm && this.frame.arm.goal) this.drawGoal(this.frame.arm.goal);
        if (this.frame && this.frame.ghost && this.frame.ghost.robot) this.drawPalm(this.frame.ghost.robot.x, this.frame.ghost.robot.y, true);
        // the palm's steering field as the e-puck's fan round the palm, under the arm; its decision over it
        const pose = this.armPose(), steering = this.frame && this.frame.arm && this.frame.arm.steering;
        const fanOn = !!steering && !!this.arm.steering_angles_deg && FANS[this.fan] !== null;
        if (fanOn) this.drawFan({ x: pose.hand[0], y: pose.hand[1] }, steering.u, this.arm.steering_angles_deg);
        this.drawArm(pose, now);
        if (fanOn && Number.isFinite(steering.decision_deg)) this.drawSteer(pose.hand, steering.decision_deg);
      } else {
        const pose = this.robotPose() || { x: this.level.start.x, y: this.level.start.y, heading_deg: this.level.start.heading_deg };
        if (this.frame && this.frame.field && this.frame.field.u) this.drawFan(pose, this.frame.field.u);
        if (this.frame && this.frame.ghost) this.drawRobot(this.frame.ghost.robot, true);
        this.drawRobot(pose, false, now);
      }
      if (this.marks) for (const mark of this.bumpMarks) this.drawMark(mark);
      if (this.effects) for (const c of this.celebrations) this.drawBurst(c, now);
    }

    drawStart(start) {
      const own = this.isArm ? this.arm.palm_radius_m : ROBOT_RADIUS_M;
      const ctx = this.ctx, [cx, cy] = this.px(start.x, start.y), r = nonNegative((own + 0.012) * this.scale);
      ctx.save();
      ctx.setLineDash([5 * this.ratio, 5 * this.ratio]);
      ctx.strokeStyle = COLORS.start; ctx.lineWidth = 2 * this.ratio;
      ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI); ctx.stroke();
      ctx.restore();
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

    // a heading field's activations as a fan of wedges around a point {x, y}, one per angle (deg):
    // what it attends to. The e-puck's field round the robot, the arm's steering field round the palm
    drawFan(pose, u, angles = this.angles) {
      const style = FANS[this.fan] === undefined ? FANS.soft : FANS[this.fan];
      if (!style || !u.length) return;
      const ctx = this.ctx, [cx, cy] = this.px(pose.x, pose.y);
      const step = angles.length > 1 ? angles[1] - angles[0] : 5;
      const half = step * Math.PI / 360;
      for (let j = 0; j < u.length && j < angles.length; j++) {
        const act = 1 / (1 + Math.exp(-u[j]));
        if (act < 0.02) continue;
        const r = nonNegative((style.r0 + style.r1 * act) * this.scale);
        const mid = -angles[j] * Math.PI / 180; // canvas angles run clockwise
        ctx.fillStyle = `rgba(${COLORS.fan}, ${Math.min(0.95, style.base + style.gain * act)})`;
        ctx.beginPath(); ctx.moveTo(cx, cy); ctx.arc(cx, cy, r, mid - half, mid + half); ctx.closePath(); ctx.fill();
        if (style.edge && act > 0.5) {
          ctx.strokeStyle = COLORS.fanEdge; ctx.lineWidth = 2 * this.ratio;
          ctx.beginPath(); ctx.arc(cx, cy, r, mid - half, mid + half); ctx.stroke();
        }
      }
    }

    drawRobot(pose, ghost, now = performance.now()) {
      const ctx = this.ctx, [cx, cy] = this.px(pose.x, pose.y), r = nonNegative(ROBOT_RADIUS_M * this.scale);
      let wobble = 0, pulse = 0;
      if (!ghost && this.effects) {
        for (const shake of this.shakes) {
          const age = now - shake.at;
          if (shake.kind === "wobble" && age < WOBBLE_MS) wobble += 0.14 * (1 - age / WOBBLE_MS) * Math.sin(age / 45);
          if (shake.kind === "pulse" && age < PULSE_MS) pulse = Math.max(pulse, 1 - age / PULSE_MS);
        }
      }
      const h = -(pose.heading_deg * Math.PI / 180) + wobble;
      ctx.globalAlpha = ghost ? 0.45 : 1;
      ctx.fillStyle = pulse > 0 ? COLORS.pulse : COLORS.robot; ctx.strokeStyle = COLORS.robotEdge; ctx.lineWidth = 3 * this.ratio;
      ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      if (pulse > 0) {
        ctx.strokeStyle = COLORS.bump; ctx.lineWidth = 3 * this.ratio;
        ctx.beginPath(); ctx.arc(cx, cy, nonNegative(r + 5 * this.ratio), 0, 2 * Math.PI); ctx.stroke();
      }
      ctx.strokeStyle = ghost ? COLORS.robotEdge : COLORS.nose; ctx.lineWidth = 4 * this.ratio;
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(cx + Math.cos(h) * r * 1.5, cy + Math.sin(h) * r * 1.5); ctx.stroke();
      ctx.globalAlpha = 1;
    }

    // a capsule {a, b, r} (m) filled, with an edge: a segment with round ends
    drawCapsule(c, fill, edge, widen = 0) {
      const ctx = this.ctx, [ax, ay] = this.px(c.a[0], c.a[1]), [bx, by] = this.px(c.b[0], c.b[1]);
      const w = nonNegative(2 * c.r * this.scale), e = 2 * this.ratio;
      ctx.lineCap = "round";
      ctx.strokeStyle = edge; ctx.lineWidth = w + 2 * e + widen;
      ctx.beginPath(); ctx.moveTo(ax, ay); ctx.lineTo(bx + 0.01, by); ctx.stroke();
      ctx.strokeStyle = fill; ctx.lineWidth = Math.max(1, w + widen);
      ctx.beginPath(); ctx.moveTo(ax, ay); ctx.lineTo(bx + 0.01, by); ctx.stroke();
      ctx.lineCap = "butt";
    }

    // the child's shoulders and head at the table's near edge (only what lies on the table shows)
    drawBody() {
      const ctx = this.ctx, a = this.level.arena, [x0, y0] = this.px(a.xmin, a.ymax);
      ctx.save();
      ctx.beginPath(); ctx.rect(x0, y0, (a.xmax - a.xmin) * this.scale, (a.ymax - a.ymin) * this.scale); ctx.clip();
      for (const part of BODY) {
        if (part.part === "head") this.drawCapsule(part, COLORS.hair, COLORS.hairEdge);
        else this.drawCapsule(part, COLORS.shirt, COLORS.shirtEdge);
      }
      ctx.restore();
    }

    // the arm from above: the upper arm (in the shirt's sleeve) and the forearm as thick rounded
    // segments to scale, the palm a circle; a bump pulses the palm (reduced motion) or jiggles it
    drawArm(pose, now = performance.now()) {
      let wobble = 0, pulse = 0;
      if (this.effects) {
        for (const shake of this.shakes) {
          const age = now - shake.at;
          if (shake.kind === "wobble" && age < WOBBLE_MS) wobble += 0.1 * (1 - age / WOBBLE_MS) * Math.sin(age / 45);
          if (shake.kind === "pulse" && age < PULSE_MS) pulse = Math.max(pulse, 1 - age / PULSE_MS);
        }
      }
      let hand = pose.hand;
      if (wobble) {  // a little sideways, across the forearm
        const dx = hand[0] - pose.elbow[0], dy = hand[1] - pose.elbow[1], n = Math.hypot(dx, dy) || 1;
        hand = [hand[0] - (dy / n) * wobble * 0.1, hand[1] + (dx / n) * wobble * 0.1];
      }
      const [upper, forearm] = armShapes({ ...pose, hand }, this.arm);
      this.drawCapsule(forearm, COLORS.skin, COLORS.skinEdge);
      this.drawCapsule(upper, COLORS.shirt, COLORS.shirtEdge);
      this.drawPalm(hand[0], hand[1], false, pulse);
    }

    drawPalm(x, y, ghost = false, pulse = 0) {
      const ctx = this.ctx, [cx, cy] = this.px(x, y), r = nonNegative(this.arm.palm_radius_m * this.scale);
      ctx.globalAlpha = ghost ? 0.45 : 1;
      ctx.fillStyle = pulse > 0 ? COLORS.pulse : COLORS.skin; ctx.strokeStyle = COLORS.skinEdge; ctx.lineWidth = 2 * this.ratio;
      ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      if (pulse > 0) {
        ctx.strokeStyle = COLORS.bump; ctx.lineWidth = 3 * this.ratio;
        ctx.beginPath(); ctx.arc(cx, cy, nonNegative(r + 5 * this.ratio), 0, 2 * Math.PI); ctx.stroke();
      }
      ctx.globalAlpha = 1;
    }

    // the way the steering field moves the palm: a short line out from the palm's edge (at least
    // 14 px long, so a phone shows it)
    drawSteer([x, y], directionDeg) {
      const ctx = this.ctx, [cx, cy] = this.px(x, y), a = -directionDeg * Math.PI / 180;
      const r0 = nonNegative(this.arm.palm_radius_m * this.scale), r1 = r0 + Math.max(0.05 * this.scale, 14 * this.ratio);
      ctx.lineCap = "round";
      ctx.strokeStyle = COLORS.nose; ctx.lineWidth = 4 * this.ratio;
      ctx.beginPath(); ctx.moveTo(cx + Math.cos(a) * r0, cy + Math.sin(a) * r0); ctx.lineTo(cx + Math.cos(a) * r1, cy + Math.sin(a) * r1); ctx.stroke();
      ctx.lineCap = "butt";
    }

    // where the arm is reaching to: a faint dashed ring
    drawGoal([x, y]) {
      const ctx = this.ctx, [cx, cy] = this.px(x, y), r = nonNegative(Math.max(0.035 * this.scale, 10 * this.ratio));
      ctx.save();
      ctx.setLineDash([4 * this.ratio, 4 * this.ratio]);
      ctx.strokeStyle = COLORS.goal; ctx.lineWidth = 2 * this.ratio;
      ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI); ctx.stroke();
      ctx.restore();
    }

    // the reach field by azimuth, faintly fanned round the shoulder (nothing with the fan off)
    drawArmField(u) {
      const style = FANS[this.fan] === undefined ? FANS.soft : FANS[this.fan];
      if (!style || !u.length) return;
      const ctx = this.ctx, [sx, sy] = this.arm.shoulder, [cx, cy] = this.px(sx, sy);
      const az = this.arm.azimuths_deg && this.arm.azimuths_deg.length === u.length ? this.arm.azimuths_deg : u.map((_, j) => 10 + 2 * j);
      const step = az.length > 1 ? az[1] - az[0] : 2, half = step * Math.PI / 360;
      for (let j = 0; j < u.length; j++) {
        const act = 1 / (1 + Math.exp(-u[j]));
        if (act < 0.02) continue;
        const r = nonNegative((0.08 + 0.14 * act) * this.scale);
        const mid = -az[j] * Math.PI / 180;
        ctx.fillStyle = `rgba(${COLORS.fan}, ${Math.min(0.5, 0.5 * (style.base + style.gain * act))})`;
        ctx.beginPath(); ctx.moveTo(cx, cy); ctx.arc(cx, cy, r, mid - half, mid + half); ctx.closePath(); ctx.fill();
      }
    }

    // a bump: a small × where the robot's centre was, kept for the attempt
    drawMark(mark) {
      const ctx = this.ctx, [cx, cy] = this.px(mark.x, mark.y), d = 6 * this.ratio;
      ctx.lineCap = "round";
      ctx.strokeStyle = "#ffffff"; ctx.lineWidth = 6 * this.ratio;
      ctx.beginPath(); ctx.moveTo(cx - d, cy - d); ctx.lineTo(cx + d, cy + d); ctx.moveTo(cx + d, cy - d); ctx.lineTo(cx - d, cy + d); ctx.stroke();
      ctx.strokeStyle = COLORS.bump; ctx.lineWidth = 3 * this.ratio;
      ctx.beginPath(); ctx.moveTo(cx - d, cy - d); ctx.lineTo(cx + d, cy + d); ctx.moveTo(cx + d, cy - d); ctx.lineTo(cx - d, cy + d); ctx.stroke();
      ctx.lineCap = "butt";
    }

    // a collected star: a still golden glow (reduced motion: only this) ...
    drawGlow(c) {
      const ctx = this.ctx, [cx, cy] = this.px(c.x, c.y);
      const r = nonNegative(Math.max(0.06 * this.scale, 24 * this.ratio));
      ctx.fillStyle = COLORS.glow; ctx.strokeStyle = COLORS.glowEdge; ctx.lineWidth = 3 * this.ratio;
      ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    }

    // ... and, with motion, rings and sparks spreading out from it for a moment
    drawBurst(c, now) {
      if (c.kind !== "burst") return;
      const age = now - c.at;
      if (age >= BURST_MS) return;
      const ctx = this.ctx, [cx, cy] = this.px(c.x, c.y), k = age / BURST_MS;
      const base = Math.max(0.06 * this.scale, 24 * this.ratio);
      ctx.globalAlpha = 1 - k;
      ctx.strokeStyle = COLORS.glowEdge; ctx.lineWidth = 3 * this.ratio;
      for (const lag of [0, 0.25]) {
        const kk = Math.max(0, k - lag);
        ctx.beginPath(); ctx.arc(cx, cy, nonNegative(base * (1 + 1.6 * kk)), 0, 2 * Math.PI); ctx.stroke();
      }
      ctx.fillStyle = COLORS.star;
      for (let i = 0; i < 8; i++) {
        const t = i * Math.PI / 4 + k, d = base * (1 + 2 * k);
        ctx.beginPath(); ctx.arc(cx + Math.cos(t) * d, cy + Math.sin(t) * d, nonNegative(4 * this.ratio * (1 - k)), 0, 2 * Math.PI); ctx.fill();
      }
      ctx.globalAlpha = 1;
    }

    drawItem(item, highlight, alpha = 1) {
      const ctx = this.ctx, [cx, cy] = this.px(item.x, item.y), s = this.scale;
      ctx.globalAlpha = alpha;
      ctx.lineWidth = (highlight ? 5 : 2) * this.ratio;
      if (item.kind === "target") {
        const r = nonNegative(Math.max((item.radius || 0.03) * s * 1.4, 14 * this.ratio));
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
      } else if (this.isArm) {
        // a cup from above: a handle, the rim, the inside lighter
        const r = nonNegative((item.radius || 0.04) * s);
        ctx.fillStyle = COLORS.circle; ctx.strokeStyle = highlight ? COLORS.nose : COLORS.wall;
        ctx.beginPath(); ctx.arc(cx + r * 1.05, cy, r * 0.38, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
        ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
        ctx.fillStyle = COLORS.cupInside;
        ctx.beginPath(); ctx.arc(cx, cy, r * 0.72, 0, 2 * Math.PI); ctx.fill();
      } else {
        ctx.fillStyle = COLORS.circle; ctx.strokeStyle = highlight ? COLORS.nose : COLORS.wall;
        ctx.beginPath(); ctx.arc(cx, cy, nonNegative((item.radius || 0.04) * s), 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      }
      ctx.globalAlpha = 1;
    }
  }

  // A socket that delivers hello / frame / settings / next / closed / reply messages to
  // callbacks and reconnects calmly (not after "closed" or "next": that session is over).
  // `down(event)` is told each time the connection is lost and will be tried again (the server
  // went away, or the network); the next `hello` says it is back.
  function stream(url, handlers) {
    let socket = null, stopped = false, ref = 0;
    const pending = new Map();
    function open() {
      socket = new WebSocket(url);
      socket.onmessage = (message) => {
        const data = JSON.parse(message.data);
        if (data.type === "frame") handlers.frame && handlers.frame(data);
        else if (data.type === "hello") handlers.hello && handlers.hello(data);
        else if (data.type === "settings") handlers.settings && handlers.settings(data);
        else if (data.type === "next") { stopped = true; handlers.next && handlers.next(data); }
        else if (data.type === "closed") { stopped = true; handlers.closed && handlers.closed(data); }
        else {
          const done = pending.get(data.ref); pending.delete(data.ref);
          if (done) done(data);
          handlers.reply && handlers.reply(data);
        }
      };
      socket.onclose = (event) => {
        for (const done of pending.values()) done({ type: "error", error: "not connected" });
        pending.clear();
        if (event.code >= 4000) { stopped = true; handlers.refused && handlers.refused(event); return; }
        if (stopped) return;
        handlers.down && handlers.down(event);
        setTimeout(open, 1500);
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
      get open() { return !!socket && socket.readyState === WebSocket.OPEN; },
    };
  }

  return { View, stream, reducedMotion, ROBOT_RADIUS_M, ARM, BODY, armShapes, segmentDistance };
})();
