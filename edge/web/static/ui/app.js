// The edge server page's client: polls /v1/requests and /healthz, draws the request table with
// its stage timings, shows the selected request's drawing, sends "request now" and uploads.
"use strict";

const POLL_MS = 1000;
const HEALTH_MS = 5000;
// leaf stages of timings_ms in pipeline order (markers_ms is unet + refine + fit + glue)
const STAGES = ["fetch", "decode", "unet", "refine", "fit", "destinations"];
const $ = (id) => document.getElementById(id);
let requests = [];
let selectedId = null;
let followNewest = true; // until a person picks an older row, the newest request is shown
let shownSignature = "";

function num(v, digits = 1) {
  return typeof v === "number" ? v.toFixed(digits) : "–";
}

function el(tag, text, className) {
  const node = document.createElement(tag);
  if (text !== undefined && text !== null) node.textContent = text;
  if (className) node.className = className;
  return node;
}

function clockTime(iso) {
  // "2026-12-13T06:34:07.028+00:00" -> "06:34:07.0"
  const m = /T(\d\d:\d\d:\d\d)\.(\d)/.exec(iso || "");
  return m ? `${m[1]}.${m[2]}` : iso || "–";
}

function stageTimes(timings) {
  // [[stage, ms], ...] of the leaf stages, plus "other" for what they leave of the total
  const parts = STAGES.filter((s) => typeof timings[`${s}_ms`] === "number")
    .map((s) => [s, timings[`${s}_ms`]]);
  const sum = parts.reduce((a, p) => a + p[1], 0);
  const other = (timings.total_ms || 0) - sum;
  if (other > 0.5) parts.push(["other", other]);
  return parts;
}

function timingCell(timings, maxTotal) {
  const td = el("td", null, "timing");
  const bar = el("div", null, "bar");
  const total = timings.total_ms || 0;
  bar.style.width = `${Math.max(2, (100 * total) / Math.max(maxTotal, 1))}%`;
  const parts = stageTimes(timings);
  parts.forEach(([stage, ms]) => {
    const seg = el("i", null, `s-${stage}`);
    seg.style.width = `${(100 * ms) / Math.max(total, 1e-6)}%`;
    bar.appendChild(seg);
  });
  td.title = parts.map(([s, ms]) => `${s} ${ms.toFixed(1)} ms`).join("\n") +
    `\ntotal ${total.toFixed(1)} ms`;
  const track = el("span", null, "track");
  track.appendChild(bar);
  td.appendChild(el("span", `${total.toFixed(0)}`, "total"));
  td.appendChild(track);
  return td;
}

function statusCell(r) {
  if (!r.error) return el("td", "ok", "status ok");
  const td = el("td", r.error.code, "status err");
  td.title = r.error.message;
  return td;
}

function requestRow(r, maxTotal) {
  const tr = document.createElement("tr");
  tr.dataset.id = r.request_id;
  if (r.request_id === selectedId) tr.classList.add("selected");
  const drop = r.drop_point_mm;
  tr.appendChild(el("td", clockTime(r.time), "mono"));
  tr.appendChild(el("td", r.request_id, "mono id"));
  tr.appendChild(el("td", r.destination === null ? "–" : `D${r.destination}`, "dest"));
  tr.appendChild(el("td", drop ? `${num(drop.x)}, ${num(drop.y)}` : "–", "num mono"));
  tr.appendChild(el("td", num(r.radius_mm), "num mono"));
  tr.appendChild(el("td", num(r.confidence, 2), "num mono"));
  tr.appendChild(statusCell(r));
  tr.appendChild(timingCell(r.timings_ms || {}, maxTotal));
  tr.addEventListener("click", () => select(r.request_id));
  return tr;
}

function drawTable() {
  const tbody = document.querySelector("#requests tbody");
  const maxTotal = Math.max(1, ...requests.map((r) => (r.timings_ms || {}).total_ms || 0));
  tbody.replaceChildren(...requests.map((r) => requestRow(r, maxTotal)));
  $("empty").hidden = requests.length > 0;
  $("count").textContent = requests.length;
}

function detailRows(r) {
  const drop = r.drop_point_mm;
  const q = r.query || {};
  const rows = [
    ["request", r.request_id], ["time", r.time], ["endpoint", r.endpoint],
    ["served by", r.worker_pid === undefined ? "–" : `process ${r.worker_pid}`],
    ["asked", r.query_string !== undefined  // refused before the computation: as sent
      ? `${r.method} ${r.endpoint}${r.query_string ? "?" + r.query_string : ""} → ${r.status}`
      : `destination ${q.destination ?? "any"}` +
        (q.exclude && q.exclude.length ? `, exclude ${q.exclude.join(",")}` : "")],
    ["destination", r.destination === null ? "–" : `D${r.destination}`],
    ["drop point", drop ? `x ${num(drop.x, 2)} mm, y ${num(drop.y, 2)} mm` : "–"],
    ["radius", r.radius_mm === null ? "–" : `${num(r.radius_mm, 2)} mm`],
    ["confidence", num(r.confidence, 3)],
    ["status", r.error ? `${r.error.code}: ${r.error.message}` : "ok"],
    ["timings", stageTimes(r.timings_ms || {}).map(([s, ms]) => `${s} ${ms.toFixed(0)}`)
      .join(" · ") + ` = ${num((r.timings_ms || {}).total_ms, 0)} ms`],
  ];
  return rows.map(([k, v]) => {
    const tr = document.createElement("tr");
    tr.appendChild(el("th", k));
    tr.appendChild(el("td", v, k === "status" && r.error ? "err" : ""));
    return tr;
  });
}

function showSelected() {
  const r = requests.find((x) => x.request_id === selectedId);
  document.querySelectorAll("#requests tbody tr").forEach((tr) =>
    tr.classList.toggle("selected", tr.dataset.id === selectedId));
  const img = $("view");
  if (!r) return;
  $("view-title").textContent = `${r.request_id} · ${clockTime(r.time)}`;
  $("details").replaceChildren(...detailRows(r));
  if (r.visualization) {
    if (img.dataset.src !== r.visualization) {
      img.dataset.src = r.visualization;
      img.src = r.visualization;
    }
    img.hidden = false;
    $("view-none").hidden = true;
  } else {
    img.hidden = true;
    img.dataset.src = "";
    $("view-none").hidden = false;
    $("view-none").textContent = "This request has no image to draw (it failed before one was read).";
  }
}

function select(id) {
  selectedId = id;
  followNewest = requests.length > 0 && requests[0].request_id === id;
  showSelected();
}

async function poll() {
  try {
    const response = await fetch("/v1/requests", { cache: "no-store" });
    const listing = await response.json();
    requests = listing.requests || [];
    const signature = requests.map((r) => r.request_id).join(",");
    if (signature !== shownSignature) {
      shownSignature = signature;
      const held = requests.some((r) => r.request_id === selectedId);
      if (requests.length && (followNewest || !held)) selectedId = requests[0].request_id;
      drawTable();
      showSelected();
    }
    $("refreshed").textContent = new Date().toLocaleTimeString();
  } catch (err) {
    $("refreshed").textContent = "failed (server unreachable?)";
  }
}

async function health() {
  const badge = $("health");
  try {
    const response = await fetch("/healthz", { cache: "no-store" });
    const state = await response.json();
    const ok = response.ok && state.status === "ok";
    badge.textContent = ok ? "healthy" : state.status || `HTTP ${response.status}`;
    badge.dataset.state = ok ? "ok" : "bad";
    $("health-detail").textContent = ok ? "model loaded" : "";
  } catch (err) {
    badge.textContent = "unreachable";
    badge.dataset.state = "bad";
    $("health-detail").textContent = "";
  }
}

function query() {
  const form = $("try");
  const params = new URLSearchParams();
  if (form.destination.value) params.set("destination", form.destination.value);
  if (form.exclude.value.trim()) params.set("exclude", form.exclude.value.trim());
  const text = params.toString();
  return text ? `?${text}` : "";
}

function showResult(body, ok) {
  const box = $("try-result");
  box.className = ok ? "result ok" : "result err";
  if (ok) {
    const d = body.drop_point_mm;
    box.textContent = `D${body.destination} · drop (${num(d.x)}, ${num(d.y)}) mm · ` +
      `r ${num(body.radius_mm)} mm · confidence ${num(body.confidence, 2)} · ` +
      `${num(body.timings_ms.total_ms, 0)} ms`;
  } else {
    const e = body.error || {};
    box.textContent = `${e.code || "error"}: ${e.message || "no answer"}`;
  }
}

async function send(init) {
  const buttons = [$("btn-request"), $("btn-upload")];
  buttons.forEach((b) => { b.disabled = true; });
  $("try-result").className = "result";
  $("try-result").textContent = "working…";
  try {
    const response = await fetch(`/v1/delivery${query()}`, init);
    const body = await response.json();
    showResult(body, response.ok);
    followNewest = true; // show the answer, the newest row (unless refused before it ran)
    shownSignature = "";
    await poll();
  } catch (err) {
    showResult({ error: { code: "network", message: String(err) } }, false);
  } finally {
    $("btn-request").disabled = false;
    $("btn-upload").disabled = !$("photo").files.length;
  }
}

$("btn-request").addEventListener("click", () => send({ method: "GET" }));
$("photo").addEventListener("change", () => { $("btn-upload").disabled = !$("photo").files.length; });
$("btn-upload").addEventListener("click", () => {
  const file = $("photo").files[0];
  if (!file) return;
  send({ method: "POST", headers: { "Content-Type": file.type || "application/octet-stream" },
         body: file });
});
$("view").addEventListener("error", () => {
  $("view").hidden = true;
  $("view-none").hidden = false;
  $("view-none").textContent = "The drawing is no longer held (the log keeps the last requests only).";
});

poll();
health();
setInterval(poll, POLL_MS);
setInterval(health, HEALTH_MS);
