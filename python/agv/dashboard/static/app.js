// The dashboard's client: polls /api/state, shows the newest camera frame, draws the plot and
// the map (cell frame as the remote camera sees it: x right, y down, z into the floor), sends
// the operator's commands.
"use strict";

const POLL_MS = 250;
const FRAME_MS = 70; // at most ~14 frames per second
const PLOT_WINDOW_S = 20;
const $ = (id) => document.getElementById(id);
let sampleSeq = 0;
let samples = [];
let remoteSeq = 0;
let frameSeqPublished = 0;
let frameSeqShown = 0;
let mapData = null;
let pathCount = 0;
let pathPoints = [];
let tuningVersion = -1;
let lastState = null;

async function postJson(url, body) {
  const response = await fetch(url, { method: "POST", headers: { "Content-Type": "application/json" },
                                      body: JSON.stringify(body) });
  return response.json();
}

function num(v, digits = 1) {
  return typeof v === "number" ? v.toFixed(digits) : "-";
}

function fit(canvas, aspect) {
  // draw at the size shown (crisp lines and text at any window width)
  const w = Math.max(200, Math.round(canvas.clientWidth));
  const h = Math.round(w * aspect);
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
}

function drawPlot() {
  const canvas = $("plot");
  fit(canvas, 0.68);
  const g = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height, left = 34, bottom = 22;
  g.clearRect(0, 0, w, h);
  const tEnd = samples.length ? samples[samples.length - 1][0] : PLOT_WINDOW_S;
  const x = (t) => left + (w - left - 6) * (1 - (tEnd - t) / PLOT_WINDOW_S);
  const y = (v) => 8 + (h - bottom - 16) * (0.5 - 0.5 * Math.max(-1, Math.min(1, v)));
  g.font = "11px system-ui"; g.fillStyle = "#666"; g.lineWidth = 1;
  [-1, -0.5, 0, 0.5, 1].forEach((v) => {
    g.strokeStyle = v === 0 ? "#999" : "#e3e3e3";
    g.beginPath(); g.moveTo(left, y(v)); g.lineTo(w - 6, y(v)); g.stroke();
    g.fillText(v.toFixed(1), 2, y(v) + 4);
  });
  for (let t = Math.ceil(tEnd - PLOT_WINDOW_S); t <= tEnd; t += 1) {
    if (t % 5 !== 0 || t < 0) continue;
    g.strokeStyle = "#eee"; g.beginPath(); g.moveTo(x(t), 8); g.lineTo(x(t), h - bottom); g.stroke();
    g.fillText(`${t} s`, x(t) - 10, h - 5);
  }
  // left under right (they often agree): left wide and pale, right narrow on top
  [["#d32f2f", 1, 2], ["#90caf9", 2, 5], ["#388e3c", 3, 1.5]].forEach(([color, col, width]) => {
    g.strokeStyle = color; g.lineWidth = width; g.beginPath();
    let drawing = false;
    samples.forEach((s) => {
      if (s[col] === null) { drawing = false; return; }
      if (drawing) g.lineTo(x(s[0]), y(s[col])); else g.moveTo(x(s[0]), y(s[col]));
      drawing = true;
    });
    g.stroke();
  });
}

function mapTransform(canvas) {
  const b = mapData.bounds_mm; // [xmin, ymin, xmax, ymax]
  const s = Math.min(canvas.width / (b[2] - b[0]), canvas.height / (b[3] - b[1]));
  const ox = (canvas.width - (b[2] - b[0]) * s) / 2, oy = (canvas.height - (b[3] - b[1]) * s) / 2;
  // +x to the right, +y downward (away from the paths, toward the far marker row): z into the floor
  return { s, px: (p) => [ox + (p[0] - b[0]) * s, oy + (p[1] - b[1]) * s] };
}

function polyline(g, px, points) {
  g.beginPath();
  points.forEach((p, i) => (i ? g.lineTo(...px(p)) : g.moveTo(...px(p))));
  g.stroke();
}

function drawMarker(g, q, r) {
  // a cross-hair disc: black and white quadrants
  for (let i = 0; i < 4; i += 1) {
    g.fillStyle = i % 2 ? "#fff" : "#111";
    g.beginPath(); g.moveTo(q[0], q[1]); g.arc(q[0], q[1], r, (i * Math.PI) / 2, ((i + 1) * Math.PI) / 2);
    g.fill();
  }
  g.strokeStyle = "#111"; g.lineWidth = 1; g.beginPath(); g.arc(q[0], q[1], r, 0, 2 * Math.PI); g.stroke();
}

function drawCell(g, t) {
  g.font = "bold 15px system-ui";
  mapData.destinations.forEach((d) => {
    const a = t.px([d.x_min_mm, d.y_min_mm]);
    const size = [(d.x_max_mm - d.x_min_mm) * t.s, (d.y_max_mm - d.y_min_mm) * t.s];
    g.fillStyle = "#f1f8e9"; g.fillRect(a[0], a[1], size[0], size[1]);
    g.strokeStyle = "#9e9e9e"; g.lineWidth = 1; g.strokeRect(a[0], a[1], size[0], size[1]);
    g.fillStyle = "#7cb342"; g.fillText(`D${d.id}`, a[0] + size[0] / 2 - 10, a[1] + size[1] / 2 + 5);
  });
  g.strokeStyle = "#222"; g.lineWidth = Math.max(2, mapData.tape_width_mm * t.s); g.lineCap = "round";
  mapData.paths.forEach((line) => polyline(g, t.px, line));
  mapData.markers.forEach((m, i) => {
    const q = t.px(m);
    drawMarker(g, q, Math.max(4, (mapData.marker_diameter_mm / 2) * t.s));
    g.fillStyle = "#555"; g.font = "11px system-ui"; g.fillText(`M${i}`, q[0] + 8, q[1] - 6);
  });
  const src = t.px(mapData.source);
  g.fillStyle = "#1565c0"; g.font = "bold 13px system-ui"; g.fillText("source", src[0] - 8, src[1] - 14);
  // the frame's axes at M0
  const o = t.px([0, 0]);
  g.strokeStyle = "#1565c0"; g.fillStyle = "#1565c0"; g.lineWidth = 1.5; g.font = "12px system-ui";
  g.beginPath(); g.moveTo(o[0] - 40, o[1] - 40); g.lineTo(o[0] + 10, o[1] - 40); g.stroke();
  g.fillText("x", o[0] + 13, o[1] - 36);
  g.beginPath(); g.moveTo(o[0] - 40, o[1] - 40); g.lineTo(o[0] - 40, o[1] + 10); g.stroke();
  g.fillText("y", o[0] - 44, o[1] + 24);
}

function drawJobPoints(g, t, job) {
  const circle = (p, r, color, dash) => {
    if (!p) return;
    const q = t.px(p);
    g.setLineDash(dash); g.strokeStyle = color; g.lineWidth = 2;
    g.beginPath(); g.arc(q[0], q[1], Math.max(3, r * t.s), 0, 2 * Math.PI); g.stroke();
    g.setLineDash([]); g.fillStyle = color; g.beginPath(); g.arc(q[0], q[1], 3, 0, 2 * Math.PI); g.fill();
  };
  circle(job.truth_drop_point_mm, job.truth_radius_mm || 0, "#9e9e9e", [4, 3]);
  circle(job.drop_point_mm, job.radius_mm || 0, "#2e7d32", []);
}

function drawRobot(g, t, pose, color, solid) {
  const q = t.px([pose.x_mm, pose.y_mm]);
  const c = Math.cos(pose.heading_rad), s = Math.sin(pose.heading_rad), r = 11;
  g.beginPath();
  g.moveTo(q[0] + r * 1.5 * c, q[1] + r * 1.5 * s);
  g.lineTo(q[0] - r * c + r * s, q[1] - r * s - r * c);
  g.lineTo(q[0] - r * c - r * s, q[1] - r * s + r * c);
  g.closePath();
  g.lineWidth = 2; g.strokeStyle = color;
  if (solid) { g.fillStyle = color; g.fill(); } else { g.stroke(); }
}

function drawMap(st) {
  const canvas = $("map");
  fit(canvas, 0.58);
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, canvas.width, canvas.height);
  if (!mapData) return;
  const t = mapTransform(canvas);
  drawCell(g, t);
  drawJobPoints(g, t, st.job || {});
  if (pathPoints.length > 1) {
    g.strokeStyle = "#ff9800"; g.lineWidth = 2; g.lineCap = "round"; polyline(g, t.px, pathPoints);
  }
  if (st.estimate) drawRobot(g, t, st.estimate, "#7e57c2", false);
  if (st.pose) drawRobot(g, t, st.pose, "#e91e63", true);
  g.fillStyle = "#666"; g.font = "12px system-ui";
  g.fillText("cell frame as the remote camera sees it (mm)", 8, canvas.height - 8);
}

function showTuning(tuning) {
  if (tuning.version === tuningVersion) return;
  tuningVersion = tuning.version;
  document.querySelectorAll("#tuning input").forEach((input) => {
    if (document.activeElement === input) return;
    input.value = tuning[input.name];
    input.nextElementSibling.textContent = Number(tuning[input.name]).toFixed(2);
  });
}

const FLAGS = [["path_found", "path"], ["left_exit", "left exit"], ["right_exit", "right exit"],
               ["far_exit", "far exit"], ["end_ahead", "end ahead"], ["terminal", "terminal"]];

function showObservation(st) {
  const obs = st.observation || {};
  $("flags").replaceChildren(...FLAGS.map(([key, label]) => {
    const span = document.createElement("span");
    span.textContent = label;
    span.className = obs[key] ? "on" : "";
    return span;
  }), Object.assign(document.createElement("span"), { textContent: `junction: ${obs.junction || "-"}` }));
  $("v-error").textContent = num(obs.error, 3);
  $("v-left").textContent = num(st.wheels.left, 2);
  $("v-right").textContent = num(st.wheels.right, 2);
}

const JOB_ROWS = [["number", "job"], ["destination", "destination (edge)"],
                  ["drop_point_mm", "drop point mm"], ["radius_mm", "radius mm"],
                  ["confidence", "confidence"], ["truth_destination", "true destination"],
                  ["truth_drop_point_mm", "true drop point mm"], ["outcome", "outcome"]];

function showJob(job) {
  $("job").replaceChildren(...JOB_ROWS.filter(([key]) => job[key] !== undefined).map(([key, label]) => {
    const tr = document.createElement("tr");
    const v = job[key];
    tr.append(Object.assign(document.createElement("th"), { textContent: label }),
              Object.assign(document.createElement("td"), {
                textContent: Array.isArray(v) ? `(${v.map((c) => c.toFixed(1)).join(", ")})` : String(v) }));
    return tr;
  }));
}

function showEvents(events) {
  $("events").replaceChildren(...events.slice().reverse().map((e) => {
    const li = document.createElement("li");
    const what = e.state === "note" ? e.reason : `${e.state}: ${e.reason}`;
    li.textContent = `${e.t_s.toFixed(1).padStart(6)} s  ${what}`;
    if (e.state === "note") li.className = "note";
    return li;
  }));
}

function showResults(rows) {
  $("results-count").textContent = rows.length ? `(${rows.filter((r) => r.delivered).length} of ` +
    `${rows.length} delivered)` : "(none finished yet)";
  $("results").tBodies[0].replaceChildren(...rows.map((r) => {
    const tr = document.createElement("tr");
    tr.className = r.delivered ? "delivered" : "failed";
    tr.dataset.job = String(r.number);
    const point = r.drop_point_mm ? `(${r.drop_point_mm.map((c) => c.toFixed(1)).join(", ")})` : "-";
    [r.number, r.destination ?? "-", point, num(r.placement_error_mm), num(r.job_time_s), r.outcome]
      .forEach((v) => tr.append(Object.assign(document.createElement("td"), { textContent: String(v) })));
    return tr;
  }));
}

function badge(st) {
  // the operator's command, but what the robot does: "pausing" until every motion is held
  if (st.run_state === "paused" && !st.holding) return "pausing";
  return st.run_state;
}

function showState(st) {
  const shown = badge(st);
  const failed = (st.jobs || []).some((r) => !r.delivered);
  $("run-state").textContent = shown;
  $("run-state").dataset.state = shown;
  $("run-state").dataset.outcome = st.run_state === "finished" ? (failed ? "failed" : "delivered") : "";
  $("mission-state").textContent = st.mission_state;
  $("state-reason").textContent = st.state_reason;
  $("sim-time").textContent = st.sim_time_s.toFixed(1);
  $("pose-source").textContent = st.simulated ? "(true pose from the simulation; outline: dead reckoning)"
                                              : "(estimated pose: dead reckoning)";
  const p = st.pose;
  $("pose").textContent = p ? `x ${p.x_mm.toFixed(1)} mm  y ${p.y_mm.toFixed(1)} mm  heading ` +
    `${(p.heading_rad * 180 / Math.PI).toFixed(1)} deg (${st.pose_source})` : "no pose yet";
  const over = st.run_state === "stopped" || st.run_state === "finished";
  $("btn-lay-area").disabled = !st.simulated || over || Boolean(st.finished);
  $("btn-start").disabled = st.run_state !== "waiting";
  $("btn-start").hidden = st.run_state !== "waiting";
  $("btn-pause").disabled = st.run_state !== "running";
  $("btn-resume").disabled = st.run_state !== "paused";
  $("btn-resume").hidden = st.run_state === "waiting";
  $("btn-stop").disabled = over;
  $("finished").hidden = !st.finished;
  $("finished").textContent = st.finished;
  document.body.dataset.runState = st.run_state;
  document.body.dataset.badge = shown;
  document.body.dataset.missionState = st.mission_state;
  document.body.dataset.jobsDone = String((st.jobs || []).length);
  showObservation(st);
  showJob(st.job || {});
  showResults(st.jobs || []);
  showEvents(st.events);
  showTuning(st.tuning);
}

async function poll() {
  try {
    const st = await (await fetch(`/api/state?since=${sampleSeq}`)).json();
    lastState = st;
    samples = samples.concat(st.samples);
    sampleSeq = st.sample_seq;
    const tEnd = samples.length ? samples[samples.length - 1][0] : 0;
    samples = samples.filter((s) => s[0] >= tEnd - PLOT_WINDOW_S);
    frameSeqPublished = st.frame_seq;
    if (!mapData) mapData = (await (await fetch("/api/map")).json()).map;
    const path = await (await fetch(`/api/path?since=${pathCount}`)).json();
    if (path.count < pathCount) pathPoints = [];
    pathCount = path.count;
    pathPoints = pathPoints.concat(path.points);
    if (st.remote_seq !== remoteSeq) {
      remoteSeq = st.remote_seq;
      $("remote").src = `/remote.png?seq=${remoteSeq}`;
    }
    showState(st);
    drawPlot();
    drawMap(st);
  } catch (err) {
    $("state-reason").textContent = `dashboard: ${err}`;
  }
  setTimeout(poll, POLL_MS);
}

async function frameLoop() {
  try {
    if (frameSeqPublished > frameSeqShown) {
      const response = await fetch("/frame.jpg", { cache: "no-store" });
      if (response.ok) {
        const seq = Number(response.headers.get("X-Frame-Seq"));
        const url = URL.createObjectURL(await response.blob());
        const img = $("camera");
        const old = img.src;
        img.onload = () => { if (old.startsWith("blob:")) URL.revokeObjectURL(old); };
        img.src = url;
        frameSeqShown = seq;
        img.dataset.seq = String(seq);
        $("frame-seq").textContent = String(seq);
      }
    }
  } catch (err) {
    $("state-reason").textContent = `dashboard: ${err}`;
  }
  setTimeout(frameLoop, FRAME_MS);
}

function wire() {
  const command = async (action) => {
    const r = await postJson("/api/control", { action });
    if (r.error) $("state-reason").textContent = r.error.message;
  };
  $("btn-start").onclick = () => command("start");
  $("btn-pause").onclick = () => command("pause");
  $("btn-resume").onclick = () => command("resume");
  $("btn-stop").onclick = () => command("stop");
  $("btn-lay-area").onclick = () => command("lay_area");
  document.querySelectorAll("#tuning input").forEach((input) => {
    input.oninput = () => { input.nextElementSibling.textContent = Number(input.value).toFixed(2); };
    input.onchange = async () => {
      const r = await postJson("/api/tuning", { [input.name]: Number(input.value) });
      $("save-result").textContent = r.error ? r.error.message : "applied";
    };
  });
  $("btn-save").onclick = async () => {
    const r = await postJson("/api/tuning/save", {});
    $("save-result").textContent = r.saved_to ? `saved to ${r.saved_to}` : r.error.message;
  };
}

wire();
poll();
frameLoop();
