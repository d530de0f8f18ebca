// The child's page: put a star and blocks into the arena (drag them, tap them, or use the keyboard),
// press ▶, watch the robot, see the stars. One flow that needs no reading: icons, optional spoken
// labels, calm sounds, a draining bar for the time left, a results card beside the path.
"use strict";

(async () => {
  const DEFAULTS = { speech: false, sound: true, volume: 0.5, fan: "soft", idle_s: 120 };
  const BOX_M = 0.08, STAR_M = 0.03, CLEARANCE_M = 0.012, GRID_M = 0.05;
  const code = decodeURIComponent(location.pathname.split("/").filter(Boolean).pop() || "");
  const $ = (id) => document.getElementById(id);
  const main = $("play"), canvas = $("arena"), card = $("done"), nextCard = $("next-card");
  const CONTROLS = ["star", "block", "bin", "undo", "go", "stop", "again"];
  const state = {
    info: null, frame: null, view: null, link: null, generation: 0, seenFrame: false,
    settings: { ...DEFAULTS }, attemptS: 60, plan: null,
    stickers: { before: 0, earned: new Set() }, undo: [], pendingPlaced: [],
    closed: null, closing: null, offline: false, storeWait: false, shownFor: null, transition: null, opener: null, queue: Promise.resolve(),
    sounds: Sounds.played, spoken: Sounds.spoken,
  };
  Object.defineProperty(state, "bumpMarks", { get: () => (state.view ? state.view.bumpMarks : []) });
  Object.defineProperty(state, "celebrations", { get: () => (state.view ? state.view.celebrations : []) });
  Object.defineProperty(state, "stickerCount", { get: () => stickerCount() });
  window.bindbot = state; // for the browser tests and curious therapists

  const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
  function say(text, speak = true) {
    $("say").textContent = text;
    if (speak) Sounds.say(text);
  }
  const ended = (frame) => !!frame && (frame.state === "reached" || frame.state === "timeout");

  // ------------------------------------------------------------------ loading, plans, the end
  // the level's description for this code. `tries`: how many "no such game" answers to wait
  // through (a plan's next session is being started); a failed request (the network, the
  // server restarting) does not count: it is tried again for up to `patienceMs`
  async function fetchInfo(tries = 1, patienceMs = 0) {
    const until = performance.now() + patienceMs;
    for (let missing = 0; missing < tries;) {
      const answer = await fetch(`/api/play/${encodeURIComponent(code)}`, { cache: "no-store" })
        .then(async (r) => (r.ok ? r.json() : r.status === 404 ? "missing" : null)).catch(() => null);
      if (answer && answer !== "missing") return answer;
      if (answer === "missing") missing += 1;
      else if (performance.now() > until) return null;
      if (missing < tries) await sleep(400);
    }
    return null;
  }

  function notOpen() {
    state.offline = false;
    main.classList.remove("offline");
    $("title").textContent = "This game is not open right now";
    state.closed = state.closed || "not-open";
    main.classList.add("not-open");
    showNote("Ask your grown-up for a new code.");
    say("This game is not open right now. Ask your grown-up for a new code.", false);
    setEnabled(false);
  }

  function showNote(text) {
    $("closed-text").textContent = text;
    $("closed-note").hidden = false;
  }

  // at a table (the arm) the words are the arm's: the page says "the arm", a circle is a cup
  const atTable = () => Boolean(state.info && state.info.level && state.info.level.body === "arm");
  const pieceName = (item) => (item.kind === "target" ? "Star" : item.kind === "circle" && atTable() ? "Cup" : "Block");
  const PLAY_AREA = "Drag a star or a block here. With the keyboard: N chooses a piece, the arrows move it, Delete takes it away.";

  function begin(info) {
    state.info = info;
    $("title").textContent = info.level.title || (atTable() ? "Help the arm grasp the toy" : "Help the robot find the star");
    canvas.setAttribute("aria-label", `${atTable() ? "The table, the arm on it." : "The play area."} ${PLAY_AREA}`);
    state.attemptS = Number(info.attempt_s || info.level.time_limit_s || 60);
    state.plan = info.plan || null;
    state.stickers.before = Math.max(Number(info.stickers || 0), state.stickers.before);
    state.frame = null; state.seenFrame = false; state.shownFor = null; state.undo = []; state.pendingPlaced = [];
    if (!state.view) {
      state.view = new Arena.View(canvas, info.level, info.field_angles_deg, { effects: true, observe: true, showStart: true, arm: info.arm, armField: false });
    } else {
      state.view.setLevel(info.level, info.field_angles_deg, info.arm);
    }
    applySettings(info.settings);
    renderStickers();
    updateUndo();
    connect();
  }

  function connect() {
    const generation = ++state.generation;
    const mine = (handler) => (...args) => { if (generation === state.generation) handler(...args); };
    if (state.link) state.link.close();
    const proto = location.protocol === "https:" ? "wss" : "ws";
    state.link = Arena.stream(`${proto}://${location.host}/ws/play/${encodeURIComponent(code)}`, {
      hello: mine((hello) => {
        // the plan moved on while the page was away (its "next" message went nowhere): this
        // code now plays the next level; take it up as the "next" message would have
        const step = (plan) => (plan ? plan.step : null);
        if ("plan" in hello && state.plan && step(hello.plan) !== step(state.plan) && !state.transition) {
          cameBack();
          onNext({ step: step(hello.plan), of: hello.plan ? hello.plan.of : 0 });
          return;
        }
        cameBack();
        if (hello.settings) applySettings(hello.settings);
        if (hello.attempt_s) state.attemptS = Number(hello.attempt_s);
        if ("plan" in hello) state.plan = hello.plan;
      }),
      frame: mine(onFrame),
      settings: mine((message) => applySettings(message.settings)),
      next: mine(onNext),
      closed: mine(onClosed),
      refused: mine(() => { if (!state.transition && !state.closed) notOpen(); }),
      down: mine(goneAway),
    });
  }

  // A drag in progress is let go: the piece stays where the frames last put it
  function dropDrag() {
    drag = null;
    if (state.view) state.view.dragging = null;
    $("bin").classList.remove("over");
  }

  // The connection is lost (the server went away, or the network): say so calmly, and nothing
  // can be pressed until it is back (the socket keeps trying); the next hello brings it back.
  const OFFLINE_TEXT = "Waiting for the game to come back…";
  function goneAway() {
    if (state.closed || state.transition || state.offline) return;
    state.offline = true;
    main.classList.add("offline");
    dropDrag();
    if (card.open) card.close();
    showNote(OFFLINE_TEXT);
    say(OFFLINE_TEXT, false);
    setEnabled(false);
  }
  function cameBack() {
    if (!state.offline) return;
    state.offline = false;
    state.storeWait = false;  // the frames say again whether the records can be written
    main.classList.remove("offline");
    if (state.closed) return;
    $("closed-note").hidden = true;
    setEnabled(true);
    if (state.frame) update(state.frame);
    say("The game is back.", false);
  }

  // The records cannot be written (another program holds them, the disk is full): the robot
  // waits, and so does the page, calmly, with nothing to press, until the frames say it is over
  const storeText = () => `Just a moment… the ${atTable() ? "arm" : "robot"} is waiting.`;
  function storeWaits() {
    if (state.storeWait || state.closed || state.offline || state.transition) return;
    state.storeWait = true;
    dropDrag();  // the piece under the finger goes back: nothing can be placed until the wait is over
    showNote(storeText());
    say(storeText(), false);
    setEnabled(false);
  }
  function storeBack() {
    if (!state.storeWait) return;
    state.storeWait = false;
    if (state.closed || state.offline) return;
    $("closed-note").hidden = true;
    setEnabled(true);
    say("Off we go again.", false);
  }

  function applySettings(settings) {
    state.settings = { ...DEFAULTS, ...state.settings, ...(settings || {}) };
    Sounds.configure(state.settings);
    if (state.view) state.view.fan = state.settings.fan;
    document.body.dataset.fan = state.settings.fan;
  }

  async function onNext(message) {
    if (state.transition) return;
    clearTimeout(state.nextTimer);
    state.transition = { step: message.step, of: message.of };
    Sounds.play("next");
    if (card.open) card.close();
    const dots = $("plan-dots");
    dots.innerHTML = "";
    for (let k = 1; k <= (message.of || 0); k++) {
      const li = document.createElement("li");
      li.className = k < message.step ? "done" : k === message.step ? "now" : "";
      dots.appendChild(li);
    }
    dots.setAttribute("aria-label", `Game ${message.step} of ${message.of}`);
    $("next-title").textContent = "Next game";
    $("next-go").disabled = true;
    if (!nextCard.open) nextCard.showModal();
    const info = await fetchInfo(25, 120_000);
    if (!info) { nextCard.close(); state.transition = null; notOpen(); return; }
    state.stickers.before = stickerCount();
    state.stickers.earned = new Set();
    begin(info);
    $("next-title").textContent = info.level.title || "Next game";
    $("next-go").disabled = false;
    $("next-go").focus();
    say(info.level.title || "Next game");
    state.transitionTimer = setTimeout(() => { if (nextCard.open) nextCard.close(); }, 4000);
  }

  function onClosed(message) {
    clearTimeout(state.closing);
    state.closing = null;
    if (state.transition) return;
    if (message.why === "next") {
      // the plan moves on: the "next" message says where; if it got lost, look anyway
      state.nextTimer = setTimeout(() => onNext({ step: (state.plan ? state.plan.step : 0) + 1, of: state.plan ? state.plan.of : 0 }), 2500);
      return;
    }
    state.closed = message.why || "ended";
    state.offline = false;
    main.classList.remove("offline");
    if (card.open) card.close();
    const text = {
      abandoned: "Time for a rest. See you soon!",
      server: "The game has stopped for now. Ask your grown-up for a new code.",  // a code dies with its server
    }[state.closed] || "All done. Thank you for playing!";
    showNote(text);
    say(text);
    setEnabled(false);
  }

  // ------------------------------------------------------------------ frames
  function onFrame(frame) {
    const fresh = state.view.push(frame);
    state.frame = frame;
    state.pendingPlaced = state.pendingPlaced.filter((p) => !frame.items.some((i) => i.id === p.id) && performance.now() - p.at < 3000);
    if (state.seenFrame) {
      for (const e of fresh) {
        if (e.type === "bump") Sounds.play("bump");
        else if (e.type === "reached") Sounds.play("reach");
      }
    }
    state.seenFrame = true;
    if (frame.state === "reached" && !state.stickers.earned.has(frame.attempt)) {
      state.stickers.earned.add(frame.attempt);
      renderStickers(true);
    }
    if (frame.closed && !state.closed && !state.closing) {
      // the session is over; its "closed" message, right behind, says why (a rest, the server
      // stopping, the plan's next level): wait for it, with the controls off, before "All done"
      state.closing = setTimeout(() => { if (!state.closed) onClosed({ why: "ended" }); }, 1500);
      setEnabled(false);
    }
    if (frame.store_ok === false) storeWaits();
    else storeBack();
    if (!frame.closed) update(frame);
  }

  function setEnabled(on) {
    // a control about to go off keeps no focus it would drop to the page: the note takes it
    if (!on && CONTROLS.some((id) => document.activeElement === $(id)) && !$("closed-note").hidden) $("closed-note").focus();
    for (const id of CONTROLS) $(id).disabled = !on;
    for (const id of ["play-again", "next", "close-card"]) $(id).disabled = !on && id !== "close-card";
    canvas.setAttribute("aria-disabled", on ? "false" : "true");
    canvas.tabIndex = on ? 0 : -1;  // off: not a Tab stop either
  }

  function update(frame) {
    if (state.closed || state.offline || state.storeWait) return;
    const running = frame.state === "running";
    $("go").disabled = running;
    $("stop").disabled = !running;
    for (const id of ["star", "block", "bin", "again"]) $(id).disabled = false;
    updateUndo();
    countdown(frame);
    if (ended(frame) && state.shownFor !== frame.attempt) {
      state.shownFor = frame.attempt;
      openCard(frame);
    }
    if (!ended(frame) && card.open) card.close();
  }

  function countdown(frame) {
    const total = state.attemptS > 0 ? state.attemptS : 60;
    const left = Math.max(0, total - (frame.run_t || 0));
    const fraction = Math.min(1, left / total);
    $("countdown-fill").style.transform = `scaleX(${fraction.toFixed(4)})`;
    const bar = $("countdown");
    bar.setAttribute("aria-valuenow", String(Math.round(fraction * 100)));
    bar.setAttribute("aria-valuetext", fraction > 0.5 ? "plenty of time" : fraction > 0.2 ? "some time left" : fraction > 0 ? "a little time left" : "time is up");
    bar.classList.toggle("low", fraction <= 0.2);
  }

  // ------------------------------------------------------------------ stickers
  const STAR_SVG = '<svg viewBox="0 0 24 24" aria-hidden="true" focusable="false"><path d="M12 2l2.9 6.3 6.9.7-5.2 4.6 1.5 6.8L12 17l-6.1 3.4 1.5-6.8L2.2 9l6.9-.7z" fill="FILL" stroke="EDGE" stroke-width="1.2" stroke-linejoin="round"/></svg>';
  const starSvg = (on) => STAR_SVG.replace("FILL", on ? "#f2b705" : "#d9d9d9").replace("EDGE", on ? "#7a5a00" : "#8c8c8c");
  function stickerCount() { return state.stickers.before + state.stickers.earned.size; }
  function renderStickers(fresh = false) {
    const list = $("stickers"), n = stickerCount();
    const room = Math.max(1, Math.floor((list.parentElement.clientWidth * 0.45) / 28));
    const shown = Math.min(n, room);
    list.innerHTML = "";
    for (let i = 0; i < shown; i++) {
      const li = document.createElement("li");
      if (fresh && i === shown - 1) li.className = "new";
      li.innerHTML = starSvg(true);
      list.appendChild(li);
    }
    if (n > shown) {
      const li = document.createElement("li"); li.className = "more"; li.textContent = "+"; li.setAttribute("aria-hidden", "true");
      list.appendChild(li);
    }
    list.setAttribute("aria-label", n ? `Your stickers: ${n}` : "Your stickers: none yet");
  }

  // ------------------------------------------------------------------ the results card
  function openCard(frame) {
    const score = frame.score || { stars: 0, of: 3, message: "" };
    const n = score.stars || 0, of = score.of || 3;
    let html = "";
    for (let i = 0; i < of; i++) html += starSvg(i < n);
    $("stars").innerHTML = html;
    $("stars").setAttribute("aria-label", `${n} of ${of} stars`);
    const message = score.message || (frame.state === "reached" ? "Found it!" : "Time is up.");
    $("done-message").textContent = message;
    $("done-tip").textContent = score.tip || "";  // the server's hint for the star still missing, if any
    $("done-tip").hidden = !score.tip;
    $("next").hidden = !(state.plan && state.plan.step < state.plan.of);
    const active = document.activeElement;
    state.opener = active && active !== document.body && main.contains(active) ? active : null;
    placeCard();
    if (!card.open) card.showModal();
    ($("next").hidden ? $("play-again") : $("next")).focus();
    say(score.tip ? `${message} ${score.tip}` : message);
  }

  // The card sits where the tray is (beside the arena in landscape, below it in portrait); the
  // arena gives it room and redraws smaller, so the whole path stays in view.
  function placeCard() {
    main.classList.add("carded");
    if (matchMedia("(orientation: portrait)").matches) {
      const a = state.info.level.arena, style = getComputedStyle(main);
      const gap = parseFloat(style.rowGap) || 10, pad = parseFloat(style.paddingTop) || 10;
      const width = main.clientWidth - 2 * pad;
      const head = document.querySelector(".play .head").getBoundingClientRect().height;
      const fit = (width - 24) * (a.ymax - a.ymin) / (a.xmax - a.xmin) + 24;
      const most = innerHeight - 2 * pad - head - 2 * gap - 240;
      main.style.setProperty("--arena-h", `${Math.max(160, Math.min(fit, most))}px`);
    }
    const slot = $("side").getBoundingClientRect();
    card.style.left = `${slot.left}px`;
    card.style.top = `${slot.top}px`;
    card.style.width = `${slot.width}px`;
    card.style.maxHeight = `${slot.height}px`;
  }
  window.addEventListener("resize", () => { if (card.open) placeCard(); });

  card.addEventListener("close", () => {
    main.classList.remove("carded");
    const back = [state.opener, $("go"), $("again")].find((el) => el && !el.disabled && el.isConnected && el.getClientRects().length);
    if (back) back.focus();
  });
  nextCard.addEventListener("close", () => {
    clearTimeout(state.transitionTimer);
    state.transition = null;
    if (!$("go").disabled) $("go").focus();
  });
  nextCard.addEventListener("cancel", (event) => { if ($("next-go").disabled) event.preventDefault(); });
  // focus stays in an open dialog: Tab and Shift+Tab go round its buttons
  for (const dialog of [card, nextCard]) {
    dialog.addEventListener("keydown", (event) => {
      if (event.key !== "Tab") return;
      const stops = [...dialog.querySelectorAll("button")].filter((b) => !b.disabled && !b.hidden && b.getClientRects().length);
      if (!stops.length) { event.preventDefault(); return; }
      const at = stops.indexOf(document.activeElement);
      const to = event.shiftKey ? (at <= 0 ? stops.length - 1 : at - 1) : (at === -1 || at === stops.length - 1 ? 0 : at + 1);
      stops[to].focus();
      event.preventDefault();
    });
  }

  $("play-again").addEventListener("click", async () => { card.close(); await send({ reset: true }); });
  $("close-card").addEventListener("click", () => card.close());
  $("next").addEventListener("click", async () => {
    const answer = await send({ next: true });
    if (answer.type === "ack") $("next").disabled = true;
  });
  $("next-go").addEventListener("click", () => nextCard.close());

  // ------------------------------------------------------------------ commands and undo
  // a command the records could not take just then (busy, or locked a moment: not applied) is
  // tried again a few times before the child hears anything; a loaded machine's commit can miss
  // its second, another program can hold the file for a moment
  async function trySend(command) {
    let answer = await state.link.send(command);
    for (let tries = 0; answer.type === "error" && answer.store && tries < 3; tries++) {
      await new Promise((resolve) => setTimeout(resolve, 400));
      answer = await state.link.send(command);
    }
    return answer;
  }

  async function send(command) {
    if (!state.link) return { type: "error" };
    const answer = await trySend(command);
    if (answer.type === "refused") { Sounds.play("refuse"); say("That does not work. Try another way."); }
    else if (answer.type === "error") say(failed(answer), false);
    return answer;
  }
  // what a command that could not be done says (not the layout's "no": that is `refused`)
  const failed = (answer) => (answer.error === "not connected" || state.offline ? OFFLINE_TEXT : answer.store ? storeText() : "Let's try that another way.");

  function itemsNow() {
    const frameItems = state.frame ? state.frame.items : state.info.level.items.map((item, i) => ({ id: i + 1, ...item }));
    return [...frameItems, ...state.pendingPlaced.map((p) => p.item).filter((p) => !frameItems.some((i) => i.id === p.id))];
  }

  function pieceItem(kind) {
    return kind === "target" ? { kind: "target", x: 0, y: 0, radius: STAR_M } : { kind: "box", x: 0, y: 0, width: BOX_M, height: BOX_M };
  }

  // Is (x, y) a free spot for a piece like `item`: inside the arena, off the robot's start and
  // the robot, and clear of every other item (as drawn: the star is drawn bigger on small screens)?
  // At a table (the arm): off the whole arm at its start and where it is now, and off the body.
  function free(item, x, y, ignoreId = null) {
    const view = state.view, level = state.info.level, a = level.arena;
    const mine = view.reach(item), gap = Math.max(0.015, 6 * view.metresPerPixel());
    const wall = mine + 0.01 + 3 * view.metresPerPixel();
    if (x < a.xmin + wall || x > a.xmax - wall || y < a.ymin + wall || y > a.ymax - wall) return false;
    if (atTable()) {
      const shapes = state.frame && state.frame.arm ? [...view.startShapes(), ...Arena.armShapes(view.armOf(state.frame), view.arm)] : view.startShapes();
      for (const c of shapes) if (Arena.segmentDistance(x, y, c) < c.r + CLEARANCE_M + mine + gap) return false;
      if (item.kind === "target" && !graspPose(x, y)) return false;  // the joints stop the palm short of it
      if (!graspRoom(item, x, y, ignoreId)) return false;
    } else {
      const robots = [level.start];
      if (state.frame && state.frame.robot) robots.push(state.frame.robot);
      for (const r of robots) if (Math.hypot(x - r.x, y - r.y) < Arena.ROBOT_RADIUS_M + CLEARANCE_M + mine + gap) return false;
    }
    for (const other of itemsNow()) {
      if (other.id === ignoreId) continue;
      // apart as drawn, and far enough for each piece's own hit area of 48 px and more
      if (Math.hypot(x - other.x, y - other.y) < Math.max(mine + view.reach(other) + gap, 50 * view.metresPerPixel())) return false;
    }
    return true;
  }

  // The level's rules at a table, as the server keeps them (game/levels.py), from the hello's arm:
  // the arm holding a toy at (x, y), or null where the joints' ranges (or the reach field's
  // azimuths) stop the palm short of it
  function graspPose(x, y) {
    const arm = state.view.arm, l1 = arm.upper_m, l2 = arm.forearm_m, [sx, sy] = arm.shoulder;
    const dx = x - sx, dy = y - sy, r = Math.hypot(dx, dy), rad = Math.PI / 180;
    const c2 = (r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2);
    if (!(c2 >= -1 && c2 <= 1)) return null;
    const q2 = Math.acos(c2), q1 = Math.atan2(dy, dx) - Math.atan2(l2 * Math.sin(q2), l1 + l2 * Math.cos(q2));
    const [s0, s1] = arm.shoulder_deg, [e0, e1] = arm.elbow_deg, slack = 1e-9;
    if (q1 < s0 * rad - slack || q1 > s1 * rad + slack || q2 < e0 * rad - slack || q2 > e1 * rad + slack) return null;
    const azimuth = Math.atan2(dy, dx) / rad, azimuths = arm.azimuths_deg;
    if (azimuths && (azimuth < azimuths[0] || azimuth > azimuths[azimuths.length - 1])) return null;
    return { shoulder: arm.shoulder, elbow: [sx + l1 * Math.cos(q1), sy + l1 * Math.sin(q1)], hand: [x, y] };
  }
  // a piece's own size (not as drawn): a toy's or circle's radius, a box's half diagonal
  const extent = (item) => (item.kind === "box" ? Math.hypot(item.width, item.height) / 2 : item.radius);
  // room to grasp: the arm holding each toy keeps the grasp clearance off each block and cup
  function graspRoom(item, x, y, ignoreId) {
    const clear = state.view.arm.grasp_clearance_m, toy = item.kind === "target";
    // (a collected toy too: it comes back on a reset, and the server keeps it in the layout)
    const others = itemsNow().filter((o) => o.id !== ignoreId && (o.kind === "target") !== toy);
    for (const other of others) {
      const pose = toy ? graspPose(x, y) : graspPose(other.x, other.y);
      if (!pose) continue;
      const [ox, oy, size] = toy ? [other.x, other.y, extent(other)] : [x, y, extent(item)];
      for (const c of Arena.armShapes(pose, state.view.arm)) if (Arena.segmentDistance(ox, oy, c) < c.r + size + clear) return false;
    }
    return true;
  }

  // free spots on a grid over the arena, nearest `near` first (default: the arena's middle)
  function freeSpots(item, near = null, ignoreId = null) {
    const a = state.info.level.arena;
    const [nx, ny] = near || [(a.xmin + a.xmax) / 2, (a.ymin + a.ymax) / 2];
    const spots = [];
    for (let x = a.xmin + GRID_M / 2; x < a.xmax; x += GRID_M) {
      for (let y = a.ymin + GRID_M / 2; y < a.ymax; y += GRID_M) {
        const px = +x.toFixed(3), py = +y.toFixed(3);
        if (free(item, px, py, ignoreId)) spots.push([px, py]);
      }
    }
    spots.sort((p, q) => Math.hypot(p[0] - nx, p[1] - ny) - Math.hypot(q[0] - nx, q[1] - ny));
    return spots;
  }

  function placeCommand(kind, x, y) {
    return kind === "target" ? { place: { kind: "target", x, y } } : { place: { kind: "box", x, y, width: BOX_M, height: BOX_M } };
  }

  function placed(answer) {
    const event = (answer.events || []).find((e) => e.type === "item_changed" && e.change === "placed");
    return event ? event.item : null;
  }

  async function placeAt(kind, spots, { focusArena = false } = {}) {
    const star = kind === "target", most = state.info.max_items;
    if (most && itemsNow().filter((i) => (i.kind === "target") === star).length >= (star ? most.targets : most.obstacles)) {
      Sounds.play("refuse");  // the level's own limit: no spot is tried, none refused
      say(star ? "There are enough stars already." : "There are enough blocks already.");
      return false;
    }
    for (const [x, y] of spots.slice(0, 12)) {
      const answer = await trySend(placeCommand(kind, x, y));
      if (answer.type === "error") { say(failed(answer), false); return false; }  // not connected, or the records cannot be written
      if (answer.type === "ack") {
        const item = placed(answer);
        if (item) {
          state.pendingPlaced.push({ id: item.id, item, at: performance.now() });
          state.undo.push({ op: "place", id: item.id });
          state.view.selected = item.id;
        }
        updateUndo();
        Sounds.play("place");
        say(kind === "target" ? "A star" : "A block");
        if (focusArena) canvas.focus();
        return true;
      }
    }
    Sounds.play("refuse");
    say("There is no room for another one.");
    return false;
  }

  function placeSomewhere(kind, options) {
    state.queue = state.queue.then(() => placeAt(kind, freeSpots(pieceItem(kind)), options)).catch(() => {});
    return state.queue;
  }

  async function moveItem(item, x, y) {
    const answer = await send({ move: { id: item.id, x: +x.toFixed(3), y: +y.toFixed(3) } });
    if (answer.type === "ack") {
      const from = { x: item.x, y: item.y };
      if (item.kind === "box" && item.angle_deg) from.angle_deg = item.angle_deg;
      state.undo.push({ op: "move", id: item.id, from });
      Sounds.play("place");
      updateUndo();
    }
    return answer;
  }

  async function removeItem(item) {
    const answer = await send({ remove: { id: item.id } });
    if (answer.type === "ack") {
      const { id, collected, ...shape } = item;
      state.undo.push({ op: "remove", id, item: shape });
      if (state.view.selected === id) state.view.selected = null;
      Sounds.play("place");
      say("Gone");
      updateUndo();
    }
    return answer;
  }

  function updateUndo() { $("undo").disabled = !!state.closed || !state.undo.length; }

  async function undo() {
    const last = state.undo.pop();
    updateUndo();
    if (!last) return;
    let answer;
    if (last.op === "place") answer = await send({ remove: { id: last.id } });
    else if (last.op === "move") answer = await send({ move: { id: last.id, ...last.from } });
    else {
      answer = await send({ place: last.item });
      const item = answer.type === "ack" ? placed(answer) : null;
      if (item) {  // the piece is back with a new id: earlier steps that named it follow it
        for (const step of state.undo) if (step.id === last.id) step.id = item.id;
        state.pendingPlaced.push({ id: item.id, item, at: performance.now() });
      }
    }
    if (answer.type === "ack") { Sounds.play("place"); say("Undone"); }
    updateUndo();
  }

  // ------------------------------------------------------------------ pieces: drag, tap, keys
  let drag = null; // {kind, id?, base?, pointerId, startX, startY, moved, fromTray}
  const overBin = (event) => {
    const r = $("bin").getBoundingClientRect();
    return event.clientX >= r.left && event.clientX <= r.right && event.clientY >= r.top && event.clientY <= r.bottom;
  };

  function onTray(event) {
    if (event.currentTarget.disabled || state.closed || state.offline || state.storeWait) return;
    drag = { kind: event.currentTarget.dataset.kind, pointerId: event.pointerId, startX: event.clientX, startY: event.clientY, moved: false, fromTray: true };
    Sounds.say(event.currentTarget.dataset.say);
    event.preventDefault();
  }
  $("star").addEventListener("pointerdown", onTray);
  $("block").addEventListener("pointerdown", onTray);
  $("star").addEventListener("click", (e) => { if (e.detail === 0) placeSomewhere("target", { focusArena: true }); }); // keyboard
  $("block").addEventListener("click", (e) => { if (e.detail === 0) placeSomewhere("box", { focusArena: true }); });

  canvas.addEventListener("pointerdown", (event) => {
    if (state.closed || state.offline || state.storeWait || !state.view) return;
    const [x, y] = state.view.world(event.clientX, event.clientY);
    const item = state.view.itemAt(x, y);
    if (!item) return;
    drag = { kind: item.kind, id: item.id, pointerId: event.pointerId, startX: event.clientX, startY: event.clientY, moved: false, base: item };
    state.view.selected = item.id;
    event.preventDefault();
  });
  window.addEventListener("pointermove", (event) => {
    if (!drag || event.pointerId !== drag.pointerId) return;
    if (Math.hypot(event.clientX - drag.startX, event.clientY - drag.startY) > 8) drag.moved = true;
    if (!drag.moved) return;
    const [x, y] = state.view.world(event.clientX, event.clientY);
    state.view.dragging = state.view.inside(x, y) ? { ...(drag.base || pieceItem(drag.kind)), x, y } : null;
    $("bin").classList.toggle("over", overBin(event));
  });
  window.addEventListener("pointercancel", dropDrag);
  window.addEventListener("pointerup", async (event) => {
    if (!drag || event.pointerId !== drag.pointerId) return;
    const d = drag;
    dropDrag();
    const [x, y] = state.view.world(event.clientX, event.clientY);
    const inArena = state.view.inside(x, y) && !overBin(event);
    if (d.fromTray) {
      if (!d.moved) { placeSomewhere(d.kind); return; }
      if (inArena) {
        // where it was dropped, or (something is there) the nearest free spot
        const item = pieceItem(d.kind), rx = +x.toFixed(3), ry = +y.toFixed(3);
        const near = freeSpots(item, [x, y]).filter(([px, py]) => Math.hypot(px - x, py - y) < 0.2);
        state.queue = state.queue.then(() => placeAt(d.kind, free(item, rx, ry) ? [[rx, ry], ...near] : near)).catch(() => {});
      }
      return;
    }
    if (!d.moved) { Sounds.say(pieceName(d.base)); return; } // a tap chooses the piece
    if (!inArena) { await removeItem(d.base); return; }
    const spot = free(d.base, x, y, d.id) ? [x, y] : freeSpots(d.base, [x, y], d.id).find(([px, py]) => Math.hypot(px - x, py - y) < 0.2);
    if (!spot) { Sounds.play("refuse"); return; }
    await moveItem(d.base, spot[0], spot[1]);
  });

  // keyboard on the arena: N chooses the next piece, arrows move it, Delete takes it away
  canvas.addEventListener("keydown", (event) => {
    if (state.closed || state.offline || state.storeWait || !state.view) return;
    const view = state.view;
    const items = (state.frame ? state.frame.items : []).filter((i) => !i.collected);
    const choose = (item) => { view.selected = item ? item.id : null; if (item) Sounds.say(pieceName(item)); };
    if (event.key === "n" || event.key === "N") {
      const index = items.findIndex((i) => i.id === view.selected);
      choose(items.length ? items[(index + 1) % items.length] : null);
      event.preventDefault(); return;
    }
    let item = items.find((i) => i.id === view.selected);
    const step = event.shiftKey ? 0.01 : 0.05;
    const moves = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
    if (moves[event.key]) {
      event.preventDefault();
      if (!item) { choose(items[0]); return; }
      const [dx, dy] = moves[event.key];
      const x = item.x + dx, y = item.y + dy;
      if (!free(item, x, y, item.id)) { Sounds.play("refuse"); return; }
      moveItem(item, x, y);
    } else if (event.key === "Delete" || event.key === "Backspace") {
      event.preventDefault();
      if (item) removeItem(item); else Sounds.play("refuse");
    } else if (event.key === "Escape") {
      view.selected = null;
    }
  });

  $("bin").addEventListener("click", () => {
    const item = state.frame && state.frame.items.find((i) => i.id === state.view.selected && !i.collected);
    if (item) removeItem(item);
    else { Sounds.play("refuse"); say("Choose a piece first, then the bin."); }
  });
  $("undo").addEventListener("click", () => { state.queue = state.queue.then(undo).catch(() => {}); });
  $("go").addEventListener("click", async () => {
    if (ended(state.frame)) await send({ reset: true }); // ▶ after the end: again, and go
    await send({ go: true });
  });
  $("stop").addEventListener("click", () => send({ stop: true }));
  $("again").addEventListener("click", () => send({ reset: true }));

  // spoken labels: a control says its name when pressed or reached with the keyboard
  main.addEventListener("focusin", (event) => {
    const el = event.target;
    if (el.dataset && el.dataset.say && el.matches(":focus-visible")) Sounds.say(el.dataset.say);
  });
  for (const id of ["bin", "undo", "go", "stop", "again"]) $(id).addEventListener("pointerdown", () => Sounds.say($(id).dataset.say));
  for (const dialog of [card, nextCard]) dialog.addEventListener("pointerdown", (e) => { const b = e.target.closest("button"); if (b && b.dataset.say) Sounds.say(b.dataset.say); });
  const unlock = () => Sounds.unlock();
  window.addEventListener("pointerdown", unlock, true);
  window.addEventListener("keydown", unlock, true);

  // ------------------------------------------------------------------ start
  const info = await fetchInfo(2);
  if (!info) { notOpen(); return; }
  begin(info);
  (function paint() { if (state.view) state.view.draw(); requestAnimationFrame(paint); })();
})();
