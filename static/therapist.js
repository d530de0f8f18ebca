// The therapist's page: children, sessions and session plans, a live view steered while it runs
// (profile, delays, ghost, the child's page settings), comparisons and the history.
"use strict";

(() => {
  const $ = (id) => document.getElementById(id);
  const BUILTIN_ATTEMPT_S = 45;  // a built-in level's attempt when none is given (protocol v2)
  const PLAN_MAX = 10;
  const TIMING = [["vd", "visual_delay_s"], ["pd", "proprio_delay_s"], ["win", "window_s"]];
  const state = {
    me: null, loggedOut: false, dragging: null, live: null, link: null, view: null, frame: null, hellos: 0, ended: false,
    seen: new Set(), attemptS: null, plan: null, planSummary: null,
    profiles: [], levels: [], declarations: [], compare: null, compareViews: [],
  };
  window.bindbot = state;

  // ------------------------------------------------------------------ the API and its errors
  class ApiError extends Error {
    constructor(message, status, field, data) { super(message); this.status = status; this.field = field; this.data = data; }
  }

  // a reply's text, as a person reads it: the server's `error` (v2: always a sentence), else its
  // `detail`; a "body.x.y: " prefix is dropped (the message is shown beside that control)
  const JARGON = /should match pattern|String should|Input should|Field required|Extra inputs|\^\[|\[A-Za-z|value_error|type_error|pydantic/i;
  // validators' stock phrases, said plainly (the server words most of its own messages already)
  const PLAIN = [
    [/Input should be greater than or equal to (-?[\d.]+)/, "must be $1 or more"],
    [/Input should be less than or equal to (-?[\d.]+)/, "must be $1 or less"],
    [/Input should be greater than (-?[\d.]+)/, "must be more than $1"],
    [/Input should be less than (-?[\d.]+)/, "must be less than $1"],
    [/String should have at most (\d+) characters?/, "at most $1 characters"],
    [/String should have at least (\d+) characters?/, "at least $1 characters"],
    [/Input should be a valid integer[^(]*/, "must be a whole number "],
    [/Input should be a valid number[^(]*/, "must be a number "],
    [/Input should be a valid boolean[^(]*/, "must be on or off "],
    [/Input should be ((?:'[^']*'(?:, | or )?)+)/, (m, choices) => `must be one of ${choices.replace(/'/g, "")}`],
    [/Field required/, "is needed"],
    [/Extra inputs are not permitted/, "is not taken here"],
  ];
  const plain = (text) => PLAIN.reduce((t, [pattern, words]) => t.replace(pattern, words), text).replace(/\s+\(/g, " (").trim();

  function readable(data, response, field) {
    let text = "";
    if (data && typeof data.error === "string") text = data.error;
    else if (data && typeof data.detail === "string") text = data.detail;
    else if (data && Array.isArray(data.detail) && data.detail[0]) text = data.detail[0].msg || "";
    if (!text) {
      text = { 401: "You are not logged in (or your login has expired): log in again.", 403: "That is not allowed from here.",
        404: "That is not there any more: reload the page.", 413: "That is too large to send.", 429: "Too many tries at once: wait a moment and try again." }[response.status]
        || `The server could not do that (${response.status}${response.statusText ? " " + response.statusText : ""}).`;
    }
    text = plain(text).replace(/^(body|path|query)\.[\w.]+:\s*/, "");
    // "idle_s: must lie in 10..3600 s": the field's name is said by the control it is shown beside
    if (field) {
      const names = [field, field.split(".").pop()];
      for (const name of names) if (text.startsWith(`${name}: `)) { text = text.slice(name.length + 2); break; }
    }
    return text.charAt(0).toUpperCase() + text.slice(1);
  }
  function fieldOf(data) {
    if (!data) return null;
    if (typeof data.field === "string" && data.field) return data.field.replace(/^(body|path|query)\./, "");
    const where = typeof data.error === "string" && /^(body|path|query)\.([\w.]+):/.exec(data.error);
    if (where) return where[2];
    if (Array.isArray(data.detail) && data.detail[0] && Array.isArray(data.detail[0].loc)) {
      const loc = data.detail[0].loc.filter((p, i) => !(i === 0 && ["body", "path", "query"].includes(p)));
      if (loc.length) return loc.join(".");
    }
    return null;
  }

  async function api(method, path, body) {
    let response;
    try {
      response = await fetch(path, { method, headers: body !== undefined ? { "Content-Type": "application/json" } : {}, body: body !== undefined ? JSON.stringify(body) : undefined });
    } catch {
      throw new ApiError("The server cannot be reached: check the connection and try again.", 0, null, null);
    }
    const data = response.headers.get("content-type")?.includes("json") ? await response.json().catch(() => null) : null;
    // logged in a moment ago, refused now: the login has lapsed (a server restart forgets every login)
    if (response.status === 401 && state.me && path !== "/api/login") loggedOut(false);
    if (!response.ok) { const field = fieldOf(data); throw new ApiError(readable(data, response, field), response.status, field, data); }
    return data;
  }

  const esc = (s) => String(s ?? "").replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
  const option = (value, label) => `<option value="${esc(value)}">${esc(label || value)}</option>`;
  const labelOf = (control) => {
    const label = control.id && document.querySelector(`label[for="${control.id}"]`);
    return (label ? label.textContent : control.getAttribute("aria-label") || control.dataset.field || "This value").trim();
  };

  // An error beside the control it is about (or, with no control, beside the button that asked)
  function clearErrors(scope) {
    scope.querySelectorAll(".field-error").forEach((span) => span.remove());
    scope.querySelectorAll("[aria-invalid]").forEach((control) => {
      control.removeAttribute("aria-invalid");
      const ids = (control.getAttribute("aria-describedby") || "").split(" ").filter((id) => id && !id.endsWith("-fielderror"));
      ids.length ? control.setAttribute("aria-describedby", ids.join(" ")) : control.removeAttribute("aria-describedby");
    });
    scope.querySelectorAll(".error").forEach((p) => { p.textContent = ""; });
  }
  function fieldError(control, message) {
    const holder = control.closest(".field") || control.parentElement;
    const id = `${control.id || control.dataset.field}-fielderror`;
    let span = holder.querySelector(":scope > .field-error");
    if (!span) {
      span = document.createElement("span");
      span.className = "field-error"; span.id = id; span.setAttribute("role", "alert");
      holder.append(span);
    }
    // a message the server left technical (before protocol v2) is said plainly, with the control's hint
    const hint = control.getAttribute("aria-describedby") && $(control.getAttribute("aria-describedby").split(" ")[0]);
    span.textContent = JARGON.test(message) ? `${labelOf(control)} is not valid.${hint ? " " + hint.textContent : ""}` : message;
    control.setAttribute("aria-invalid", "true");
    const ids = (control.getAttribute("aria-describedby") || "").split(" ").filter(Boolean);
    if (!ids.includes(id)) control.setAttribute("aria-describedby", [...ids, id].join(" "));
  }
  // shows `error` beside scope's control named by its field (data-field), else in `fallback`
  function showError(error, scope, fallback, find) {
    const field = error.field;
    let control = null;
    if (field) {
      control = (find && find(field)) || scope.querySelector(`[data-field="${CSS.escape(field)}"]`);
      const last = field.split(".").pop();
      if (!control && last !== field) control = scope.querySelector(`[data-field="${CSS.escape(last)}"]`);
      // "level.items[1]": the control of the nearest part that has one (the Level box)
      for (const parts = field.split("."); !control && parts.length > 1; ) {
        parts.pop();
        control = scope.querySelector(`[data-field="${CSS.escape(parts.join("."))}"]`);
      }
    }
    if (control && !control.closest("[hidden]")) fieldError(control, error.message);
    else fallback.textContent = JARGON.test(error.message) ? "That was not accepted: check the values and try again." : error.message;
  }

  // A number box holding text the browser cannot read ("4-", "1e") has the value "": said beside
  // the box, never taken for "the default". ``needed``: boxes that may not be left empty either.
  function unreadable(controls, needed = []) {
    let bad = false;
    for (const control of controls) {
      if (!control || control.closest("[hidden]")) continue;
      if (control.validity && control.validity.badInput) fieldError(control, `${labelOf(control)}: that is not a number; type digits only.`);
      else if (needed.includes(control) && control.value === "") fieldError(control, `${labelOf(control)}: give a number${rangeOf(control)}.`);
      else continue;
      bad = true;
    }
    return bad;
  }
  const rangeOf = (control) => (control.min !== "" && control.max !== "" ? ` (${control.min} to ${control.max})` : "");

  // The login has lapsed (the owner socket refused with 4401 after the server came back, or the
  // API said 401): say so plainly, show the login box, and nothing live looks as if it runs.
  // `restarted`: the socket had lost the server before it was refused, so the server restarted.
  function loggedOut(restarted) {
    const text = `You have been logged out (${restarted ? "the server restarted" : "the server restarted, or the login expired"}). Log in again.`;
    if (state.loggedOut && !restarted) return;
    state.loggedOut = true;
    if (state.link) state.link.close();
    $("login-lapsed").textContent = text;
    $("login-lapsed").hidden = false;
    $("login-box").hidden = false;
    $("password").value = "";  // a lapsed login is renewed by someone who knows the password
    $("app").inert = true;  // what is behind the login box can be seen, not used, until then
    $("who").inert = true;
    if (state.live && !state.ended) {  // an ended session keeps its "ended"
      $("live-controls").disabled = true;
      $("live").classList.add("ended");
      $("live-state").textContent = "not known (logged out)";
      $("live-left").textContent = "–";
      $("live-error").textContent = "";
      $("live-link").textContent = text;
    }
    $("login-box").scrollIntoView({ block: "start" });
    $("username").focus({ preventScroll: true });
  }

  // ------------------------------------------------------------------ log in, the lists
  async function start() {
    try { state.me = await api("GET", "/api/me"); } catch { state.me = null; }
    $("login-box").hidden = !!state.me;
    $("app").hidden = !state.me;
    if (!state.me) { $("username").focus(); return; }
    $("who").innerHTML = `${esc(state.me.username)} <button type="button" id="logout">Log out</button>`;
    $("logout").onclick = async () => { try { await api("POST", "/api/logout"); } finally { location.reload(); } };
    const [levels, profiles, declarations] = await Promise.all([
      api("GET", "/api/levels"), api("GET", "/api/profiles"), api("GET", "/api/play-settings").catch(() => []),
    ]);
    state.profiles = [...profiles.builtin, ...profiles.custom];
    state.declarations = Array.isArray(declarations) ? declarations : [];
    showLevels(levels);
    const profileOptions = state.profiles.map((p) => option(p.name, p.name)).join("");
    $("start-profile").innerHTML = profileOptions;
    $("live-profile-select").innerHTML = profileOptions;
    $("start-ghost").innerHTML = option("", "(nothing)") + profileOptions;
    $("live-ghost").innerHTML = option("", "(none)") + profileOptions;
    $("compare-a").innerHTML = profileOptions;
    $("compare-b").innerHTML = profileOptions;
    $("compare-a").value = "typical";
    if (state.profiles.some((p) => p.name === "proprio-delayed")) $("compare-b").value = "proprio-delayed";
    buildSettings($("start-settings-controls"), "start", null);
    buildSettings($("live-settings-controls"), "live", changeLiveSetting);
    $("start-settings").hidden = $("live-settings").hidden = !state.declarations.length;
    addPlanStep(); addPlanStep();
    await Promise.all([loadChildren(), loadHistory()]);
  }

  $("login").addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors($("login"));
    try {
      await api("POST", "/api/login", { username: $("username").value, password: $("password").value });
      $("password").value = "";  // never left in the form for the next person at the tablet
      if (state.loggedOut) location.reload(); else { await start(); $("children-title").focus(); }  // after a lapse: the page afresh (the session watched may be gone)
    }
    catch (error) { showError(error, $("login"), $("login-error")); }
  });

  // every level list, from GET /api/levels (each keeps its choice where that level is still there)
  function showLevels(levels) {
    state.levels = [...levels.builtin.map((l) => ({ ...l, builtin: true })), ...levels.custom.map((l) => ({ ...l, builtin: false }))];
    state.needsEdit = levels.needs_edit || {};  // kept from before the current level rules, which refuse them
    for (const select of [$("start-level"), ...document.querySelectorAll(".plan-level")]) {
      const chosen = select.value;
      select.innerHTML = levelOptions();
      if (levelNamed(chosen)) select.value = chosen;
      levelNote(select);
    }
    startAttemptDefault();
    compareLevels();
  }
  async function reloadLevels() {
    try { showLevels(await api("GET", "/api/levels")); } catch { /* the lists stay as they were */ }
  }

  // A level kept from before the current level rules: what they refuse, in words, under its box,
  // and a button that leaves those pieces out (POST /api/levels/NAME/mend).
  function pieceWords(text, arm) {
    const piece = { target: arm ? "toy" : "star", box: "block", circle: arm ? "cup" : "round block" };
    return text
      .replace(/^level[^:]*\.items\[\d+\]: /, "").replace(/^level[^:]*: /, "")
      .replace(/ \(the level was made before the current level rules: edit it\)$/, "")
      .replace(/\b(target|box|circle) at \(([^)]*)\)(?:, [\d.]+ x [\d.]+ m|, radius [\d.]+ m)?/gi, (m, kind, at) => `the ${piece[kind.toLowerCase()]} at (${at})`)
      .replace(/item (\d+) \((target|box|circle)\)/g, (m, n, kind) => `the ${piece[kind]} (piece ${n})`);
  }
  function levelNote(select) {
    const holder = select.closest(".field");
    if (!holder) return;
    const done = holder.querySelector(":scope > .mend-done");
    if (done && done.dataset.level !== select.value) done.remove();
    let note = holder.querySelector(":scope > .level-note");
    const why = state.needsEdit && state.needsEdit[select.value];
    if (!why) { if (note) note.remove(); return; }
    if (!note) { note = document.createElement("div"); note.className = "level-note"; holder.append(note); }
    const level = levelNamed(select.value);
    note.innerHTML = `<p>Needs an edit: today's level rules refuse it. ${esc(pieceWords(why, level && level.body === "arm"))}</p>
      <button type="button" class="mend">Leave out what they refuse</button><p class="mend-result" role="status"></p>`;
    note.querySelector(".mend").onclick = () => mendLevel(select, note);
  }
  async function mendLevel(select, note) {
    const name = select.value, level = levelNamed(name), arm = level && level.body === "arm";
    const button = note.querySelector(".mend"), out = note.querySelector(".mend-result");
    button.disabled = true; out.textContent = "";
    try {
      const mended = await api("POST", `/api/levels/${encodeURIComponent(name)}/mend`);
      await reloadLevels();
      const n = mended.left_out.length;
      const done = `Mended "${level ? level.title || name : name}": ${n ? `left out ${n} piece${n === 1 ? "" : "s"} (${mended.left_out.map((w) => pieceWords(w, arm)).join("; ")})` : "nothing needed leaving out"}. It can be played now.`;
      const hint = select.closest(".field").querySelector(":scope > .mend-done") || document.createElement("p");
      hint.className = "hint mend-done"; hint.setAttribute("role", "status"); hint.textContent = done; hint.dataset.level = name;
      select.closest(".field").append(hint);
      select.focus();
    } catch (error) {
      out.className = "mend-result error";
      out.textContent = /make it anew/.test(error.message)
        ? `It cannot be mended by leaving pieces out: ${pieceWords(error.message.replace(/ \(leaving out pieces cannot mend this level: make it anew\)$/, ""), arm)}. `
          + "To make it anew: start a session on a level, place the pieces, and keep the layout under this level's name."
        : error.message;
      button.disabled = false;
      out.setAttribute("tabindex", "-1"); out.focus();
    }
  }

  // a level by its title; where two share one (a kept level may take any, a built-in's too) the
  // name tells them apart
  const levelOptions = () => {
    const label = (l) => l.title || l.name, shared = {};
    state.levels.forEach((l) => { shared[label(l)] = (shared[label(l)] || 0) + 1; });
    return state.levels.map((l) => option(l.name, label(l) + (l.title && shared[label(l)] > 1 ? ` (${l.name})` : "")
      + (state.needsEdit && state.needsEdit[l.name] ? " (needs an edit)" : ""))).join("");
  };
  const levelNamed = (name) => state.levels.find((l) => l.name === name);
  const attemptDefault = (name) => { const l = levelNamed(name); return !l ? BUILTIN_ATTEMPT_S : l.builtin ? BUILTIN_ATTEMPT_S : l.time_limit_s; };

  // the level's attempt length, unless the therapist has typed one of their own
  function startAttemptDefault() {
    const input = $("start-attempt"), value = attemptDefault($("start-level").value);
    if (input.dataset.default === undefined || input.value === input.dataset.default || input.value === "") input.value = value;
    input.dataset.default = value;
    $("start-attempt-hint").textContent = `The level's: ${value} s`;
  }
  $("start-level").addEventListener("change", () => { startAttemptDefault(); levelNote($("start-level")); });

  async function loadChildren() {
    let children;
    try { children = await api("GET", "/api/children"); } catch (error) { $("child-error").textContent = error.message; return; }
    $("children").innerHTML = children.map((c) => `<tr data-child="${esc(c.code)}"><td>${esc(c.code)}</td><td>${esc(c.nickname)}</td><td>${c.sessions}</td>
      <td class="actions"><button type="button" data-progress="${esc(c.code)}" aria-label="Progress of ${esc(c.code)}">Progress</button>
      <a class="button" href="/api/children/${encodeURIComponent(c.code)}/export" download aria-label="Export ${esc(c.code)}'s data">Export</a>
      <button type="button" data-delete="${esc(c.code)}" aria-label="Delete ${esc(c.code)}">Delete</button><span class="row-error" role="alert"></span></td></tr>`).join("");
    // the Start form keeps its child when the list is rebuilt
    const chosen = $("start-child").value;
    $("start-child").innerHTML = option("", "(none)") + children.map((c) => option(c.code, `${c.code} ${c.nickname}`.trim())).join("");
    if (children.some((c) => c.code === chosen)) $("start-child").value = chosen;
    $("children").querySelectorAll("[data-progress]").forEach((b) => {
      b.onclick = () => showPicture(b, `Progress of ${b.dataset.progress}`, `/api/children/${encodeURIComponent(b.dataset.progress)}/progress.png?${Date.now()}`,
        `stars and bumps over the sessions of ${b.dataset.progress}`);
    });
    $("children").querySelectorAll("[data-delete]").forEach((b) => { b.onclick = () => deleteChild(b); });
  }

  async function deleteChild(button) {
    const code = button.dataset.delete, out = button.parentElement.querySelector(".row-error");
    out.textContent = "";
    if (!confirm(`Delete ${code} and all their sessions?`)) return;
    try {
      await api("DELETE", `/api/children/${encodeURIComponent(code)}`);
      await Promise.all([loadChildren(), loadHistory()]);
      $("children-title").focus();  // the row and its button are gone
    } catch (error) {
      out.textContent = error.message;
      if (error.status !== 409) return;
      // a live session of this child: offer to end it here
      let running = [];
      try { running = (await api("GET", "/api/sessions/live")).filter((s) => s.child === code && !s.closed); } catch { /* the message says what to do */ }
      for (const s of running) {
        const end = document.createElement("button");
        end.type = "button"; end.className = "end-for-delete"; end.textContent = `End session #${s.id}`;
        end.onclick = async () => {
          end.disabled = true;
          try {
            await api("POST", `/api/sessions/${s.id}/end`);
            if (state.live && state.live.id === s.id) sessionEnded();
            await Promise.all([loadChildren(), loadHistory()]);  // rebuilt: say it in the new row
            const row = $("children").querySelector(`[data-delete="${CSS.escape(code)}"]`);
            if (row) row.parentElement.querySelector(".row-error").textContent = `Session #${s.id} has ended: ${code} can be deleted now.`;
          } catch (e) { out.textContent = e.message; end.disabled = false; }
        };
        out.append(" ", end);
      }
    }
  }

  async function loadHistory() {
    let sessions;
    try { sessions = await api("GET", "/api/sessions"); $("history-error").textContent = ""; }
    catch (error) { $("history-error").textContent = error.message; return; }
    state.history = sessions;
    $("history").innerHTML = sessions.map((s) => `<tr data-session="${s.id}"><td>${s.id}</td><td>${esc(s.child)}</td><td>${esc(s.level)}</td>
      <td class="profile">${esc(s.live ? s.live.profile : s.profile)}</td><td class="state">${esc(s.state)}</td><td>${s.stars ?? ""}</td><td>${s.collisions ?? ""}</td>
      <td>${s.plan ? `step ${s.plan.step} of ${s.plan.of} <button type="button" data-plan="${esc(s.plan.id)}" aria-label="Plan of session ${s.id}">Plan</button>` : ""}</td>
      <td class="actions">${s.live ? `<button type="button" data-watch="${s.id}" aria-label="Watch session ${s.id}">Watch</button>` : ""} <button type="button" data-picture="${s.id}" aria-label="Summary of session ${s.id}">Summary</button></td></tr>`).join("");
    $("history").querySelectorAll("[data-picture]").forEach((b) => {
      b.onclick = () => showPicture(b, `Session ${b.dataset.picture}`, `/api/sessions/${b.dataset.picture}/summary.png?${Date.now()}`,
        `session ${b.dataset.picture}: the path in the arena beside the field's activation`);
    });
    $("history").querySelectorAll("[data-watch]").forEach((b) => {
      b.onclick = () => { const s = sessions.find((x) => String(x.id) === b.dataset.watch); if (s && s.live) watch(s.live, true); };
    });
    $("history").querySelectorAll("[data-plan]").forEach((b) => { b.onclick = () => showPlanDialog(b, b.dataset.plan, b.closest("tr").dataset.session); });
  }

  $("add-child").addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors($("add-child"));
    try {
      await api("POST", "/api/children", { code: $("child-code").value.trim(), nickname: $("child-nickname").value.trim() });
      $("child-code").value = ""; $("child-nickname").value = "";
      loadChildren();
    } catch (error) { showError(error, $("add-child"), $("child-error")); }
  });

  // ------------------------------------------------------------------ pictures and plan summaries, in place
  const viewer = $("viewer");
  let opener = null;
  function openViewer(from, title, content) {
    opener = from;
    $("viewer-title").textContent = title;
    $("viewer-body").replaceChildren(content);
    if (!viewer.open) viewer.showModal();
    $("viewer-close").focus();
  }
  $("viewer-close").onclick = () => viewer.close();
  viewer.addEventListener("click", (event) => { if (event.target === viewer) viewer.close(); });  // a click outside the box
  viewer.addEventListener("close", () => { if (opener && opener.isConnected) opener.focus(); opener = null; });

  function showPicture(from, title, src, alt) {
    const box = document.createElement("div");
    const wait = document.createElement("p"); wait.className = "hint"; wait.textContent = "Drawing the picture…";
    const img = new Image();
    img.alt = alt;
    img.onload = () => wait.remove();
    img.onerror = async () => {
      let text = "The picture could not be made.";
      try { await api("GET", src); } catch (error) { text = error.message; }
      wait.className = "error"; wait.textContent = text; img.remove();
    };
    img.src = src;
    box.append(wait, img);
    openViewer(from, title, box);
  }

  function planTable(plan) {
    const box = document.createElement("div");
    const done = plan.done ? "done" : "not finished";
    const n = plan.steps.length;
    box.innerHTML = `<table class="plan-table"><caption>The plan of ${n} level${n === 1 ? "" : "s"}: ${esc(done)}, ${plan.stars} star${plan.stars === 1 ? "" : "s"} in all</caption>
      <thead><tr><th scope="col">Step</th><th scope="col">Session</th><th scope="col">Level</th><th scope="col">Profile</th><th scope="col">Attempt</th><th scope="col">State</th><th scope="col">Outcome</th><th scope="col">Stars</th></tr></thead>
      <tbody>${plan.steps.map((s) => `<tr><td>${s.step}</td><td>${s.session_id ?? ""}</td><td>${esc(s.level)}</td><td>${esc(s.profile)}</td>
        <td>${s.attempt_s != null ? esc(s.attempt_s) + " s" : ""}</td><td>${esc(s.state ?? "not played")}</td><td>${esc(s.outcome ?? "")}</td><td>${s.stars ?? ""}</td></tr>`).join("")}</tbody></table>`;
    return box;
  }
  async function showPlanDialog(from, id, session) {
    try { openViewer(from, `The plan of session ${session}`, planTable(await api("GET", `/api/plans/${encodeURIComponent(id)}`))); }
    catch (error) { $("history-error").textContent = error.message; }
  }
  async function showPlanSummary(id) {
    const box = $("live-plan-summary");
    try {
      const plan = await api("GET", `/api/plans/${encodeURIComponent(id)}`);
      state.planSummary = plan;
      box.replaceChildren(planTable(plan));
    } catch (error) {
      box.innerHTML = `<p class="error" role="alert">${esc(error.message)}</p>`;
    }
    box.hidden = false;
    box.scrollIntoView({ block: "nearest" });
  }

  // ------------------------------------------------------------------ the play settings, built from their declarations
  function settingControl(decl, prefix, onChange) {
    const id = `${prefix}-set-${decl.name}`;
    const wrap = document.createElement("div");
    wrap.className = `field setting setting-${decl.kind}`;
    const unit = decl.unit ? ` (${decl.unit})` : "";
    let control;
    if (decl.kind === "bool") {
      control = document.createElement("input");
      control.type = "checkbox";
      control.checked = !!decl.default;
    } else if (decl.kind === "choice") {
      control = document.createElement("select");
      control.innerHTML = (decl.choices || []).map((c) => option(c, c)).join("");
      control.value = decl.default;
    } else {
      control = document.createElement("input");
      const step = decl.step || "any";
      const range = typeof decl.step === "number" && (decl.max - decl.min) / decl.step <= 100;
      control.type = range ? "range" : "number";
      if (decl.min != null) control.min = decl.min;
      if (decl.max != null) control.max = decl.max;
      control.step = step;
      control.value = decl.default;
    }
    control.id = id;
    control.dataset.field = decl.name;
    control.dataset.setting = decl.name;
    const label = document.createElement("label");
    label.htmlFor = id;
    label.textContent = decl.label + unit;
    if (decl.kind === "bool") { wrap.append(control, label); } else { wrap.append(label, control); }
    if (control.type === "range") {
      const out = document.createElement("output");
      out.htmlFor = id; out.id = `${id}-out`; out.textContent = control.value;
      control.addEventListener("input", () => { out.textContent = control.value; });
      wrap.append(out);
    }
    if (decl.doc) control.title = decl.doc;
    if (onChange) control.addEventListener("change", () => onChange(decl, control));
    return wrap;
  }
  function buildSettings(box, prefix, onChange) {
    box.replaceChildren(...state.declarations.map((decl) => settingControl(decl, prefix, onChange)));
  }
  function settingValue(decl, control) {
    if (decl.kind === "bool") return control.checked;
    if (decl.kind === "choice") return control.value;
    return control.value === "" ? null : Number(control.value);
  }
  function setSettingControls(box, settings, evenInUse = false) {
    if (!settings) return;
    for (const decl of state.declarations) {
      const control = box.querySelector(`[data-setting="${decl.name}"]`);
      if (!control || !(decl.name in settings) || !evenInUse && control === document.activeElement && control.type !== "checkbox") continue;
      if (decl.kind === "bool") control.checked = !!settings[decl.name];
      else control.value = settings[decl.name];
      const out = $(`${control.id}-out`);
      if (out) out.textContent = control.value;
    }
  }
  // the start form sends only what differs from the declared defaults
  function chosenSettings(box) {
    const out = {};
    for (const decl of state.declarations) {
      const control = box.querySelector(`[data-setting="${decl.name}"]`);
      if (!control) continue;
      const value = settingValue(decl, control);
      if (value !== decl.default) out[decl.name] = value;
    }
    return out;
  }
  async function changeLiveSetting(decl, control) {
    if (!state.live || state.ended) return;
    const box = $("live-settings");
    clearErrors(box);
    if (control.type === "number" && unreadable([control], [control])) {
      // what is in force goes back in the box (a later change then fires again); the error says why
      if (state.live.settings) setSettingControls(box, { [decl.name]: state.live.settings[decl.name] }, true);
      return;
    }
    // errors are cleared when the answer comes, not before: the page must not shift under a
    // finger that is on its way to another button (a blur fires this change)
    try {
      const live = await api("PUT", `/api/sessions/${state.live.id}/settings`, { [decl.name]: settingValue(decl, control) });
      clearErrors(box); $("live-error").textContent = "";
      if (live && live.settings) { state.live.settings = live.settings; setSettingControls(box, live.settings); }
    } catch (error) {
      clearErrors(box);
      if (state.live.settings) setSettingControls(box, { [decl.name]: state.live.settings[decl.name] }, true);  // what is in force
      showError(error, box, $("live-error"), (field) => box.querySelector(`[data-setting="${CSS.escape(field.replace(/^settings\./, ""))}"]`) || control);
    }
  }

  // ------------------------------------------------------------------ a session plan: levels, one after another
  function addPlanStep(step) {
    const list = $("plan-steps");
    if (list.children.length >= PLAN_MAX) return;
    const li = document.createElement("li");
    li.className = "plan-step-row";
    const k = (addPlanStep.count = (addPlanStep.count || 0) + 1);
    const profileOptions = state.profiles.map((p) => option(p.name, p.name)).join("");
    li.innerHTML = `<div class="field"><label for="plan-level-${k}">Level</label><select id="plan-level-${k}" class="plan-level" data-part="level">${levelOptions()}</select></div>
      <div class="field"><label for="plan-profile-${k}">Profile</label><select id="plan-profile-${k}" class="plan-profile" data-part="profile">${profileOptions}</select></div>
      <div class="field"><label for="plan-attempt-${k}">Attempt length (s)</label><input id="plan-attempt-${k}" class="plan-attempt" data-part="attempt_s" type="number" min="5" max="600" step="1"></div>
      <button type="button" class="plan-up">Move up</button><button type="button" class="plan-remove">Remove</button>`;
    const level = li.querySelector(".plan-level"), attempt = li.querySelector(".plan-attempt");
    const levels = state.levels.map((l) => l.name);
    level.value = step?.level || levels[list.children.length % Math.max(1, levels.length)] || "";
    if (step?.profile) li.querySelector(".plan-profile").value = step.profile;
    const defaultAttempt = () => {
      const value = String(attemptDefault(level.value));
      if (attempt.dataset.default === undefined || attempt.value === attempt.dataset.default || attempt.value === "") attempt.value = value;
      attempt.dataset.default = value;
    };
    defaultAttempt();
    levelNote(level);
    level.addEventListener("change", () => { defaultAttempt(); levelNote(level); });
    li.querySelector(".plan-remove").onclick = () => {
      const next = li.nextElementSibling || li.previousElementSibling;
      li.remove(); planButtons();
      (next ? next.querySelector("select") : $("plan-add")).focus();
    };
    li.querySelector(".plan-up").onclick = () => {
      if (li.previousElementSibling) li.previousElementSibling.before(li);
      planButtons();
      li.querySelector(".plan-up").disabled ? li.querySelector("select").focus() : li.querySelector(".plan-up").focus();
    };
    list.append(li);
    planButtons();
  }
  function planButtons() {
    const rows = $("plan-steps").children;
    [...rows].forEach((li, i) => {
      const remove = li.querySelector(".plan-remove");
      remove.disabled = rows.length <= 1;
      remove.setAttribute("aria-label", `Remove level ${i + 1} of the plan`);
      const up = li.querySelector(".plan-up");
      up.disabled = i === 0;
      up.setAttribute("aria-label", `Move up level ${i + 1} of the plan`);
    });
    $("plan-add").disabled = rows.length >= PLAN_MAX;
  }
  // Enter in a plan row starts the plan (the form's first button is the single level's Start)
  $("plan-box").addEventListener("keydown", (event) => {
    if (event.key === "Enter" && event.target.matches("input")) {
      event.preventDefault();
      if (!$("plan-go").disabled) $("start").requestSubmit($("plan-go"));  // not again while one is under way
    }
  });
  $("plan-add").onclick = () => { addPlanStep(); const rows = $("plan-steps").children; rows[rows.length - 1].querySelector("select").focus(); };
  function planBody() {
    return [...$("plan-steps").children].map((li) => {
      const step = { level: li.querySelector(".plan-level").value, profile: li.querySelector(".plan-profile").value };
      const attempt = li.querySelector(".plan-attempt");
      if (attempt.value !== "" && attempt.value !== attempt.dataset.default) step.attempt_s = Number(attempt.value);
      else if (attempt.value === "") step.attempt_s = null;
      if (step.attempt_s === null) delete step.attempt_s;
      return step;
    });
  }
  // "plan.1.level": the plan's row (the index as the server counts it, from 0 in pydantic's
  // locations), then its part
  function planControl(field) {
    const m = /^plan\[(\d+)\](?:\.(\w+))?/.exec(field);  // the server's paths: plan[1].attempt_s
    if (!m) return null;
    const rows = $("plan-steps").children, li = rows[Number(m[1])] || rows[rows.length - 1];
    if (!li) return null;
    return (m[2] && li.querySelector(`[data-part="${m[2]}"]`)) || li.querySelector("select");
  }

  // ------------------------------------------------------------------ start a session or a plan
  $("start").addEventListener("submit", async (event) => {
    event.preventDefault();
    const asPlan = event.submitter && event.submitter.id === "plan-go";
    const form = $("start"), fallback = asPlan ? $("plan-error") : $("start-error");
    clearErrors(form);
    const numbers = [$("start-seed"), ...form.querySelectorAll("#start-settings input[type=number]"),
      ...(asPlan ? form.querySelectorAll(".plan-attempt") : [$("start-attempt")])];
    if (unreadable(numbers, [...form.querySelectorAll("#start-settings input[type=number]")])) return;
    const body = {};
    const seed = $("start-seed").value;
    body.seed = seed === "" ? 0 : Number(seed);
    if ($("start-child").value) body.child = $("start-child").value;
    if ($("start-ghost").value) body.ghost = $("start-ghost").value;
    const settings = chosenSettings($("start-settings"));
    if (Object.keys(settings).length) body.settings = settings;
    if (asPlan) body.plan = planBody();
    else {
      body.level = $("start-level").value; body.profile = $("start-profile").value;
      const attempt = $("start-attempt");
      if (attempt.value !== attempt.dataset.default) body.attempt_s = attempt.value === "" ? null : Number(attempt.value);
      if (body.attempt_s === null) delete body.attempt_s;
    }
    const button = event.submitter || $("start-go");
    if (button.disabled) return;  // a start under way (Enter pressed again)
    button.disabled = true;
    try {
      const live = await api("POST", "/api/sessions", body);
      watch(live, true);
      $("live-title").focus();
      loadHistory(); loadChildren();
    } catch (error) {
      showError(error, form, fallback, (field) => planControl(field) || form.querySelector(`#start-settings [data-setting="${CSS.escape(field.replace(/^settings\./, ""))}"]`));
      if (/unknown level|no stored level/i.test(error.message)) reloadLevels();
    } finally { button.disabled = false; if (document.activeElement === document.body) button.focus(); }
  });

  // ------------------------------------------------------------------ watching a live session
  function setEnded(ended) {
    state.ended = ended;
    $("live-controls").disabled = ended;
    $("live").classList.toggle("ended", ended);
    $("live-ended").hidden = !ended;
    $("play-link").classList.toggle("dead", ended);
    if (ended) { $("live-link").textContent = ""; $("live-left").textContent = "–"; }
  }

  function showPlanStep(plan) {
    state.plan = plan || null;
    $("live-plan").textContent = plan ? `· plan step ${plan.step} of ${plan.of}` : "";
    $("live-next").hidden = !plan;
    nextButton();
  }
  function nextButton() {
    const plan = state.plan, f = state.frame;
    const over = !!f && ["reached", "timeout"].includes(f.state);
    $("live-next").disabled = !plan || state.ended || plan.step >= plan.of || !over;
    const last = !!plan && plan.step >= plan.of && over && !state.ended;
    $("live-plan-note").textContent = last ? "That was the plan's last level. End the session to close the plan and see its summary." : "";
  }

  // an event as a therapist reads it
  function eventWords(e) {
    const arm = state.frame && state.frame.arm, piece = (item) => {
      if (typeof item === "number") item = ((state.frame && state.frame.items) || []).find((i) => i.id === item);  // an id
      const kind = item && item.kind;
      return kind === "target" ? (arm ? "toy" : "star") : kind === "circle" && arm ? "cup" : kind ? "block" : "piece";
    };
    switch (e.type) {
      case "item_changed": return `${piece(e.item)} ${e.change || "changed"}`;
      case "refused": return `not done: ${pieceWords(String(e.reason || "refused"), !!arm)}`;
      case "profile_changed": return `profile now ${e.profile}${e.from_next_reset && e.from_next_reset.length ? ` (${e.from_next_reset.join(", ")} from the next reset)` : ""}`;
      case "started": return `Go (attempt ${e.attempt}${e.resumed ? ", resumed" : ""})`;
      case "stopped": return `stopped (attempt ${e.attempt})`;
      case "reset": return `reset (attempt ${e.attempt} next)`;
      case "response": return `first move after ${Number(e.response_time_s).toFixed(2)} s`;
      case "bump": return `bump${e.item ? ` into ${piece(e.item)}` : ""}`;
      case "reached": return `reached the ${arm ? "toy" : "star"}${e.targets_left ? ` (${e.targets_left} left)` : ""}`;
      case "timeout": return `time up (attempt ${e.attempt})`;
      case "ended": return `ended${e.outcome ? `: ${e.outcome}` : ""}`;
      default: return `${String(e.type).replace(/_/g, " ")}${e.profile ? ` ${e.profile}` : ""}`;
    }
  }

  function showEvent(e) {
    if (e.seq != null) {
      if (state.seen.has(e.seq)) return;
      state.seen.add(e.seq);
    }
    let text = `${Number(e.t ?? 0).toFixed(2)} s ${eventWords(e)}`;
    if (e.type === "profile_changed") {  // the server names it: "custom (from typical)" after a tune
      if (e.settings) setSliders(e.settings);
      loadHistory();  // its row names the profile as it is now
    }
    const li = document.createElement("li");
    if (e.seq != null) li.dataset.seq = e.seq;
    li.textContent = text;
    $("live-events").prepend(li);
  }

  async function watch(live, scroll) {
    if (state.link) state.link.close();
    if (viewer.open) viewer.close();
    state.live = live; state.frame = null; state.view = null; state.hellos = 0;
    state.seen = new Set(); state.planSummary = null;
    dropTunes();
    state.attemptS = live.attempt_s ?? null;
    setEnded(false);
    clearErrors($("live"));
    $("live").hidden = false;
    $("live-id").textContent = live.id;
    showPlanStep(live.plan);
    $("live-plan-summary").hidden = true; $("live-plan-summary").replaceChildren();
    const url = `${location.origin}${live.play_url}`;
    $("play-link").href = url; $("play-link").textContent = `${url}  (code ${live.code})`;
    $("viser-link").hidden = !live.viser_url;
    if (live.viser_url) $("viser-link").href = live.viser_url;
    $("viser-token").hidden = !live.viser_token;
    $("viser-token-value").textContent = live.viser_token || "";
    $("live-events").replaceChildren();
    $("live-state").textContent = live.state || "";
    $("live-profile").textContent = live.profile || "";
    $("live-stars").textContent = $("live-bumps").textContent = $("live-left").textContent = "";
    setGhost(live.ghost);
    setSettingControls($("live-settings"), live.settings);
    compareLevels();
    state.link = connect(live.id);
    if (scroll) $("live").scrollIntoView({ block: "start" });
  }

  function setGhost(ghost) {
    const name = ghost && typeof ghost === "object" ? ghost.name : ghost;
    const select = $("live-ghost");
    if (select === document.activeElement) return;
    if (name && ![...select.options].some((o) => o.value === name)) select.insertAdjacentHTML("beforeend", option(name, name));
    select.value = name || "";
  }

  // the owner's socket: hello, frames, settings, the plan's next step, the end; it reconnects
  // calmly and every entry is shown once (events by seq)
  function connect(id) {
    const link = { id, socket: null, stopped: false, ref: 0, pending: new Map() };
    const proto = location.protocol === "https:" ? "wss" : "ws";
    const open = () => {
      const socket = new WebSocket(`${proto}://${location.host}/ws/sessions/${id}`);
      link.socket = socket;
      socket.onopen = () => { if (state.link === link && !state.loggedOut) $("live-link").textContent = ""; };
      socket.onmessage = (message) => {
        let data;
        try { data = JSON.parse(message.data); } catch { return; }
        if (data.ref != null && link.pending.has(data.ref)) {
          const done = link.pending.get(data.ref); link.pending.delete(data.ref); done(data);
          return;
        }
        if (state.link === link) onMessage(link, data);
      };
      socket.onclose = (event) => {
        // a socket closed on purpose (the end, the plan's next level) leaves its answers unsaid
        for (const done of link.pending.values()) done(link.stopped ? { type: "gone" } : { type: "error", error: "The connection was interrupted: try again." });
        link.pending.clear();
        if (state.link !== link || link.stopped) return;
        if (event.code === 4404) { sessionEnded(); return; }
        if (event.code === 4401) { link.stopped = true; loggedOut(!!link.dropped); return; }
        if (event.code >= 4000) { link.stopped = true; $("live-link").textContent = event.reason || "The server closed the connection."; return; }
        link.dropped = true;
        $("live-link").textContent = "Reconnecting…";
        setTimeout(() => { if (!link.stopped && state.link === link) open(); }, 1500);
      };
    };
    link.send = (command) => new Promise((resolve) => {
      const socket = link.socket;
      if (link.stopped || !socket || socket.readyState !== WebSocket.OPEN) {
        return resolve({ type: "error", error: state.ended ? "This session has ended." : "Not connected yet: try again in a moment." });
      }
      link.ref += 1; link.pending.set(link.ref, resolve);
      socket.send(JSON.stringify({ ref: link.ref, command }));
    });
    link.close = () => { link.stopped = true; if (link.socket) link.socket.close(); };
    open();
    return link;
  }

  function onMessage(link, data) {
    switch (data.type) {
      case "hello": {
        state.hellos += 1;
        if (!state.view) state.view = new Arena.View($("live-arena"), data.level, data.field_angles_deg);
        setRanges(data.params);
        if (data.profile) { setSliders(data.profile); $("live-profile-select").value = data.profile.name; }
        if (data.attempt_s != null) state.attemptS = data.attempt_s;
        else if (state.attemptS == null && data.level && data.level.time_limit_s) state.attemptS = data.level.time_limit_s;
        if (data.settings) setSettingControls($("live-settings"), data.settings);
        if (data.plan !== undefined && data.plan && state.plan) showPlanStep({ ...state.plan, ...data.plan });
        break;
      }
      case "frame": {
        if (!state.view) return;
        state.view.push(data); state.frame = data;
        for (const e of data.events || []) showEvent(e);
        $("live-state").textContent = data.state;
        $("live-profile").textContent = data.profile;
        $("live-stars").textContent = data.score ? data.score.stars : "";
        $("live-bumps").textContent = data.bumps;
        if (state.attemptS != null && data.run_t != null) $("live-left").textContent = `${Math.max(0, Math.ceil(state.attemptS - data.run_t))} s`;
        if (data.ghost !== undefined) setGhost(data.ghost ? data.ghost.profile : null);
        showStore(data.store);
        nextButton();
        break;
      }
      case "settings":
        if (state.live) state.live.settings = data.settings;
        setSettingControls($("live-settings"), data.settings);
        break;
      case "next":
        link.stopped = true;
        followPlan(data);
        break;
      case "closed":
        link.stopped = true;
        if (data.why === "next") { if (!link.followed) followPlan({}); }
        else sessionEnded(data.why && data.why !== "ended" ? data.reason : null);
        break;
      case "error":
        $("live-error").textContent = data.error || "";
        break;
      default:
        break;
    }
  }

  // the plan moved on: watch its next session
  async function followPlan(next) {
    const link = state.link;
    if (link) { if (link.followed) return; link.followed = true; }
    const planId = state.plan && state.plan.id;
    $("live-link").textContent = "The plan moves on to its next level…";
    try {
      let live = null;
      if (next.session != null) {
        const data = await api("GET", `/api/sessions/${next.session}`);
        live = data.live;
      }
      if (!live) {
        const all = await api("GET", "/api/sessions/live");
        live = all.find((s) => s.plan && s.plan.id === planId && (next.step == null || s.plan.step === next.step)) || null;
      }
      if (live) { watch(live, false); loadHistory(); return; }
      sessionEnded();
    } catch (error) {
      $("live-error").textContent = error.message;
    }
  }

  function sessionEnded(reason) {
    if (!state.live) return;
    const first = !state.ended;
    if (state.link) state.link.close();
    setEnded(true);
    $("live-state").textContent = "ended";
    $("live-ended").textContent = `This session has ended${reason ? `: ${reason}` : ""}. Its controls are off; start a new one above.`;
    nextButton();
    if (!first) return;
    loadHistory(); loadChildren();
    if (state.plan && state.plan.id != null) showPlanSummary(state.plan.id);
  }

  // the records' condition, typed: while they cannot be written the robot waits and commands are refused
  const STORE_TEXT = {
    locked: "The records are locked by another program. The robot waits; your changes are not taken until they can be written.",
    full: "The disk is full. The robot waits; free some space and the game goes on by itself.",
    "read-only": "The records are read-only. The robot waits until they can be written again.",
    busy: "The records are being written slowly. The robot waits a moment.",
    unavailable: "The records cannot be written right now. The robot waits until they can.",
  };
  function showStore(store) {
    const box = $("live-store");
    if (!store || store.ok) { box.hidden = true; box.textContent = ""; box.dataset.kind = "ok"; return; }
    box.hidden = false;
    box.dataset.kind = store.kind;
    box.textContent = `${STORE_TEXT[store.kind] || STORE_TEXT.unavailable} (${store.kind}: ${store.message})`;
  }

  // the timing sliders take their ranges from the engine's declarations (the hello's params)
  function setRanges(params) {
    if (!params) return;
    for (const [id, key] of TIMING) {
      const p = params[key];
      if (p) { $(id).min = p.min; $(id).max = p.max; }
    }
  }
  function setSliders(profile) {
    for (const [id, key] of TIMING) {
      if (profile[key] == null || sliderInUse(id)) continue;
      $(id).value = profile[key]; $(`${id}-out`).textContent = profile[key];
    }
  }

  // A delay slider in the therapist's hands (a pointer on it, or input from the keys in the last
  // second, or its tune not yet sent or answered) is not moved by the echoes of its own tunes.
  // Its input is coalesced: one tune 250 ms after the last move, always with the value it ends
  // at (60 arrow presses: one or two tunes, not 60), and never two of a slider's tunes at once.
  const TUNE_WAIT_MS = 250, HANDS_OFF_MS = 1000;
  const tuning = {};  // id -> {timer, sending, sent, last}
  function sliderInUse(id) {
    const t = tuning[id];
    return state.dragging === id || (!!t && (t.timer != null || t.sending || performance.now() - t.last < HANDS_OFF_MS));
  }
  function tuneSoon(id, key) {
    const t = (tuning[id] = tuning[id] || { timer: null, sending: false, sent: null, last: 0 });
    t.last = performance.now();
    clearTimeout(t.timer);
    t.timer = setTimeout(() => { t.timer = null; tuneNow(id, key); }, TUNE_WAIT_MS);
  }
  async function tuneNow(id, key) {
    const t = tuning[id], value = Number($(id).value);
    if (!t || t.sending || t.timer != null) return;  // the answer in flight sends what the slider says then
    t.sending = true; t.sent = value;
    try { await command({ tune: { [key]: value } }, $(id)); }
    finally { t.sending = false; t.last = performance.now(); }
    if (tuning[id] !== t) return;  // dropped meanwhile (a profile chosen): nothing more to send
    if (Number($(id).value) !== t.sent && t.timer == null) tuneNow(id, key);  // moved meanwhile: its final value
  }
  // forget every slider's waiting change, and let the echoes move the sliders again
  function dropTunes() {
    for (const id of Object.keys(tuning)) { clearTimeout(tuning[id].timer); delete tuning[id]; }
    state.dragging = null;
  }

  async function command(cmd, control) {
    const out = $("live-error");
    const link = state.link;
    if (!link || state.ended) { out.textContent = "This session has ended."; return null; }
    const answer = await link.send(cmd);
    if (state.link !== link || link.followed || answer.type === "gone") return answer;  // the page watches another session now
    clearErrors($("live-controls"));
    if (answer.type === "error") {
      const field = answer.field ? String(answer.field).replace(/^command\./, "").replace(/^tune\./, "") : null;
      showError({ message: readable({ error: answer.error }, { status: 0 }), field, status: 0 }, $("live-controls"), out,
        (f) => (control && (!f || control.dataset.field === f.split(".").pop()) ? control : null));
    } else if (answer.type === "refused") out.textContent = answer.reason || "Not allowed now.";
    return answer;
  }

  $("live-profile-select").addEventListener("change", () => {
    dropTunes();  // a slider's change still waiting must not undo the profile chosen after it
    const name = $("live-profile-select").value;
    const custom = state.profiles.find((p) => p.name === name && !["typical", "visual-delayed", "proprio-delayed"].includes(p.name));
    command({ profile: custom || name }, $("live-profile-select"));
  });
  for (const [id, key] of TIMING) {
    $(id).addEventListener("pointerdown", () => { state.dragging = id; });
    $(id).addEventListener("input", () => { $(`${id}-out`).textContent = $(id).value; tuneSoon(id, key); });
    $(id).addEventListener("change", () => tuneSoon(id, key));
  }
  const letGo = () => { if (state.dragging) { const id = state.dragging; state.dragging = null; if (tuning[id]) tuning[id].last = performance.now(); } };
  window.addEventListener("pointerup", letGo);
  window.addEventListener("pointercancel", letGo);
  $("live-ghost").addEventListener("change", async () => {
    const name = $("live-ghost").value;
    try { const live = await api("PUT", `/api/sessions/${state.live.id}/ghost`, { profile: name || null }); clearErrors($("live-controls")); state.live.ghost = live.ghost; }
    catch (error) { clearErrors($("live-controls")); showError(error, $("live-controls"), $("live-error"), () => $("live-ghost")); }
  });
  $("live-go").onclick = () => command({ go: true });
  $("live-stop").onclick = () => command({ stop: true });
  $("live-reset").onclick = () => command({ reset: true });
  $("live-next").onclick = async () => {
    const answer = await command({ next: true });
    if (answer && answer.type === "ack") $("live-link").textContent = "The plan moves on to its next level…";
  };
  $("live-end").onclick = async () => {
    const live = state.live;
    $("live-end").disabled = true;
    try {
      await api("POST", `/api/sessions/${live.id}/end`);
      if (state.live === live) { sessionEnded(); $("live-ended").focus(); }
    } catch (error) {
      if (error.status === 404) { if (state.live === live) sessionEnded(); }  // it had ended already
      else $("live-error").textContent = error.message;
    } finally { $("live-end").disabled = false; }
  };

  // ------------------------------------------------------------ keep the watched session's layout as a level
  $("keep").addEventListener("submit", async (event) => {
    event.preventDefault();
    const form = $("keep"), name = $("keep-name").value.trim();
    clearErrors(form); $("keep-done").textContent = "";
    if (!state.live) return;
    if (!name) { fieldError($("keep-name"), "Give the level a name: lower-case letters, digits and dashes."); $("keep-name").focus(); return; }
    const replaces = state.levels.some((l) => !l.builtin && l.name === name);
    $("keep-go").disabled = true;
    try {
      const level = await api("POST", "/api/levels/keep", { session: state.live.id, name, title: $("keep-level-title").value.trim() });
      await reloadLevels();
      $("keep-done").textContent = `Kept as "${level.title || level.name}"${replaces ? ", in place of your level of that name" : ""}: it is in the level lists now.`;
    } catch (error) { showError(error, form, $("keep-error"), (field) => (/^level/.test(field) ? $("keep-name") : null)); }
    finally { $("keep-go").disabled = false; if (document.activeElement === document.body) $("keep-go").focus(); }
  });

  // ------------------------------------------------------------ compare two profiles side by side
  function compareLevels() {
    const chosen = $("compare-level").value;
    const own = state.live ? option(`session:${state.live.id}`, `this session's layout (#${state.live.id})`) : "";
    $("compare-level").innerHTML = own + levelOptions();
    if (state.live) $("compare-level").value = `session:${state.live.id}`;
    else if (chosen) $("compare-level").value = chosen;
  }

  const stars = (n) => `<span role="img" aria-label="${n} of 3 stars">${"★".repeat(n)}${"☆".repeat(3 - n)}</span>`;

  function drawCompared(view, side) {
    view.draw();
    const ctx = view.ctx, d = 7 * view.ratio;
    ctx.strokeStyle = "#b00020"; ctx.lineWidth = 3 * view.ratio;
    for (const [x, y] of side.bumps) {
      const [cx, cy] = view.px(x, y);
      ctx.beginPath(); ctx.moveTo(cx - d, cy - d); ctx.lineTo(cx + d, cy + d); ctx.moveTo(cx + d, cy - d); ctx.lineTo(cx - d, cy + d); ctx.stroke();
    }
  }

  function showComparison(data, what) {
    state.compare = data;
    $("compare-result").hidden = false;
    $("compare-of").textContent = `${what}, seed ${data.seed}: ${data.a.profile.name} (A) and ${data.b.profile.name} (B)`;  // visible first: the views size themselves from the canvas
    state.compareViews = [["a", "A"], ["b", "B"]].map(([key, label]) => {
      const side = data[key];
      // an arm level: the engine's arm geometry (data.arm), and each side's arm where its path ends
      const view = new Arena.View($(`compare-arena-${key}`), data.level, [], { arm: data.arm });
      const last = side.trajectory[side.trajectory.length - 1];
      view.trail = side.trajectory.map((row) => [row[1], row[2]]);
      const picked = new Set(side.collected || []);  // toys this side collected on its way: gone from its floor
      view.frame = { items: data.items.map((item) => ({ ...item, collected: picked.has(item.id) })), robot: { x: last[1], y: last[2], heading_deg: last[3] }, field: { u: [] } };
      if (side.arm) view.frame.arm = side.arm.end;  // {shoulder_deg, elbow_deg, elbow, hand}: without it, the start posture
      drawCompared(view, side);
      const time = side.time_to_target_s == null ? "goal not reached" : `time ${side.time_to_target_s.toFixed(2)} s`;
      $(`compare-outcome-${key}`).innerHTML = `<b>${label}: ${esc(side.profile.name)}</b> · <span class="outcome">${esc(side.outcome)}</span>
        · bumps <b class="bumps">${side.collisions}</b> · ${esc(time)} · path ${side.path_length_m.toFixed(2)} m · ${stars(side.stars)}`;
      return [view, side];
    });
    $("compare-picture").innerHTML = data.picture
      ? `<img alt="the comparison: each profile's path and its field's activation over time" src="data:image/png;base64,${data.picture}">` : "";
    $("compare-result").scrollIntoView({ block: "nearest" });
    if (document.activeElement === document.body || document.activeElement === $("compare-go")) $("compare-result").focus({ preventScroll: true });
  }
  // a result is of the inputs it was asked with: changing one takes it away
  for (const id of ["compare-level", "compare-a", "compare-b", "compare-seed"]) $(id).addEventListener("input", () => { $("compare-result").hidden = true; });

  // after the views' own resize handlers (which clear their canvases) have run
  window.addEventListener("resize", () => requestAnimationFrame(() => { for (const [view, side] of state.compareViews) drawCompared(view, side); }));

  $("compare").addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors($("compare"));
    if (unreadable([$("compare-seed")])) return;
    const where = $("compare-level").value;
    const seed = $("compare-seed").value;
    const body = { profile_a: $("compare-a").value, profile_b: $("compare-b").value, seed: seed === "" ? 0 : Number(seed) };
    if (where.startsWith("session:")) body.session = Number(where.slice(8)); else body.level = where;
    const what = $("compare-level").selectedOptions[0] ? $("compare-level").selectedOptions[0].textContent : where;
    $("compare-result").hidden = true;  // a result is only ever beside the inputs it is of
    $("compare-go").disabled = true; $("compare-go").textContent = "Comparing…";
    $("compare-busy").hidden = false; $("compare").setAttribute("aria-busy", "true");
    try { showComparison(await api("POST", "/api/compare", body), what); }
    catch (error) { showError(error, $("compare"), $("compare-error"), (field) => (field === "session" ? $("compare-level") : null)); }
    finally {
      $("compare-go").disabled = false; $("compare-go").textContent = "Compare";
      $("compare-busy").hidden = true; $("compare").removeAttribute("aria-busy");
    }
  });

  (function paint() { if (state.view) state.view.draw(); requestAnimationFrame(paint); })();
  start();
})();
