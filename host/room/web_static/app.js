// The live view: one server-sent event stream of state documents; the picture is fetched when
// the state names a new frame.  The token (if the page was opened with ?token=) goes with every
// request: in the query for the stream and the picture (they cannot set headers), in the
// Authorization header for commands.
"use strict";

const token = new URLSearchParams(location.search).get("token") || "";
const q = token ? "token=" + encodeURIComponent(token) : "";
const $ = (id) => document.getElementById(id);
const POSE_COLOURS = {
  "lying": "#3b82f6", "reclining": "#8b5cf6", "sitting_up": "#f59e0b",
  "sitting_leg_up": "#f97316", "sitting": "#ef4444", "in bed": "#1e3a8a", "out of bed": "#64748b",
  "unknown": "#334155", "no data": "#111827",
};
let frameShown = -1;
let frameLoading = false;
let timeline = {version: -1, entries: [], loading: false};

function text(id, s) { const e = $(id); if (e.textContent !== s) e.textContent = s; }

function clock(t) {
  return new Date(t * 1000).toLocaleTimeString([], {hour: "2-digit", minute: "2-digit",
                                                    second: "2-digit"});
}

function showFrame(seq) {
  if (seq < 0 || seq === frameShown || frameLoading) return;
  frameLoading = true;
  const img = new Image();
  img.onload = () => {
    frameLoading = false;
    frameShown = seq;
    $("view").src = img.src;
    $("view").dataset.frame = String(seq);
    $("view-none").hidden = true;
  };
  img.onerror = () => { frameLoading = false; };
  img.src = "frame.jpg?seq=" + seq + (q ? "&" + q : "");
}

function renderMission(m, path) {
  text("mission-state", m.state || "-");
  $("mission-state").dataset.state = m.state || "";
  text("mission-why", m.why && m.why !== "-" ? m.why : "");
  const more = [];
  if (m.target && m.target !== "-") more.push("to " + m.target);
  if (m.side && m.side !== "-") more.push(m.side + " side");
  if (m.path_id != null) more.push("path " + m.path_id + (path ? " (" + path.length + " points)" : ""));
  more.push((m.plans || 0) + " plans, " + (m.replans || 0) + " replans");
  text("mission-more", more.join(" · "));
}

function fetchTimeline(version) {
  // fetched only when it changed: a whole night of pose changes is too much for every update
  if (version === timeline.version || timeline.loading) return;
  timeline.loading = true;
  fetch("api/timeline" + (q ? "?" + q : "")).then((r) => r.json()).then((body) => {
    timeline = {version: version, entries: body.entries, loading: false};
  }).catch(() => { timeline.loading = false; });
}

function renderBed(bed, tl, now) {
  const known = bed.pose && bed.pose !== "unknown";
  text("bed-pose", bed.in_bed ? (known ? bed.pose : "in bed") : "not in bed");
  const more = [];
  if (bed.side && bed.side !== "-") more.push(bed.side + " side");
  if (bed.last_event) more.push("last: " + bed.last_event + " " + bed.last_event_ago_s + " s ago");
  text("bed-more", more.join(" · "));
  // the last hours, or since the first sample when the gateway has not run that long
  const entries = timeline.entries;
  const start = Math.max(now - tl.hours * 3600, entries.length ? entries[0][0] : now - 60);
  const span = Math.max(now - start, 1);
  const svg = $("bed-timeline");
  const rects = [];
  const seen = new Set();
  for (let i = 0; i < entries.length; i++) {
    const a = Math.max(entries[i][0], start);
    const b = i + 1 < entries.length ? entries[i + 1][0] : now;
    if (b <= start) continue;
    const label = entries[i][1];
    seen.add(label);
    const x = (a - start) / span * 1000, w = Math.max((b - a) / span * 1000, 0.5);
    rects.push('<rect x="' + x.toFixed(2) + '" y="0" width="' + w.toFixed(2) +
               '" height="60" fill="' + (POSE_COLOURS[label] || "#999") + '"><title>' + label +
               " from " + clock(entries[i][0]) + "</title></rect>");
  }
  svg.innerHTML = rects.join("");
  svg.dataset.poses = entries.map((e) => e[1]).join(",");
  const back = span >= 3600 ? (span / 3600).toFixed(1) + " h" :
    span >= 120 ? Math.round(span / 60) + " min" : Math.round(span) + " s";
  text("tl-start", back + " ago (" + clock(start) + ")");
  text("tl-end", "now (" + clock(now) + ")");
  $("tl-legend").innerHTML = [...seen].map((l) => '<li><i style="background:' +
    (POSE_COLOURS[l] || "#999") + '"></i>' + l + "</li>").join("");
}

function renderLinks(devices, radio, now) {
  const rows = Object.keys(devices).sort().map((name) => {
    const d = devices[name];
    const since = d.since ? " for " + Math.max(0, Math.round(now - d.since)) + " s" : "";
    const why = d.reason ? " · " + d.reason : "";
    return '<tr data-device="' + name + '" data-up="' + (d.connected ? "1" : "0") + '" class="' +
           (d.connected ? "up" : "down") + '"><td class="dot"><i></i></td><td class="name">' + name +
           "</td><td>" + (d.state || "") + since + why + "</td></tr>";
  });
  const body = $("links").tBodies[0];
  const html = rows.join("");
  if (body.innerHTML !== html) body.innerHTML = html;
  if (radio && radio.accepted !== undefined) {
    text("radio", "radio: " + radio.accepted + " accepted, " + (radio.lost || 0) + " lost, " +
         (radio.forged || 0) + " forged, " + (radio.replayed || 0) + " replayed; robot " +
         (radio.peer || "?"));
  }
}

function renderDecisions(ds) {
  const html = ds.slice().reverse().map((d) => '<li class="' + d.level +
    (d.event === "alert" || d.event === "alert_cleared" ? " " + d.event : "") + '"><span class="t">' +
    clock(d.t) + "</span><b>" + d.event + (d.fields && d.fields.title ? ": " +
    escapeHtml(d.fields.title) : "") + "</b> " + escapeHtml(d.reason || "") + "</li>").join("");
  if ($("decisions").innerHTML !== html) $("decisions").innerHTML = html;
}

function ago(s) {
  s = Math.max(0, Math.round(s));
  return s >= 3600 ? Math.floor(s / 3600) + " h " + Math.round(s % 3600 / 60) + " min" :
    s >= 120 ? Math.round(s / 60) + " min" : s + " s";
}

function renderAlerts(al, now) {
  // the alerts raised now, oldest first, with since when and why; cleared ones leave the list
  const box = $("alerts");
  const active = al && al.configured ? al.active : [];
  box.dataset.state = !al || !al.configured ? "off" : active.length ? "raised" : "clear";
  box.dataset.active = active.map((a) => a.alert).join(",");
  const html = active.map((a) => '<li role="alert" data-alert="' + escapeHtml(a.alert) +
    '"><span class="title">' + escapeHtml(a.title) + '</span><span class="why">' +
    escapeHtml(a.reason) + '</span><span class="since">since ' + clock(a.since) + " (" +
    ago(now - a.since) + " ago)</span></li>").join("");
  if ($("alerts-active").innerHTML !== html) $("alerts-active").innerHTML = html;
  $("alerts-none").hidden = active.length > 0;
  text("alerts-none", !al || !al.configured ?
    "Alerts are not configured here (add [alerts] to the room gateway's config)." :
    "No alerts.");
  const history = al && al.history ? al.history : [];
  $("alerts-history").hidden = history.length === 0;
  const past = history.slice().reverse().map((h) => '<li class="' +
    (h.raised ? "raised" : "cleared") + '"><span class="t">' + clock(h.t) + "</span> <b>" +
    escapeHtml(h.title) + (h.raised ? " raised" : " cleared") + "</b>: " +
    escapeHtml(h.reason) + (h.raised || h.lasted_s == null ? "" : " (after " +
    ago(h.lasted_s) + ")") + "</li>").join("");
  const list = $("alerts-history").querySelector("ol");
  if (list.innerHTML !== past) list.innerHTML = past;
  const first = active.length ? "⚠ " + active[0].title + (active.length > 1 ? " +" +
    (active.length - 1) : "") + " · " : "";
  if (document.title !== first + "Nightstand: the room") document.title = first + "Nightstand: the room";
}

function escapeHtml(s) {
  return String(s).replace(/[&<>"]/g, (c) => ({"&": "&amp;", "<": "&lt;", ">": "&gt;",
                                               '"': "&quot;"})[c]);
}

function render(s) {
  renderMission(s.mission || {}, s.path);
  fetchTimeline(s.timeline.version);
  renderBed(s.bed || {}, s.timeline, s.now);
  renderLinks(s.devices || {}, s.radio, s.now);
  renderDecisions(s.decisions || []);
  renderAlerts(s.alerts, s.now);
  const r = s.robot;
  text("robot", r ? "robot at (" + r.x.toFixed(2) + ", " + r.y.toFixed(2) + ") m, " +
       r.theta_deg.toFixed(0) + "°, " + (r.fresh ? "seen " + r.age_s.toFixed(1) + " s ago" :
       "not seen for " + r.age_s.toFixed(0) + " s") : "the robot has not been seen");
  $("commands").hidden = !s.commands;
  $("commands-off").hidden = !!s.commands;
  showFrame(s.frame);
  document.body.dataset.updated = String(s.now);
}

async function command(what) {
  const out = $("command-outcome");
  out.textContent = "asking…";
  try {
    const r = await fetch("api/" + what, {method: "POST",
                                          headers: {"Authorization": "Bearer " + token}});
    const body = await r.json();
    out.textContent = body.outcome || body.error || ("HTTP " + r.status);
  } catch (e) {
    out.textContent = "not sent: " + e;
  }
}

$("btn-call").onclick = () => command("call");
$("btn-home").onclick = () => command("home");

const events = new EventSource("events" + (q ? "?" + q : ""));
events.addEventListener("state", (e) => {
  text("link", "live");
  $("link").className = "pill on";
  render(JSON.parse(e.data));
});
events.onerror = () => {
  text("link", "reconnecting");
  $("link").className = "pill off";
};
