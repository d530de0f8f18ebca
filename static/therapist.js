// The therapist's page: children, sessions, a live view with the profile changed while it runs.
"use strict";

(() => {
  const $ = (id) => document.getElementById(id);
  const state = { me: null, live: null, link: null, view: null, frame: null, profiles: [] };
  window.bindbot = state;

  async function api(method, path, body) {
    const response = await fetch(path, { method, headers: body ? { "Content-Type": "application/json" } : {}, body: body ? JSON.stringify(body) : undefined });
    const data = response.headers.get("content-type")?.includes("json") ? await response.json() : null;
    if (!response.ok) throw new Error((data && (data.error || data.detail)) || response.statusText);
    return data;
  }
  const esc = (s) => String(s ?? "").replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c]));
  const option = (value, label) => `<option value="${esc(value)}">${esc(label || value)}</option>`;

  async function start() {
    try { state.me = await api("GET", "/api/me"); } catch { state.me = null; }
    $("login-box").hidden = !!state.me;
    $("app").hidden = !state.me;
    if (!state.me) { $("username").focus(); return; }
    $("who").innerHTML = `${esc(state.me.username)} <button id="logout">Log out</button>`;
    $("logout").onclick = async () => { await api("POST", "/api/logout"); location.reload(); };
    const [levels, profiles] = await Promise.all([api("GET", "/api/levels"), api("GET", "/api/profiles")]);
    state.profiles = [...profiles.builtin, ...profiles.custom];
    $("start-level").innerHTML = [...levels.builtin, ...levels.custom].map((l) => option(l.name, l.title || l.name)).join("");
    const profileOptions = state.profiles.map((p) => option(p.name, p.name)).join("");
    $("start-profile").innerHTML = profileOptions;
    $("live-profile-select").innerHTML = profileOptions;
    $("start-ghost").innerHTML = option("", "(nothing)") + profileOptions;
    $("live-ghost").innerHTML = option("", "(none)") + profileOptions;
    await Promise.all([loadChildren(), loadHistory()]);
  }

  $("login").addEventListener("submit", async (event) => {
    event.preventDefault();
    try { await api("POST", "/api/login", { username: $("username").value, password: $("password").value }); $("login-error").textContent = ""; start(); }
    catch (error) { $("login-error").textContent = error.message; }
  });

  async function loadChildren() {
    const children = await api("GET", "/api/children");
    $("children").innerHTML = children.map((c) => `<tr><td>${esc(c.code)}</td><td>${esc(c.nickname)}</td><td>${c.sessions}</td>
      <td><button data-progress="${esc(c.code)}">Progress</button> <a href="/api/children/${encodeURIComponent(c.code)}/export">Export</a>
      <button data-delete="${esc(c.code)}">Delete</button></td></tr>`).join("");
    $("start-child").innerHTML = option("", "(none)") + children.map((c) => option(c.code, `${c.code} ${c.nickname}`)).join("");
    $("children").querySelectorAll("[data-progress]").forEach((b) => { b.onclick = () => { $("picture").innerHTML = `<img alt="progress of ${esc(b.dataset.progress)}" src="/api/children/${encodeURIComponent(b.dataset.progress)}/progress.png?${Date.now()}">`; }; });
    $("children").querySelectorAll("[data-delete]").forEach((b) => { b.onclick = async () => {
      if (!confirm(`Delete ${b.dataset.delete} and all their sessions?`)) return;
      await api("DELETE", `/api/children/${encodeURIComponent(b.dataset.delete)}`); loadChildren(); loadHistory(); }; });
  }

  async function loadHistory() {
    const sessions = await api("GET", "/api/sessions");
    $("history").innerHTML = sessions.map((s) => `<tr><td>${s.id}</td><td>${esc(s.child)}</td><td>${esc(s.level)}</td><td>${esc(s.profile)}</td>
      <td>${esc(s.state)}</td><td>${s.stars ?? ""}</td><td>${s.collisions ?? ""}</td>
      <td>${s.live ? `<button data-watch="${s.id}">Watch</button>` : ""} <button data-picture="${s.id}">Summary</button></td></tr>`).join("");
    $("history").querySelectorAll("[data-picture]").forEach((b) => { b.onclick = () => { $("picture").innerHTML = `<img alt="summary of session ${b.dataset.picture}" src="/api/sessions/${b.dataset.picture}/summary.png?${Date.now()}">`; }; });
    $("history").querySelectorAll("[data-watch]").forEach((b) => { b.onclick = () => { const s = sessions.find((x) => String(x.id) === b.dataset.watch); watch(s.live); }; });
  }

  $("add-child").addEventListener("submit", async (event) => {
    event.preventDefault();
    try { await api("POST", "/api/children", { code: $("child-code").value, nickname: $("child-nickname").value }); $("child-error").textContent = ""; $("child-code").value = ""; $("child-nickname").value = ""; loadChildren(); }
    catch (error) { $("child-error").textContent = error.message; }
  });

  $("start").addEventListener("submit", async (event) => {
    event.preventDefault();
    const body = { level: $("start-level").value, profile: $("start-profile").value, seed: Number($("start-seed").value) };
    if ($("start-child").value) body.child = $("start-child").value;
    if ($("start-ghost").value) body.ghost = $("start-ghost").value;
    try { const live = await api("POST", "/api/sessions", body); $("start-error").textContent = ""; watch(live); loadHistory(); loadChildren(); }
    catch (error) { $("start-error").textContent = error.message; }
  });

  async function watch(live) {
    if (state.link) state.link.close();
    state.live = live;
    $("live").hidden = false;
    $("live-id").textContent = live.id;
    const url = `${location.origin}${live.play_url}`;
    $("play-link").href = url; $("play-link").textContent = `${url}  (code ${live.code})`;
    $("viser-link").hidden = !live.viser_url;
    if (live.viser_url) $("viser-link").href = live.viser_url;
    $("live-events").innerHTML = "";
    const proto = location.protocol === "https:" ? "wss" : "ws";
    state.link = Arena.stream(`${proto}://${location.host}/ws/sessions/${live.id}`, {
      hello(hello) {
        state.view = new Arena.View($("live-arena"), hello.level, hello.field_angles_deg);
        setSliders(hello.profile);
        $("live-profile-select").value = hello.profile.name;
      },
      frame(frame) {
        if (!state.view) return;
        state.view.push(frame); state.frame = frame;
        $("live-state").textContent = frame.state; $("live-profile").textContent = frame.profile;
        $("live-stars").textContent = frame.score.stars; $("live-bumps").textContent = frame.bumps;
        for (const e of frame.events) {
          if (e.type === "profile_changed") setSliders(e.settings);
          const li = document.createElement("li"); li.textContent = `${e.t.toFixed(2)} s ${e.type}${e.profile ? " " + e.profile : ""}`;
          $("live-events").prepend(li);
        }
      },
      closed() { $("live-state").textContent = "ended"; loadHistory(); },
    });
  }

  function setSliders(profile) {
    for (const [id, key] of [["vd", "visual_delay_s"], ["pd", "proprio_delay_s"], ["win", "window_s"]]) {
      $(id).value = profile[key]; $(`${id}-out`).textContent = profile[key];
    }
  }

  async function command(cmd) {
    if (!state.link) return;
    const answer = await state.link.send(cmd);
    $("live-error").textContent = answer.type === "error" ? answer.error : answer.type === "refused" ? answer.reason : "";
  }

  $("live-profile-select").addEventListener("change", () => command({ profile: $("live-profile-select").value in { typical: 1, "visual-delayed": 1, "proprio-delayed": 1 } ? $("live-profile-select").value : state.profiles.find((p) => p.name === $("live-profile-select").value) }));
  for (const [id, key] of [["vd", "visual_delay_s"], ["pd", "proprio_delay_s"], ["win", "window_s"]]) {
    $(id).addEventListener("input", () => { $(`${id}-out`).textContent = $(id).value; });
    $(id).addEventListener("change", () => command({ tune: { [key]: Number($(id).value) } }));
  }
  $("live-ghost").addEventListener("change", async () => {
    const name = $("live-ghost").value;
    try { await api("PUT", `/api/sessions/${state.live.id}/ghost`, { profile: name || null }); } catch (error) { $("live-error").textContent = error.message; }
  });
  $("live-go").onclick = () => command({ go: true });
  $("live-stop").onclick = () => command({ stop: true });
  $("live-reset").onclick = () => command({ reset: true });
  $("live-end").onclick = async () => { await api("POST", `/api/sessions/${state.live.id}/end`); loadHistory(); };

  (function paint() { if (state.view) state.view.draw(); requestAnimationFrame(paint); })();
  start();
})();
