// The fleet dashboard's client: draws the cell map once (SVG in the cell frame, mm: x right,
// y down as the remote camera sees it), then polls /api/fleet and draws every robot's
// footprint, its released base (solid), its horizon (dashed) and the blocks it holds, fills
// the robot cards and the jobs table, and refreshes each robot's onboard camera.
"use strict";

const POLL_MS = 250;
const CAMERA_MS = 250;
const SVG_NS = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);
let mapData = null;
let footprint = { length: 220, width: 160 };
let edgesByBlock = {};
const cameraLoops = new Set();

function svg(tag, attrs = {}, text = "") {
  const el = document.createElementNS(SVG_NS, tag);
  Object.entries(attrs).forEach(([k, v]) => el.setAttribute(k, String(v)));
  if (text) el.textContent = text;
  return el;
}

function el(tag, props = {}, children = []) {
  const node = Object.assign(document.createElement(tag), props);
  node.append(...children);
  return node;
}

const pointsAttr = (points) => points.map((p) => `${p[0]},${p[1]}`).join(" ");
const fixed = (v, digits = 1) => (typeof v === "number" ? v.toFixed(digits) : "-");
const pointText = (p) => (p ? `(${p[0].toFixed(0)}, ${p[1].toFixed(0)})` : "-");

function drawCell() {
  const b = mapData.bounds_mm;
  $("map").setAttribute("viewBox", `${b[0]} ${b[1]} ${b[2] - b[0]} ${b[3] - b[1]}`);
  $("map-name").textContent = mapData.name;
  const cell = $("layer-cell");
  const defs = svg("defs");
  const arrow = svg("marker", { id: "one-way", viewBox: "0 0 10 10", refX: 5, refY: 5,
                                markerWidth: 4, markerHeight: 4, orient: "auto" });
  arrow.append(svg("path", { d: "M0,0 L10,5 L0,10 z", fill: "#666" }));
  defs.append(arrow);
  cell.append(defs);
  mapData.destinations.forEach((d) => {
    cell.append(svg("rect", { x: d.x_min_mm, y: d.y_min_mm, width: d.x_max_mm - d.x_min_mm,
                              height: d.y_max_mm - d.y_min_mm, class: "destination",
                              fill: "#f1f8e9", stroke: "#9e9e9e", "stroke-width": 3 }));
    cell.append(svg("text", { x: (d.x_min_mm + d.x_max_mm) / 2, y: (d.y_min_mm + d.y_max_mm) / 2 + 18,
                              "text-anchor": "middle", "font-size": 54, fill: "#7cb342",
                              "font-weight": "bold" }, `D${d.id}`));
  });
  mapData.edges.forEach((e) => {
    edgesByBlock[e.block] = e;
    const line = svg("polyline", { points: pointsAttr(e.points_mm), fill: "none", stroke: "#333",
                                   "stroke-width": mapData.tape_width_mm, "stroke-linecap": "round",
                                   "stroke-linejoin": "round", "data-block": e.block, class: "tape" });
    cell.append(line);
    if (e.one_way) cell.append(midArrow(e.points_mm));
  });
  const nodes = $("layer-nodes");
  Object.entries(mapData.nodes).forEach(([id, p]) => {
    const source = id === mapData.source;
    nodes.append(svg("circle", { cx: p[0], cy: p[1], r: 14, fill: source ? "#1565c0" : "#fff",
                                 stroke: "#333", "stroke-width": 4, class: "node", "data-node": id }));
    nodes.append(svg("text", { x: p[0] + 22, y: p[1] - 20, "font-size": 40, fill: "#37474f" }, id));
  });
}

function midArrow(points) {
  // an arrowhead halfway along the polyline, pointing the way it is driven
  let total = 0;
  const lengths = points.slice(1).map((q, i) => Math.hypot(q[0] - points[i][0], q[1] - points[i][1]));
  lengths.forEach((l) => { total += l; });
  let left = total / 2, i = 0;
  while (i < lengths.length - 1 && left > lengths[i]) { left -= lengths[i]; i += 1; }
  const p = points[i], q = points[i + 1], f = lengths[i] ? left / lengths[i] : 0;
  const x = p[0] + (q[0] - p[0]) * f, y = p[1] + (q[1] - p[1]) * f;
  const deg = (Math.atan2(q[1] - p[1], q[0] - p[0]) * 180) / Math.PI;
  return svg("path", { d: "M-22,-18 L22,0 L-22,18 z", fill: "#666",
                       transform: `translate(${x},${y}) rotate(${deg})`, class: "one-way" });
}

function edgeLine(block, attrs) {
  const e = edgesByBlock[block];
  return e ? svg("polyline", { points: pointsAttr(e.points_mm), fill: "none",
                               "stroke-linecap": "round", "stroke-linejoin": "round", ...attrs }) : null;
}

function nodeDot(id, attrs) {
  const p = mapData.nodes[id];
  return p ? svg("circle", { cx: p[0], cy: p[1], ...attrs }) : null;
}

function drawRobots(robots) {
  const held = $("layer-held"), orders = $("layer-orders"), bodies = $("layer-robots");
  const heldEls = [], orderEls = [], bodyEls = [];
  robots.forEach((r) => {
    const c = r.colour;
    r.held_edges.forEach((b) => heldEls.push(edgeLine(b, { stroke: c, "stroke-opacity": 0.25,
      "stroke-width": 80, class: "held", "data-serial": r.serial, "data-block": b })));
    r.held_nodes.forEach((n) => heldEls.push(nodeDot(n, { r: 48, fill: c, "fill-opacity": 0.25,
      class: "held", "data-serial": r.serial, "data-block": n })));
    const o = r.order;
    if (o) {
      o.horizon_edges.forEach((b) => orderEls.push(edgeLine(b, { stroke: c, "stroke-width": 12,
        "stroke-dasharray": "40 28", class: "horizon", "data-serial": r.serial, "data-block": b })));
      o.base_edges.forEach((b) => orderEls.push(edgeLine(b, { stroke: c, "stroke-width": 16,
        class: "base", "data-serial": r.serial, "data-block": b })));
      o.horizon_nodes.forEach((n) => orderEls.push(nodeDot(n, { r: 26, fill: "#fff", stroke: c,
        "stroke-width": 8, "stroke-dasharray": "14 10", class: "horizon", "data-serial": r.serial,
        "data-node": n })));
      o.base_nodes.forEach((n) => orderEls.push(nodeDot(n, { r: 26, fill: c, class: "base",
        "data-serial": r.serial, "data-node": n })));
    }
    if (r.pose) bodyEls.push(robotBody(r));
  });
  held.replaceChildren(...heldEls.filter(Boolean));
  orders.replaceChildren(...orderEls.filter(Boolean));
  bodies.replaceChildren(...bodyEls);
}

function robotBody(r) {
  const p = r.pose, L = footprint.length, W = footprint.width;
  const deg = (p.heading_rad * 180) / Math.PI;
  const live = r.status === "online";
  const g = svg("g", { class: "robot", "data-serial": r.serial, "data-status": r.status,
                       transform: `translate(${p.x_mm},${p.y_mm})` });
  const body = svg("g", { transform: `rotate(${deg})` });
  body.append(svg("rect", { x: -L / 2, y: -W / 2, width: L, height: W, rx: 14,
                            fill: live ? r.colour : "#bdbdbd", "fill-opacity": 0.85,
                            stroke: live ? "#212121" : r.colour, "stroke-width": 6,
                            "stroke-dasharray": live ? "" : "20 12" }));
  // the nose: which way it faces
  body.append(svg("path", { d: `M${L / 2 - 8},0 L${L / 2 - 60},-40 L${L / 2 - 60},40 z`, fill: "#fff" }));
  if (r.holding) body.append(svg("circle", { cx: -20, cy: 0, r: 26, fill: "#ffeb3b", stroke: "#333",
                                             "stroke-width": 4, class: "load" }));
  g.append(body);
  g.append(svg("text", { x: 0, y: -W / 2 - 40, "text-anchor": "middle", "font-size": 46,
                         "font-weight": "bold", fill: r.colour, stroke: "#fff", "stroke-width": 10,
                         "paint-order": "stroke" }, r.serial));
  return g;
}

function robotCard(r, camera) {
  const card = el("div", { className: "robot-card", id: `robot-${r.serial}` });
  card.dataset.serial = r.serial;
  card.style.borderLeftColor = r.colour;
  const title = el("h3", {}, [el("span", { className: "dot" }), r.serial,
                              el("span", { className: "status" })]);
  title.firstChild.style.background = r.colour;
  const view = camera ? el("img", { className: "cam", alt: `${r.serial} onboard camera (no frame yet)` })
                      : el("div", { className: "cam-none",
                                    textContent: "no camera source: the dashboard was started without the robots' cameras" });
  card.append(title, el("table", { className: "kv" }), view);
  if (camera && !cameraLoops.has(r.serial)) {
    cameraLoops.add(r.serial);
    cameraLoop(r.serial, view);
  }
  return card;
}

const ROWS = [
  ["last node", (r) => r.last_node || "-"],
  ["motion", (r) => `${r.driving ? "driving" : "standing"}${r.paused ? ", paused" : ""}`],
  ["holding", (r) => (r.holding ? "object" : "nothing")],
  ["job", (r) => (r.job ? `#${r.job.index} to D${r.job.destination}, drop ${pointText(r.job.drop_point_mm)}` : "none")],
  ["order", (r) => (r.order ? `${r.order.order_id} update ${r.order.order_update_id}` : "none")],
  ["released base", (r) => (r.order ? [r.order.last_node, ...r.order.base_nodes].join(" ") : "-")],
  ["horizon", (r) => (r.order && r.order.horizon_nodes.length ? r.order.horizon_nodes.join(" ") : "-")],
  ["blocks held", (r) => [...r.held_nodes, ...r.held_edges].join(" ") || "-"],
  ["waiting for", (r) => r.waiting_for.join(" ") || "-"],
  ["pose", (r) => (r.pose ? `${fixed(r.pose.x_mm, 0)}, ${fixed(r.pose.y_mm, 0)} mm ` +
    `${fixed((r.pose.heading_rad * 180) / Math.PI, 0)}° (${r.pose_from})` : "no state yet")],
  ["errors", (r) => r.errors.join("; ") || "-"],
];

function showRobots(fleet) {
  const box = $("robots");
  fleet.robots.forEach((r) => {
    let card = $(`robot-${r.serial}`);
    if (!card) { card = robotCard(r, fleet.camera); box.append(card); }
    const status = card.querySelector(".status");
    status.textContent = r.status;
    status.dataset.status = r.status;
    card.dataset.status = r.status;
    card.querySelector("table").replaceChildren(...ROWS.map(([label, value]) =>
      el("tr", {}, [el("th", { textContent: label }), el("td", { textContent: value(r) })])));
  });
}

function showJobs(fleet) {
  const colours = Object.fromEntries(fleet.robots.map((r) => [r.serial, r.colour]));
  $("jobs").tBodies[0].replaceChildren(...fleet.jobs.map((j) => {
    const tr = el("tr");
    tr.dataset.job = String(j.index);
    tr.dataset.status = j.status;
    const robot = el("td", {}, j.robot ? [el("span", { className: "dot" }), j.robot] : ["-"]);
    if (j.robot) robot.firstChild.style.background = colours[j.robot] || "#999";
    tr.append(el("td", { textContent: String(j.index) }), robot,
              ...[j.destination ? `D${j.destination}` : "-", pointText(j.drop_point_mm), j.status,
                  fixed(j.assigned_s), fixed(j.delivered_s), fixed(j.took_s), String(j.attempts),
                  j.reason || ""].map((v) => el("td", { textContent: v })));
    return tr;
  }));
}

function showHeader(fleet) {
  $("clock").textContent = fleet.clock_s.toFixed(1);
  $("delivered").textContent = String(fleet.delivered);
  $("job-count").textContent = String(fleet.jobs.length);
  $("deadlocks").textContent = String(fleet.deadlocks);
  $("reservations").textContent = fleet.reservations.map((x) => `D${x.destination} ${x.robot}`).join(", ") || "none";
  $("run-badge").textContent = fleet.done ? "all jobs done" : "running";
  $("run-badge").dataset.done = String(fleet.done);
  document.body.dataset.robots = String(fleet.robots.length);
  document.body.dataset.delivered = String(fleet.delivered);
  document.body.dataset.done = String(fleet.done);
}

async function poll() {
  try {
    if (!mapData) {
      const answer = await (await fetch("/api/map")).json();
      mapData = answer.map;
      footprint = answer.footprint_mm;
      drawCell();
    }
    const fleet = await (await fetch("/api/fleet", { cache: "no-store" })).json();
    showHeader(fleet);
    drawRobots(fleet.robots);
    showRobots(fleet);
    showJobs(fleet);
    $("problem").textContent = "";
  } catch (err) {
    $("problem").textContent = `dashboard: ${err}`;
  }
  setTimeout(poll, POLL_MS);
}

async function cameraLoop(serial, img) {
  try {
    const response = await fetch(`/api/robots/${encodeURIComponent(serial)}/camera.jpg`, { cache: "no-store" });
    if (response.ok) {
      const url = URL.createObjectURL(await response.blob());
      const old = img.src;
      img.onload = () => { if (old.startsWith("blob:")) URL.revokeObjectURL(old); };
      img.src = url;
      img.dataset.frames = String(Number(img.dataset.frames || 0) + 1);
    } else {
      img.alt = (await response.json()).error.message;
    }
  } catch (err) {
    img.alt = `camera: ${err}`;
  }
  setTimeout(() => cameraLoop(serial, img), CAMERA_MS);
}

poll();
