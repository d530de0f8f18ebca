// The child's page: drag a star and blocks into the arena, press Go, watch the robot.
"use strict";

(async () => {
  const code = decodeURIComponent(location.pathname.split("/").filter(Boolean).pop() || "");
  const $ = (id) => document.getElementById(id);
  const say = (text) => { $("say").textContent = text; };
  const canvas = $("arena");
  const state = { frame: null, view: null, shownFor: null, link: null };
  window.bindbot = state; // for the browser tests and curious therapists

  const info = await fetch(`/api/play/${encodeURIComponent(code)}`).then((r) => (r.ok ? r.json() : null)).catch(() => null);
  if (!info) {
    $("title").textContent = "This game is not open right now. Ask your grown-up for a new code.";
    document.querySelectorAll("button").forEach((b) => { b.disabled = true; });
    return;
  }
  if (info.level.title) $("title").textContent = info.level.title;
  const view = new Arena.View(canvas, info.level, info.field_angles_deg);
  state.view = view;

  const proto = location.protocol === "https:" ? "wss" : "ws";
  const link = Arena.stream(`${proto}://${location.host}/ws/play/${encodeURIComponent(code)}`, {
    frame(frame) { view.push(frame); state.frame = frame; update(frame); },
    closed() { say("The game has finished. Thank you for playing!"); document.querySelectorAll("button").forEach((b) => { b.disabled = true; }); },
    refused() { $("title").textContent = "This game is not open right now. Ask your grown-up for a new code."; },
  });
  state.link = link;

  async function send(command) {
    const answer = await link.send(command);
    if (answer.type === "refused") say("That spot does not work. Try another place.");
    else if (answer.type === "error") say("Let's try that another way.");
    else say("");
    return answer;
  }

  function update(frame) {
    const running = frame.state === "running";
    $("go").disabled = running || frame.state === "reached" || frame.state === "timeout";
    $("stop").disabled = !running;
    const finished = frame.state === "reached" || frame.state === "timeout";
    if (finished && state.shownFor !== frame.attempt) {
      state.shownFor = frame.attempt;
      showStars(frame.score);
    }
    if (!finished && $("done").classList.contains("shown")) $("done").classList.remove("shown");
  }

  function showStars(score) {
    const n = score.stars, of = score.of || 3;
    $("stars").innerHTML = "★".repeat(n) + `<span class="off">${"★".repeat(of - n)}</span>`;
    $("done-message").textContent = score.message + (score.tip ? " " + score.tip : "");
    $("done").setAttribute("aria-label", `${n} of ${of} stars`);
    $("done").classList.add("shown");
    $("play-again").focus();
  }

  // ------------------------------------------------------------ pieces: drag or press
  const SPOTS = [[0.75, 0.6], [0.5, 0.5], [0.6, 0.2], [0.3, 0.6], [0.75, -0.1], [0.2, 0.35], [-0.2, 0.6]];
  function pieceCommand(kind, x, y) {
    return kind === "target" ? { place: { kind: "target", x, y } } : { place: { kind: "box", x, y, width: 0.08, height: 0.08 } };
  }
  async function placeSomewhere(kind) {
    const a = info.level.arena;
    for (const [fx, fy] of SPOTS) {
      const x = a.xmin + (fx + 0.3) / 1.3 * (a.xmax - a.xmin) * 0.85, y = a.ymin + (fy + 0.3) / 1.3 * (a.ymax - a.ymin) * 0.85;
      const answer = await link.send(pieceCommand(kind, +x.toFixed(3), +y.toFixed(3)));
      if (answer.type === "ack") { view.selected = answer.events[0].item.id; say(kind === "target" ? "A star! Use the arrows to move it." : "A block! Use the arrows to move it."); canvas.focus(); return; }
    }
    say("There is no room for another one.");
  }

  let drag = null; // {kind, id?, pointerId, startX, startY, moved}
  function onTray(event) {
    const kind = event.currentTarget.dataset.kind;
    drag = { kind, pointerId: event.pointerId, startX: event.clientX, startY: event.clientY, moved: false, fromTray: true };
    event.preventDefault();
  }
  $("star").addEventListener("pointerdown", onTray);
  $("block").addEventListener("pointerdown", onTray);
  $("star").addEventListener("click", (e) => { if (e.detail === 0) placeSomewhere("target"); }); // keyboard
  $("block").addEventListener("click", (e) => { if (e.detail === 0) placeSomewhere("box"); });

  canvas.addEventListener("pointerdown", (event) => {
    const [x, y] = view.world(event.clientX, event.clientY);
    const item = view.itemAt(x, y);
    if (!item) return;
    drag = { kind: item.kind, id: item.id, pointerId: event.pointerId, startX: event.clientX, startY: event.clientY, moved: false, base: item };
    view.selected = item.id;
    event.preventDefault();
  });
  window.addEventListener("pointermove", (event) => {
    if (!drag || event.pointerId !== drag.pointerId) return;
    if (Math.hypot(event.clientX - drag.startX, event.clientY - drag.startY) > 6) drag.moved = true;
    const [x, y] = view.world(event.clientX, event.clientY);
    view.dragging = view.inside(x, y) ? { ...(drag.base || { kind: drag.kind, width: 0.08, height: 0.08, radius: 0.03 }), x, y } : null;
  });
  window.addEventListener("pointerup", async (event) => {
    if (!drag || event.pointerId !== drag.pointerId) return;
    const d = drag; drag = null; view.dragging = null;
    const [x, y] = view.world(event.clientX, event.clientY);
    const rx = +x.toFixed(3), ry = +y.toFixed(3);
    if (d.fromTray) {
      if (!d.moved) { placeSomewhere(d.kind); return; }
      if (view.inside(x, y)) { const a = await send(pieceCommand(d.kind, rx, ry)); if (a.type === "ack") view.selected = a.events[0].item.id; }
      return;
    }
    if (!d.moved) return;
    if (view.inside(x, y)) await send({ move: { id: d.id, x: rx, y: ry } });
    else { await send({ remove: { id: d.id } }); view.selected = null; }
  });

  // keyboard: arrows move the chosen piece, Delete removes it, N picks the next one
  canvas.addEventListener("keydown", (event) => {
    const items = (state.frame ? state.frame.items : []).filter((i) => !i.collected);
    if (event.key === "n" || event.key === "N") {
      const index = items.findIndex((i) => i.id === view.selected);
      view.selected = items.length ? items[(index + 1) % items.length].id : null;
      event.preventDefault(); return;
    }
    const item = items.find((i) => i.id === view.selected);
    if (!item) return;
    const step = event.shiftKey ? 0.01 : 0.05;
    const moves = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
    if (moves[event.key]) {
      const [dx, dy] = moves[event.key];
      send({ move: { id: item.id, x: +(item.x + dx).toFixed(3), y: +(item.y + dy).toFixed(3) } });
      event.preventDefault();
    } else if (event.key === "Delete" || event.key === "Backspace") {
      send({ remove: { id: item.id } }); view.selected = null; event.preventDefault();
    } else if (event.key === "Escape") { view.selected = null; }
  });

  $("go").addEventListener("click", () => send({ go: true }));
  $("stop").addEventListener("click", () => send({ stop: true }));
  $("again").addEventListener("click", () => send({ reset: true }));
  $("play-again").addEventListener("click", () => { $("done").classList.remove("shown"); send({ reset: true }); $("go").focus(); });

  (function paint() { view.draw(); requestAnimationFrame(paint); })();
})();
