// The stage page: state arrives over one WebSocket (JSON text), the face as JPEG (binary messages).
"use strict";
const $ = (id) => document.getElementById(id);
let ws = null, last = null, library = {aus: {}}, tab = "AU", dragging = null, editing = null, faceUrl = null;
const fmt = (v) => (v === null || v === undefined) ? "–" : Number(v).toFixed(2);
const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;"}[c]));

function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  ws = new WebSocket(`${proto}//${location.host}/ws${location.search}`);
  ws.binaryType = "blob";
  ws.onmessage = (m) => {
    if (typeof m.data !== "string") return showFace(m.data);
    const msg = JSON.parse(m.data);
    if (msg.type === "status") { msg.library = library.aus; last = msg; later(msg); }
    else if (msg.type === "library") { library = msg; $("edit-au").innerHTML = ""; }
    else if (msg.type === "au" || msg.type === "saved") openEditor(msg);
    else if (msg.type === "error") say(msg.message);
  };
  ws.onclose = () => { $("stats").textContent = "disconnected; reconnecting..."; setTimeout(connect, 1000); };
}
function send(obj) { if (ws && ws.readyState === 1) ws.send(JSON.stringify(obj)); }
function say(text) { const d = document.createElement("div"); d.textContent = text; $("messages").prepend(d); }
// The state that comes just before a picture is drawn with it: one browser frame for both, not two
// (the browser may share the show's machine; every frame it draws costs the show CPU).
let pending = null, pendingTimer = null;
function later(msg) {
  pending = msg;
  if (!pendingTimer) pendingTimer = setTimeout(flush, 80);
}
function flush() {
  clearTimeout(pendingTimer); pendingTimer = null;
  if (pending) { const msg = pending; pending = null; render(msg); }
}
function showFace(blob) {
  const url = URL.createObjectURL(blob), next = new Image();
  next.src = url;
  next.decode().catch(() => null).then(() => {
    $("face").src = url;  // already decoded: it shows in the same frame as the state
    flush();
    if (faceUrl) URL.revokeObjectURL(faceUrl);
    faceUrl = url;
  });
}
function bar() {
  return `<div class="bar"><div class="fill"></div><div class="in" hidden></div>` +
    `<div class="ghost" title="fader not picked up yet" hidden></div></div>`;
}
function html(id, text) { const el = $(id); if (el._html !== text) { el._html = text; el.innerHTML = text; } }
function light(id, on, text) {
  const el = $(id);
  if (el.classList.contains("on") !== !!on) el.classList.toggle("on", !!on);
  if (el.textContent !== text) el.textContent = text;
}
function text(id, value) { const el = $(id); if (el.textContent !== value) el.textContent = value; }

function render(s) {
  const st = s.stats || {};
  text("stats", `${fmt(st.fps)} fps | latency p50 ${fmt(st.latency_p50_ms)} ms p99 ${fmt(st.latency_p99_ms)} ms | ` +
    `dropped ${(st.frames_skipped || 0) + (st.frames_superseded || 0)} | ${s.pages} page(s)`);
  light("rec", s.rec, s.rec ? "● REC" : "REC");
  if ($("recbtn").classList.contains("on") !== !!s.rec) $("recbtn").classList.toggle("on", !!s.rec);
  text("take", s.take ? `take: ${s.take}` : "not recorded yet");
  light("layers", s.layers.length, "layer: " + (s.layers.join(", ") || "none"));
  const emo = Object.entries(s.emotions).filter(([, v]) => v > 0.001).map(([k, v]) => `${k} ${fmt(v)}`);
  light("emotion", emo.length, "emotion: " + (emo.join(", ") || "none"));
  const armed = s.armed.filter(Boolean).length;
  light("armed", armed, s.armed.length ? `armed: ${armed}/${s.armed.length}` : "armed: no actuators");
  html("devices", Object.entries(s.devices).map(([alias, d]) =>
    `<div class="dev ${esc(d.state)}" data-alias="${esc(alias)}"><b>${esc(alias)}</b> ${esc(d.spec)}: ` +
    `<span class="state">${esc(d.state)}</span>, ${d.events} events` +
    (d.detail ? ` <div class="${d.state === "connected" ? "small" : "why"}">${esc(d.detail)}</div>` : "") + "</div>").join("")
    || "<div class='small'>no devices</div>");
  if (s.messages && s.messages.length) html("messages", s.messages.slice().reverse().map((m) => `<div>${esc(m)}</div>`).join(""));
  const hw = s.bindings.filter((b) => b.device !== s.stage_device);
  rows("strips", hw.map((b) => b.control + "|" + b.active), () => hw.map((b) =>
    `<div class="strip ${b.active ? "" : "inactive"}" data-control="${esc(b.control)}">` +
    `<span class="name" title="${esc(b.control)}">${esc(b.control)}${b.layer ? " [" + esc(b.layer) + "]" : ""}</span>` +
    `<span class="name">&#8594; ${esc(b.target)}</span>${bar()}<span class="num"></span></div>`).join("")
    || "<div class='small'>no hardware bindings</div>", hw.map((b) => [b.level, b.input, b.ghost, b.output]));
  const auList = Object.entries(s.aus), muscles = Object.entries(s.muscles).concat([["jaw", s.jaw]]);
  rows("aumeters", auList.map(([k]) => k), () => auList.map(([k]) => meter(/^\d/.test(k) ? "AU" + k : k)).join(""),
    auList.map(([, v]) => [v, null, null, v]));
  rows("musclemeters", muscles.map(([k]) => k), () => muscles.map(([k]) => meter(k)).join(""),
    muscles.map(([k, v]) => [v / (k === "jaw" ? 4 : 2), null, null, v]));
  text("learnhint", s.learning ? `learning ${s.learning}: move a control` : "");
  renderSliders(s);
  const sel = $("edit-au");
  const aus = Object.keys(s.library);
  if (sel.options.length !== aus.length) sel.innerHTML = aus.map((n) => `<option value="${n}">AU${n} ${esc(s.library[n].name)}</option>`).join("");
}
function meter(name) {
  return `<div class="meter"><span class="name">${esc(name)}</span>${bar()}<span class="num"></span></div>`;
}
// A list of bars: built once per set of names, then only their widths and numbers change (cheap for the browser).
// Only what changed is written: an unchanged bar costs the browser no style, layout or paint work.
function rows(id, names, build, values) {
  const box = $(id), key = names.join("\n");
  if (box._key !== key) {
    box._key = key; box.innerHTML = build();
    box._rows = [...box.children].map((row) => ({fill: row.querySelector(".fill"), tick: row.querySelector(".in"),
      ghost: row.querySelector(".ghost"), num: row.querySelector(".num"), last: []}));
  }
  const pct = (x) => (Math.round(Math.max(0, Math.min(1, x || 0)) * 1000) / 10) + "%";
  values.forEach(([level, input, ghost, number], i) => {
    const row = box._rows[i]; if (!row || !row.fill) return;
    const now = [pct(level), input === null || input === undefined ? null : pct(input),
      ghost === null || ghost === undefined ? null : pct(ghost), fmt(number)];
    const was = row.last;
    if (now[0] !== was[0]) row.fill.style.width = now[0];
    if (now[1] !== was[1]) { row.tick.hidden = now[1] === null; if (now[1] !== null) row.tick.style.left = now[1]; }
    if (now[2] !== was[2]) { row.ghost.hidden = now[2] === null; if (now[2] !== null) row.ghost.style.left = now[2]; }
    if (now[3] !== was[3]) row.num.textContent = now[3];
    row.last = now;
  });
}

function stageSliders(s) {
  return s.bindings.filter((b) => b.device === s.stage_device && !b.target.startsWith("action:"));
}
function renderSliders(s) {
  if (tab === "editor") return renderEditorSliders(s);
  const box = $("sliders");
  const want = stageSliders(s).filter((b) => tab === "muscle" ? (b.target.startsWith("muscle:") || b.target === "jaw")
    : b.target.startsWith(tab === "AU" ? "AU" : "emotion:") || (tab === "AU" && /^[LR]\d/.test(b.target)));
  const key = want.map((b) => b.id).join("|");
  showRows(box, key, want, s);
}
function showRows(box, key, want, s) {
  // rebuild the rows only when the set of sliders changed; otherwise just update their values
  if (box.dataset.key !== key) {
    box.dataset.key = key;
    box.innerHTML = want.map((b) => sliderRow(b, s)).join("");
    box.querySelectorAll("input").forEach(hook);
    box.querySelectorAll("button.learn").forEach((btn) => btn.onclick = () => send({type: "learn", target: btn.dataset.target}));
  }
  updateRows(box, s);
}
function sliderRow(b, s) {
  const name = b.target.startsWith("AU") && s.library[b.target.slice(2)] ? `${b.target} ${s.library[b.target.slice(2)].name}` : b.target;
  return `<div class="slider" data-id="${esc(b.id)}"><span class="name" title="${esc(b.control)}">${esc(name)}</span>` +
    `<input type="range" min="0" max="1" step="0.001" value="${b.input ?? 0}" data-control="${esc(b.id)}">` +
    `<span class="num">${fmt(b.output)}</span><button class="learn" data-target="${esc(b.target)}" title="learn: click, then move a fader">learn</button></div>`;
}
function hook(input) {
  input.addEventListener("pointerdown", () => dragging = input.dataset.control);
  input.addEventListener("pointerup", () => dragging = null);
  input.addEventListener("input", () => send({type: "set", control: input.dataset.control, value: Number(input.value)}));
}
function updateRows(box, s) {
  const byId = Object.fromEntries(stageSliders(s).map((b) => [b.id, b]));
  box.querySelectorAll(".slider").forEach((row) => {
    const b = byId[row.dataset.id]; if (!b) return;
    const num = row.querySelector(".num"), text = fmt(b.output);
    if (num.textContent !== text) num.textContent = text;
    if (row.classList.contains("learning") !== (s.learning === b.target)) row.classList.toggle("learning");
    const input = row.querySelector("input");
    if (dragging !== b.id && b.input !== null && document.activeElement !== input && Number(input.value) !== b.input)
      input.value = b.input;
  });
}

// --- the AU editor: the AU's muscles and the jaw as sliders; save stores the face as that AU ---
function openEditor(msg) {
  editing = msg;
  if (msg.type === "saved") say(`saved AU ${msg.au} to ${msg.path}`);
  $("edit-save").disabled = $("edit-revert").disabled = false;
  $("edit-info").textContent = `AU${msg.au} ${msg.name}: move its muscles and the jaw, then save (or revert).`;
  if (!last) return;
  const sliders = stageSliders(last);
  for (const b of sliders) if ((b.input || 0) > 0 && !b.target.startsWith("muscle:") && b.target !== "jaw") send({type: "set", control: b.id, value: 0});
  for (const b of sliders.filter((b) => b.target.startsWith("muscle:") || b.target === "jaw")) {
    const name = b.target === "jaw" ? null : b.target.slice(7);
    const v = name === null ? msg.jaw : (msg.muscles[name] || 0);
    send({type: "set", control: b.id, value: Math.max(0, Math.min(1, (v - b.range[0]) / (b.range[1] - b.range[0])))});
  }
  $("edit-sliders").dataset.key = "";
}
function renderEditorSliders(s) {
  const box = $("edit-sliders");
  if (!editing) return;
  const used = new Set(Object.keys(editing.muscles));
  const want = stageSliders(s).filter((b) => b.target === "jaw" || b.target.startsWith("muscle:"))
    .sort((a, b) => used.has(b.target.slice(7)) - used.has(a.target.slice(7)));
  const key = editing.au + ":" + want.map((b) => b.id).join("|");
  showRows(box, key, want, s);
}

document.querySelectorAll(".tabs button").forEach((btn) => btn.onclick = () => {
  tab = btn.dataset.tab;
  document.querySelectorAll(".tabs button").forEach((b) => b.classList.toggle("on", b === btn));
  $("sliders").hidden = tab === "editor"; $("editor").hidden = tab !== "editor";
  $("sliders").dataset.key = "";
  if (last) render(last);
});
for (const id of ["recbtn", "resetbtn"]) {
  const control = $(id).dataset.control;
  $(id).onclick = () => { send({type: "set", control, value: 1}); send({type: "set", control, value: 0}); };
}
$("edit-open").onclick = () => send({type: "edit", au: Number($("edit-au").value)});
$("edit-save").onclick = () => editing && send({type: "save", au: editing.au});
$("edit-revert").onclick = () => editing && openEditor({...editing, type: "au"});
connect();
