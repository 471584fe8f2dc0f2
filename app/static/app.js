/* pde-search map page: plan a search by clicking on a map, watch it run, fly it.
 *
 * Everything comes from this server: Leaflet from the installed xstatic-leaflet package,
 * the API under the same origin (relative URLs, so a reverse-proxy prefix works). No
 * build step, no library besides Leaflet. Every field is validated by the API; a 422's
 * `loc` is mapped to the form field it names.
 */
"use strict";

const TOKEN_KEY = "pde-search-token";
const DEFAULT_AREA_M = 200;
const POLL_MS = 500;

// ------------------------------------------------------------------ drawing table
// One entry per GeoJSON `properties.kind`: z order, Leaflet style, point or not, legend and label.
// Kinds this page does not know are drawn with DEFAULT_KIND, so new kinds show up anyway.
const KINDS = {
  footprint: { z: 10, legend: "look footprints", fill: true,
    style: { color: "#2e7d32", weight: 0.8, fillColor: "#66bb6a", fillOpacity: 0.10 } },
  belief_region: { z: 20, legend: "belief 50 % / 90 % at take-off",
    style: (p) => ({ color: "#ad1457", weight: 1.5, fill: false, dashArray: p.probability >= 0.75 ? "5 5" : null }),
    label: (p) => `${Math.round(p.probability * 100)} %` },
  prior_region: { z: 22, legend: "prior regions (POA → after this sortie)",
    style: { color: "#4527a0", weight: 1.5, fillColor: "#7e57c2", fillOpacity: 0.06 },
    label: (p) => `${p.name ? p.name + " " : ""}${Math.round(p.poa * 100)} %` +
      (p.posterior_poa == null ? "" : ` → ${Math.round(p.posterior_poa * 100)} %`) },
  search_area: { z: 30, legend: "search area", area: true,
    style: { color: "#37474f", weight: 2, fill: false, dashArray: "8 5" } },
  target_track: { z: 40, legend: "person's drift", style: { color: "#ad1457", weight: 2, dashArray: "2 5" } },
  ideal_path: { z: 45, legend: "idealised path (the paper's model)",
    style: { color: "#90a4ae", weight: 1.5, dashArray: "4 4" } },
  path: { z: 50, legend: "mission route (waypoints)", style: { color: "#1565c0", weight: 3 } },
  flown_track: { z: 55, legend: "predicted flown track", style: { color: "#ef6c00", weight: 2.5 } },
  transit: { z: 56, legend: "transit in from the take-off", style: { color: "#6d4c41", weight: 3, dashArray: "10 4" } },
  return: { z: 54, legend: "return to launch", style: { color: "#6d4c41", weight: 2, dashArray: "3 6" } },
  waypoint: { z: 60, point: true,
    style: (p) => ({ radius: p.index === 0 ? 6 : 2.5, color: "#0d47a1", weight: 1.5, fillColor: p.index === 0 ? "#0d47a1" : "#fff",
      fillOpacity: 1 }) },
  look: { z: 65, point: true, legend: "photo positions",
    style: { radius: 2.5, color: "#ef6c00", weight: 1, fillColor: "#ef6c00", fillOpacity: 0.9 } },
  earlier_footprint: { z: 8, legend: "earlier sorties' footprints", fill: true,
    style: { color: "#6a1b9a", weight: 0.5, fillColor: "#ba68c8", fillOpacity: 0.08 } },
  earlier_track: { z: 52, legend: "earlier sorties' flown tracks", style: { color: "#6a1b9a", weight: 2, dashArray: "6 3" } },
  last_known_position: { z: 70, point: true, legend: "last known position",
    style: { radius: 7, color: "#ad1457", weight: 3, fillColor: "#fff", fillOpacity: 1 } },
};
const DEFAULT_KIND = { z: 45, style: { color: "#607d8b", weight: 1.5, fillOpacity: 0.1 },
  pointStyle: { radius: 3, color: "#607d8b", weight: 1, fillOpacity: 0.8 } };

// ------------------------------------------------------------------ state
const state = {
  config: null, scenarios: [], algorithms: [], vehicles: [],
  mode: null, planId: null, plan: null, doc: null, poll: null, areaDrag: null,
  token: localStorage.getItem(TOKEN_KEY) || "",
};
window.pde = state; // for people (and tests) poking at the page from the console

const $ = (sel, root = document) => root.querySelector(sel);
const $$ = (sel, root = document) => Array.from(root.querySelectorAll(sel));
const form = $("#plan-form");

// ------------------------------------------------------------------ API
let tokenPrompt = null;

function askToken(message) {
  if (tokenPrompt) return tokenPrompt;
  const dialog = $("#token-dialog");
  const err = $("#token-error");
  err.hidden = !message;
  err.textContent = message || "";
  $("#token-input").value = "";
  tokenPrompt = new Promise((resolve) => {
    $("#token-form").onsubmit = (ev) => {
      ev.preventDefault();
      state.token = $("#token-input").value.trim();
      localStorage.setItem(TOKEN_KEY, state.token);
      dialog.close();
      tokenPrompt = null;
      resolve();
    };
  });
  dialog.showModal();
  return tokenPrompt;
}

async function api(path, { method = "GET", body, raw = false } = {}, retried = false) {
  if (state.config && state.config.token_required && !state.token) await askToken();
  const headers = {};
  if (state.token) headers["Authorization"] = `Bearer ${state.token}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const res = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  if ((res.status === 401 || res.status === 403) && !retried) {
    let detail = "";
    try { detail = (await res.json()).detail; } catch (_) { /* not JSON */ }
    await askToken(typeof detail === "string" ? detail : `HTTP ${res.status}`);
    return api(path, { method, body, raw }, true);
  }
  if (raw) return res;
  let data = null;
  const type = res.headers.get("content-type") || "";
  if (type.includes("json")) data = await res.json();
  else data = await res.text();
  return { status: res.status, ok: res.ok, data };
}

function detailText(data) {
  if (!data) return "";
  if (typeof data === "string") return data;
  if (typeof data.detail === "string") return data.detail;
  if (Array.isArray(data.detail)) return data.detail.map((e) => `${e.loc.join(".")}: ${e.msg}`).join("; ");
  return JSON.stringify(data);
}

// ------------------------------------------------------------------ geometry (WGS84, local radii)
const A = 6378137.0, E2 = 6.69437999014e-3;
function metresPerDeg(lat) {
  const s = Math.sin((lat * Math.PI) / 180), w = 1 - E2 * s * s;
  const m = (A * (1 - E2)) / Math.pow(w, 1.5), n = A / Math.sqrt(w);
  return { lat: (m * Math.PI) / 180, lon: (n * Math.cos((lat * Math.PI) / 180) * Math.PI) / 180 };
}
function areaBounds(lat, lon, w, h) {
  const k = metresPerDeg(lat);
  return L.latLngBounds([lat - h / 2 / k.lat, lon - w / 2 / k.lon], [lat + h / 2 / k.lat, lon + w / 2 / k.lon]);
}
const round = (v, d) => Number(v.toFixed(d));

// ------------------------------------------------------------------ map
const map = L.map("map", { zoomSnap: 0.25, minZoom: 3, maxZoom: 22, boxZoom: false, doubleClickZoom: false });
L.control.scale({ imperial: false, maxWidth: 160 }).addTo(map);
const gridLayer = L.layerGroup().addTo(map);
const resultLayer = L.layerGroup().addTo(map);
const formLayer = L.layerGroup().addTo(map);
let gridControl = null;

function drawGrid() {
  gridLayer.clearLayers();
  const b = map.getBounds(), c = map.getCenter(), size = map.getSize();
  const k = metresPerDeg(c.lat);
  const mpp = ((b.getEast() - b.getWest()) * k.lon) / size.x;
  const want = mpp * 90; // at least 90 px between lines
  const p = Math.pow(10, Math.floor(Math.log10(want)));
  const step = [1, 2, 5, 10].map((f) => f * p).find((s) => s >= want);
  const dLat = step / k.lat, dLon = step / k.lon;
  const style = { color: "#c9d0c5", weight: 1, interactive: false, className: "grid-line" };
  for (let lat = Math.ceil(b.getSouth() / dLat) * dLat; lat < b.getNorth(); lat += dLat)
    L.polyline([[lat, b.getWest()], [lat, b.getEast()]], style).addTo(gridLayer);
  for (let lon = Math.ceil(b.getWest() / dLon) * dLon; lon < b.getEast(); lon += dLon)
    L.polyline([[b.getSouth(), lon], [b.getNorth(), lon]], style).addTo(gridLayer);
  if (gridControl) gridControl.getContainer().textContent = `grid ${step >= 1000 ? step / 1000 + " km" : step + " m"}`;
}

function setupMap() {
  const cfg = state.config;
  if (cfg.tile_url) {
    L.tileLayer(cfg.tile_url, { maxZoom: 22, maxNativeZoom: 19, attribution: cfg.tile_attribution || "" }).addTo(map);
  } else {
    const GridInfo = L.Control.extend({ onAdd: () => L.DomUtil.create("div", "grid-label") });
    gridControl = new GridInfo({ position: "bottomleft" }).addTo(map);
    map.on("moveend zoomend resize", drawGrid);
  }
  const c = cfg.default_center;
  map.setView([c.lat, c.lon], 17.5);
  if (!cfg.tile_url) drawGrid();
  map.on("click", onMapClick);
  map.on("mousedown", onAreaStart);
  map.on("mousemove", onAreaMove);
  map.on("mouseup", onAreaEnd);
}

// ------------------------------------------------------------------ map modes
const HINTS = {
  lkp: "Click the map where the person was last seen.",
  start: "Click the map where the UAV takes off.",
  area: "Drag a rectangle on the map: the search area.",
  null: "Choose what to place, then click (or drag) on the map. The fields below can be typed too.",
};

function setMode(mode) {
  state.mode = mode;
  $$(".mode").forEach((b) => b.classList.toggle("active", b.dataset.mode === mode));
  $("#mode-hint").textContent = HINTS[mode];
  $("#map").classList.toggle("drawing", mode !== null);
  if (mode === "area") map.dragging.disable(); else map.dragging.enable();
}

function field(path) { return form.querySelector(`[data-path="${path}"]`); }
function setField(path, value) { const el = field(path); if (el) el.value = value === undefined || value === null ? "" : value; }
function num(path) { const v = field(path).value.trim(); return v === "" ? NaN : Number(v); }

function onMapClick(e) {
  const { lat, lng } = e.latlng;
  if (state.mode === "lkp") {
    setField("last_known.lat", round(lat, 7)); setField("last_known.lon", round(lng, 7));
    if (isNaN(num("search_area.width_m"))) { // no area yet: one centred on the last known position
      setField("search_area.center.lat", round(lat, 7)); setField("search_area.center.lon", round(lng, 7));
      setField("search_area.width_m", DEFAULT_AREA_M); setField("search_area.height_m", DEFAULT_AREA_M);
    }
    setMode(isNaN(num("uav.start.lat")) ? "start" : null);
  } else if (state.mode === "start") {
    setField("uav.start.lat", round(lat, 7)); setField("uav.start.lon", round(lng, 7));
    setMode(null);
  } else return;
  drawForm();
}

function onAreaStart(e) {
  if (state.mode !== "area") return;
  state.areaDrag = { from: e.latlng, rect: L.rectangle([e.latlng, e.latlng], { color: "#37474f", weight: 2, dashArray: "8 5",
    fill: false, interactive: false }).addTo(map) };
}
function onAreaMove(e) {
  if (state.areaDrag) state.areaDrag.rect.setBounds(L.latLngBounds(state.areaDrag.from, e.latlng));
}
function onAreaEnd(e) {
  const drag = state.areaDrag;
  if (!drag) return;
  state.areaDrag = null;
  map.removeLayer(drag.rect);
  const b = L.latLngBounds(drag.from, e.latlng), c = b.getCenter(), k = metresPerDeg(c.lat);
  const w = (b.getEast() - b.getWest()) * k.lon, h = (b.getNorth() - b.getSouth()) * k.lat;
  if (w < 2 || h < 2) return; // a click, not a drag
  setField("search_area.center.lat", round(c.lat, 7)); setField("search_area.center.lon", round(c.lng, 7));
  setField("search_area.width_m", round(w, 1)); setField("search_area.height_m", round(h, 1));
  setMode(null);
  drawForm();
}

// what the form says, on the map (before planning)
/* The wind arrow beside the wind fields: it points where the wind blows to (a wind from 90 degrees, the
 * east, blows west), hidden in calm air. */
function drawWind() {
  const speed = num("wind.speed_mps"), from = num("wind.from_deg"), arrow = $("#wind-arrow");
  arrow.hidden = !(speed > 0);
  arrow.style.transform = `rotate(${isFinite(from) ? from : 0}deg)`;
  arrow.dataset.fromDeg = isFinite(from) ? String(from) : "0";
}

/* What the plan says of its wind (plan.wind: the wind it was made for, each leg's modelled ground speed)
 * and of its flight model (plan.vehicle.validated: false for PX4, whose model no flight has checked). */
function showWind(p) {
  const box = $("#wind-note"), w = p.wind, v = p.vehicle || {};
  const parts = [];
  if (w && w.speed_mps > 0) {
    const speeds = (w.legs || []).map((l) => l.ground_speed_mps).filter((s) => s !== null && s !== undefined);
    const range = speeds.length ? `${Math.min(...speeds).toFixed(1)}-${Math.max(...speeds).toFixed(1)} m/s` : "";
    parts.push(`Planned for a wind of ${w.speed_mps} m/s from ${w.from_deg}°` +
      (w.gust_mps > 0 ? ` (gusts +${w.gust_mps} m/s)` : "") +
      (range ? `: legs flown at ${range} over the ground.` : "."));
  }
  if (v.validated === false) parts.push(`The ${v.autopilot} flight model is not validated against flights: ` +
    "this plan's J is the model's prediction, unchecked.");
  box.textContent = parts.join(" ");
  box.hidden = parts.length === 0;
}

function drawForm() {
  drawWind();
  formLayer.clearLayers();
  const lat = num("search_area.center.lat"), lon = num("search_area.center.lon");
  const w = num("search_area.width_m"), h = num("search_area.height_m");
  if ([lat, lon, w, h].every(isFinite) && w > 0 && h > 0)
    L.rectangle(areaBounds(lat, lon, w, h), { color: "#37474f", weight: 2, dashArray: "8 5", fill: false,
      interactive: false, className: "form-area" }).addTo(formLayer);
  const lk = [num("last_known.lat"), num("last_known.lon")];
  if (lk.every(isFinite)) L.circleMarker(lk, { ...KINDS.last_known_position.style, className: "form-lkp" })
    .bindTooltip("last known position").addTo(formLayer);
  const st = [num("uav.start.lat"), num("uav.start.lon")];
  if (st.every(isFinite)) L.circleMarker(st, { radius: 6, color: "#0d47a1", weight: 2, fillColor: "#0d47a1", fillOpacity: 1,
    className: "form-start" }).bindTooltip("UAV start").addTo(formLayer);
}

// ------------------------------------------------------------------ form <-> request
const NUMBER = /^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/;

function setPath(obj, path, value) {
  const keys = path.split(".");
  let o = obj;
  for (const k of keys.slice(0, -1)) o = o[k] = o[k] || {};
  o[keys[keys.length - 1]] = value;
}
function getPath(obj, path) {
  return path.split(".").reduce((o, k) => (o === undefined || o === null ? undefined : o[k]), obj);
}

/* The request the form describes. Empty fields are left out (the API's defaults apply); a value that
 * is not a number is sent as typed, so that the API names the field and says why. */
function formRequest() {
  const req = {};
  for (const el of $$("[data-path]", form)) {
    const path = el.dataset.path, v = el.value.trim();
    if (v === "") continue;
    let value = el.tagName === "SELECT" || path === "name" ? v : NUMBER.test(v) ? Number(v) : v;
    if (path === "last_seen" && $("#last-seen-unit").value === "min" && typeof value === "number") value *= 60;
    setPath(req, path, value);
  }
  return req;
}

function fillForm(req) {
  for (const el of $$("[data-path]", form)) {
    const v = getPath(req, el.dataset.path);
    if (el.dataset.path === "last_seen") {
      $("#last-seen-unit").value = typeof v === "string" ? "time" : "min";
      el.value = v === undefined || v === null ? "" : typeof v === "string" ? v : round(v / 60, 3);
    } else if (v !== undefined && v !== null) el.value = v;
    else if (el.tagName !== "SELECT") el.value = "";
  }
  drawForm();
}

function clearErrors() {
  $$(".field-error", form).forEach((e) => { if (e.id !== "form-error") e.remove(); });
  $$(".invalid", form).forEach((e) => e.classList.remove("invalid"));
  const general = $("#form-error");
  general.hidden = true; general.textContent = "";
}

/* A 422's entries beside their fields: the longest prefix of `loc` that names a field or a group. */
function showErrors(detail) {
  clearErrors();
  const entries = Array.isArray(detail) ? detail : [{ loc: [], msg: String(detail) }];
  for (const e of entries) {
    const loc = (e.loc || []).filter((p) => p !== "body").map(String);
    let target = null, key = "";
    for (let n = loc.length; n > 0 && !target; n--) {
      key = loc.slice(0, n).join(".");
      target = form.querySelector(`[data-path="${key}"]`) || form.querySelector(`[data-group="${key}"]`);
    }
    if (!target) {
      const general = $("#form-error");
      general.hidden = false;
      general.textContent += (general.textContent ? "\n" : "") + (loc.length ? `${loc.join(".")}: ` : "") + e.msg;
      continue;
    }
    target.classList.add("invalid");
    const msg = document.createElement("div");
    msg.className = "field-error";
    msg.dataset.for = key;
    msg.textContent = e.msg;
    const row = target.matches("[data-group]") ? target : target.closest(".row") || target;
    row.after(msg);
  }
  const first = $(".field-error:not([hidden])", form);
  if (first) first.scrollIntoView({ block: "nearest" });
}

async function submitPlan(ev) {
  ev.preventDefault();
  const button = $("#plan-button");
  button.disabled = true;
  try {
    const r = await api("plans", { method: "POST", body: formRequest() });
    if (r.status === 422) { showErrors(r.data.detail); return; }
    if (!r.ok) { showErrors(detailText(r.data) || `HTTP ${r.status}`); return; }
    clearErrors();
    openPlan(r.data.id);
    refreshList();
  } catch (err) {
    showErrors(`cannot reach the server: ${err}`);
  } finally {
    button.disabled = false;
  }
}

// ------------------------------------------------------------------ one plan
function stopPolling() { if (state.poll) clearTimeout(state.poll); state.poll = null; }

async function openPlan(id, { fill = false } = {}) {
  stopPolling();
  state.planId = id; state.plan = null; state.doc = null;
  resultLayer.clearLayers();
  $("#result").hidden = false;
  $("#result-body").hidden = true;
  $("#result-error").hidden = true;
  $("#upload-result").textContent = "";
  $$("#plan-list li").forEach((li) => li.classList.toggle("current", li.dataset.id === id));
  const r = await api(`plans/${id}`);
  if (!r.ok) { showResultError(detailText(r.data)); return; }
  if (fill && r.data.request && r.data.request.last_known) { fillForm(r.data.request); formLayer.clearLayers(); }
  await showPlan(r.data);
}

// a queued plan: why it waits when no worker is ready (GET /plans/{id}'s waiting and note)
function queuedText(plan) {
  if (plan.waiting === "worker_warming_up") return "planner warming up: the plan starts once the worker is ready…";
  if (plan.waiting === "no_worker") return "queued: no worker is running…";
  return "queued…";
}

async function showPlan(plan) {
  if (plan.id !== state.planId) return; // another plan was opened meanwhile
  state.plan = plan;
  $("#result-title").textContent = plan.name || `plan ${plan.id.slice(0, 8)}`;
  const badge = $("#result-status");
  badge.textContent = plan.status; badge.className = `badge ${plan.status}`;
  const active = plan.status === "queued" || plan.status === "running";
  $("#progress").hidden = !active;
  if (active) {
    const p = plan.progress;
    const frac = p.iteration === null ? 0 : (p.iteration + 1) / (p.iterations + 1);
    $("#progress-bar").style.width = `${Math.round(100 * frac)}%`;
    $("#progress-text").textContent = plan.status === "queued" ? queuedText(plan) :
      p.iteration === null ? "starting…" :
      `iteration ${p.iteration} / ${p.iterations} · best J ${p.best_detection_probability.toFixed(4)}`;
    $("#cancel-button").disabled = plan.cancel_requested;
    $("#progress-text").title = plan.note || "";
    if (plan.waiting === "worker_warming_up" && $("#health").dataset.status !== "starting") refreshHealth();
    state.poll = setTimeout(async () => {
      const r = await api(`plans/${plan.id}`);
      if (r.ok) await showPlan(r.data); else showResultError(detailText(r.data));
    }, POLL_MS);
    return;
  }
  refreshList();
  refreshHealth();
  if (plan.status === "succeeded") {
    const r = await api(`plans/${plan.id}.geojson`);
    if (!r.ok) { showResultError(detailText(r.data)); return; }
    if (plan.id !== state.planId) return;
    state.doc = typeof r.data === "string" ? JSON.parse(r.data) : r.data;
    drawPlan(state.doc);
    showSummary(state.doc);
  } else {
    showResultError(plan.error || plan.status);
  }
}

function showResultError(text) {
  const el = $("#result-error");
  el.hidden = false; el.textContent = text;
}

async function cancelPlan() {
  if (!state.planId) return;
  $("#cancel-button").disabled = true;
  const r = await api(`plans/${state.planId}/cancel`, { method: "POST" });
  if (!r.ok && r.status !== 409) showResultError(detailText(r.data));
}

// ------------------------------------------------------------------ drawing a plan
function kindOf(f) { return (f.properties && f.properties.kind) || "feature"; }
function styleOf(entry, props) {
  const s = entry.style || entry.pointStyle;
  return typeof s === "function" ? s(props) : { ...s };
}

function drawPlan(doc) {
  resultLayer.clearLayers();
  formLayer.clearLayers();
  const heat = heatmapLayer(doc);
  if (heat) heat.addTo(resultLayer);
  const features = doc.features.slice().sort((a, b) => (KINDS[kindOf(a)] || DEFAULT_KIND).z - (KINDS[kindOf(b)] || DEFAULT_KIND).z);
  const layer = L.geoJSON({ type: "FeatureCollection", features }, {
    style: (f) => ({ ...styleOf(KINDS[kindOf(f)] || DEFAULT_KIND, f.properties), className: `kind-${kindOf(f)}` }),
    pointToLayer: (f, latlng) => {
      const entry = KINDS[kindOf(f)] || DEFAULT_KIND;
      const s = entry.point ? styleOf(entry, f.properties) : { ...DEFAULT_KIND.pointStyle };
      return L.circleMarker(latlng, { ...s, className: `kind-${kindOf(f)}` });
    },
    onEachFeature: (f, l) => {
      const entry = KINDS[kindOf(f)];
      if (entry && entry.label && l.getBounds) { // a label on the region's north edge
        const b = l.getBounds();
        L.tooltip({ permanent: true, direction: "top", className: "kind-label", offset: [0, 2] })
          .setLatLng([b.getNorth(), b.getCenter().lng]).setContent(entry.label(f.properties)).addTo(resultLayer);
      }
      l.bindTooltip(tooltipText(f.properties), { sticky: true });
    },
  }).addTo(resultLayer);
  drawLegend(doc);
  const area = doc.features.find((f) => kindOf(f) === "search_area");
  map.fitBounds((area ? L.geoJSON(area) : layer).getBounds(), { paddingTopLeft: [20, 20], paddingBottomRight: [340, 20] });
}

function tooltipText(p) {
  const kind = p.kind || "feature";
  if (kind === "waypoint") return p.index === 0 ? "start" :
    `waypoint ${p.index} · reached at ${p.t_s.toFixed(1)} s · ${p.speed_mps} m/s` +
    (p.hold_s ? ` · hover ${p.hold_s} s` : "") + (p.yaw_deg !== undefined ? ` · camera to ${Math.round(p.yaw_deg)}°` : "");
  if (kind === "look")
    return `look ${p.index} · t ${p.t_s} s · heading ${Math.round(p.heading_deg)}° · P ${(100 * p.cumulative_detection).toFixed(1)} %`;
  if (kind === "footprint") return `footprint of look ${p.look}`;
  if (kind === "transit") return `transit in · ${Math.round(p.length_m)} m · ${formatDuration(p.duration_s)}`;
  if (kind === "return") return `return to launch · ${Math.round(p.length_m)} m · ${formatDuration(p.duration_s)}`;
  if (kind === "belief_region") return `the person is in here with probability ${Math.round(100 * p.probability)} % at take-off`;
  return kind.replace(/_/g, " ");
}

/* The belief at mission start as an image over the search area, from plan.belief (separable masses, or a mass[j][i]
 * grid for a prior of regions or a mixture), or, for a sortie of a search, the posterior after the earlier sorties (plan.search.posterior: mass[j][i]). */
function heatmapLayer(doc) {
  const post = doc.plan && doc.plan.search && doc.plan.search.posterior;
  const g = post || (doc.plan && doc.plan.belief);
  const area = doc.features.find((f) => kindOf(f) === "search_area");
  if (!g || !area) return null;
  const grid = post ? post.mass : g.mass; // a full grid (a prior of regions, a mixture) or separable masses
  const cell = grid ? (i, j) => grid[j][i] : (i, j) => g.mass_x[i] * g.mass_y[j];
  const max = grid ? Math.max(...grid.flat()) : Math.max(...g.mass_x) * Math.max(...g.mass_y);
  const canvas = document.createElement("canvas");
  canvas.width = g.nx; canvas.height = g.ny;
  const ctx = canvas.getContext("2d"), img = ctx.createImageData(g.nx, g.ny);
  let painted = 0;
  for (let j = 0; j < g.ny; j++) for (let i = 0; i < g.nx; i++) {
    const v = max > 0 ? cell(i, j) / max : 0;
    const o = 4 * ((g.ny - 1 - j) * g.nx + i); // row 0 of the image is the north edge
    if (v < 0.02) continue;
    const [r, gr, b] = ramp(v);
    img.data[o] = r; img.data[o + 1] = gr; img.data[o + 2] = b; img.data[o + 3] = Math.round(255 * (0.25 + 0.6 * v));
    painted++;
  }
  ctx.putImageData(img, 0, 0);
  state.heatPainted = painted;
  const bounds = L.geoJSON(area).getBounds();
  return L.imageOverlay(canvas.toDataURL("image/png"), bounds, { className: "heatmap", opacity: 0.8, interactive: false });
}

const RAMP = [[255, 255, 204], [254, 217, 118], [253, 141, 60], [227, 26, 28], [128, 0, 38]];
function ramp(v) {
  const x = Math.min(Math.max(v, 0), 1) * (RAMP.length - 1), i = Math.min(Math.floor(x), RAMP.length - 2), t = x - i;
  return RAMP[i].map((c, k) => Math.round(c + (RAMP[i + 1][k] - c) * t));
}

function drawLegend(doc) {
  const present = new Set(doc.features.map(kindOf));
  const rows = [];
  if (doc.plan && doc.plan.belief) rows.push(`<div><i class="fill" style="background:linear-gradient(90deg,#ffffcc,#fd8d3c,#800026);border-color:#fd8d3c"></i>${doc.plan.search ? "posterior at take-off (earlier sorties found nothing)" : "belief at take-off"}</div>`);
  for (const [kind, e] of Object.entries(KINDS)) {
    if (!present.has(kind) || !e.legend) continue;
    const s = styleOf(e, { probability: 0.5, index: 1 });
    const cls = e.fill ? "fill" : e.area ? "area" : "";
    const css = e.fill ? `background:${s.fillColor};border-color:${s.color}` : e.point ? `border-color:${s.color};width:8px;height:8px;border-radius:50%;border:2px solid ${s.color}` :
      `border-top-color:${s.color}`;
    rows.push(`<div><i class="${cls}" style="${css}"></i>${e.legend}</div>`);
  }
  $("#legend").innerHTML = rows.join("");
  $("#legend").hidden = rows.length === 0;
}

function showSummary(doc) {
  const p = doc.plan;
  $("#result-body").hidden = false;
  $("#j-value").textContent = p.detection_probability.toFixed(4);
  const ideal = p.detection_probability_ideal;
  $("#j-ideal").textContent = (ideal === null || ideal === undefined) ? "" :
    ` (the paper's idealised model promised ${ideal.toFixed(4)})`;
  const b = p.belief, m = p.mission;
  const after = b ? b.t_since_last_seen_s : p.problem.t_start_s;
  $("#belief-note").textContent = `${p.algorithm}, seed ${p.seed}. ` +
    (m ? `${m.looks} photos along ${m.legs} legs, flight ${formatDuration(m.duration_s)} ` +
         `(budget ${formatDuration(m.budget_s)}). ` + sortieNote(m) : `${p.problem.looks} looks. `) +
    "First leg " + (after > 0 ? `${formatDuration(after)} after last seen` : "when last seen") +
    (b ? `: ${(100 * b.mass_in_area).toFixed(0)} % of the belief inside the area.` : ".") +
    (p.search ? ` Sortie ${p.search.sortie} of a search: conditional J ${p.search.conditional_detection_probability.toFixed(4)}` +
      ` (given the earlier sorties found nothing), P(found) after it ${p.search.cumulative_detection_probability.toFixed(4)},` +
      ` P(undetected) ${p.search.p_undetected.toFixed(4)}; the heat map is the posterior.` : "");
  showWind(p);
  drawChart(p.cumulative_detection);
  $("#uploads").hidden = state.vehicles.length === 0;
  showFleet(doc);
}

/* A fleet plan (issue 12): its vehicles' shares and separation, and one upload for the whole fleet. */
function fleetSize(doc) { return doc && doc.plan && doc.plan.fleet ? doc.plan.vehicles.length : 0; }
function showFleet(doc) {
  const k = fleetSize(doc), box = $("#fleet-note"), button = $("#fleet-upload");
  box.hidden = k === 0; button.hidden = k === 0;
  $("#vehicle-buttons").hidden = k > 0;
  if (!k) return;
  const f = doc.plan.fleet, d = f.deconfliction;
  const sep = d.min_horizontal_separation_m === null ? "never within the vertical gap" :
    `${d.min_horizontal_separation_m.toFixed(1)} m`;
  box.textContent = `${k} vehicles: ` + f.shares.map((s) => `${s.name} ${(100 * s.marginal).toFixed(1)} % ` +
    `(alone ${(100 * s.standalone).toFixed(1)} %)`).join(", ") +
    `; overlap ${(100 * f.redundancy).toFixed(2)} %; smallest separation ${sep} (${d.mode}).`;
  const enough = state.vehicles.length >= k;
  button.disabled = !enough;
  button.textContent = enough ? `fleet to ${state.vehicles.slice(0, k).join(", ")}` :
    `fleet: needs ${k} configured vehicles`;
}

async function uploadFleet() {
  const k = fleetSize(state.doc), out = $("#upload-result"), names = state.vehicles.slice(0, k);
  out.className = "hint"; out.textContent = `uploading to ${names.join(", ")}…`;
  $("#fleet-upload").disabled = true;
  try {
    const r = await api(`plans/${state.planId}/fleet/upload`, { method: "POST", body: { vehicles: names, timeout_s: 30 } });
    const ups = (r.data && r.data.uploads) || [];
    out.className = r.ok ? "ok" : "bad";
    out.textContent = ups.length ? ups.map((u) => `${u.name || u.index} → ${u.vehicle}: ${u.result}`).join("; ") :
      detailText(r.data) || `HTTP ${r.status}`;
  } finally {
    $("#fleet-upload").disabled = false;
  }
}

/* The whole sortie of plan.mission (issue 21): take-off to landing, against the battery when one was given. */
function sortieNote(m) {
  if (m.total_s === undefined || m.total_s === null) return "";
  const parts = [`climb ${formatDuration(m.climb_s)}`];
  if (m.transit_s > 0) parts.push(`transit ${formatDuration(m.transit_s)} (${Math.round(m.transit_m)} m)`);
  parts.push(`search ${formatDuration(m.search_s)}`, `return ${formatDuration(m.return_s)}`,
             `landing ${formatDuration(m.descent_s)}`);
  const battery = m.endurance_s === null || m.endurance_s === undefined ? "" :
    `; battery ${formatDuration(m.endurance_s)}, ${formatDuration(m.endurance_left_s)} left on landing ` +
    `(reserve ${formatDuration(m.reserve_s)})`;
  return `Sortie ${formatDuration(m.total_s)} from take-off to landing: ${parts.join(", ")}${battery}. `;
}

function formatDuration(s) {
  if (s < 90) return `${Math.round(s)} s`;
  if (s < 5400) return `${Math.round(s / 60)} min`;
  return `${(s / 3600).toFixed(1)} h`;
}

/* Cumulative detection probability P_k over the looks, as SVG. */
function drawChart(curve) {
  const svg = $("#chart"), W = 300, H = 130, l = 40, r = 8, t = 14, b = 22;
  const n = curve.length, top = niceCeil(Math.max(...curve, 1e-6));
  const x = (k) => l + ((W - l - r) * k) / Math.max(n, 1), y = (v) => H - b - ((H - t - b) * v) / top;
  const pts = [[x(0), y(0)], ...curve.map((v, k) => [x(k + 1), y(v)])];
  const line = pts.map(([a, c]) => `${a.toFixed(1)},${c.toFixed(1)}`).join(" ");
  const pct = (v) => `${(100 * v).toFixed(top < 0.05 ? 1 : 0)} %`;
  svg.innerHTML = `
    <text x="${l}" y="10">cumulative detection probability</text>
    <line x1="${l}" y1="${y(0)}" x2="${W - r}" y2="${y(0)}" stroke="#9aa5ae"/>
    <line x1="${l}" y1="${t}" x2="${l}" y2="${y(0)}" stroke="#9aa5ae"/>
    <line x1="${l}" y1="${y(top)}" x2="${W - r}" y2="${y(top)}" stroke="#e3e6e9"/>
    <line x1="${l}" y1="${y(top / 2)}" x2="${W - r}" y2="${y(top / 2)}" stroke="#e3e6e9"/>
    <text x="${l - 4}" y="${y(0) + 3}" text-anchor="end">0</text>
    <text x="${l - 4}" y="${y(top / 2) + 3}" text-anchor="end">${pct(top / 2)}</text>
    <text x="${l - 4}" y="${y(top) + 3}" text-anchor="end">${pct(top)}</text>
    <text x="${x(0)}" y="${H - 8}" text-anchor="middle">0</text>
    <text x="${x(n)}" y="${H - 8}" text-anchor="end">look ${n}</text>
    <polygon points="${line} ${x(n)},${y(0)}" fill="#1565c0" fill-opacity="0.12"/>
    <polyline class="curve" points="${line}" fill="none" stroke="#1565c0" stroke-width="2"/>`;
}
function niceCeil(v) {
  const p = Math.pow(10, Math.floor(Math.log10(v)));
  return [1, 2, 2.5, 5, 10].map((f) => f * p).find((s) => s >= v * 1.0001) || 10 * p;
}

// ------------------------------------------------------------------ files and upload
const FILES = {
  geojson: { path: (id) => `plans/${id}.geojson`, name: (id) => `pde-${id}.geojson` },
  plan: { path: (id) => `plans/${id}/mission.plan`, name: (id) => `pde-${id}-mission.plan` },
  waypoints: { path: (id) => `plans/${id}/mission.waypoints`, name: (id) => `pde-${id}-mission.waypoints` },
  gpx: { path: (id) => `plans/${id}/path.gpx`, name: (id) => `pde-${id}-path.gpx` },
  kml: { path: (id) => `plans/${id}/path.kml`, name: (id) => `pde-${id}-path.kml` },
  wpml: { path: (id) => `plans/${id}/mission.kmz`, name: (id) => `pde-${id}-mission.kmz`, single: true },
  litchi: { path: (id) => `plans/${id}/mission.litchi.csv`, name: (id) => `pde-${id}-mission.litchi.csv`, single: true },
  caltopo: { path: (id) => `plans/${id}/sortie.caltopo.json`, name: (id) => `pde-${id}-sortie.caltopo.json`, single: true },
};

async function download(kind) {
  const id = state.planId, f = FILES[kind];
  const autopilot = $("#autopilot").value;
  const query = kind === "plan" || kind === "waypoints" ? `?autopilot=${autopilot}`
    : kind === "wpml" ? `?drone=${$("#dji-drone").value}` : "";
  const k = kind === "geojson" ? 0 : fleetSize(state.doc);
  if (k && f.single) { showResultError("DJI, Litchi and CalTopo files are for one-vehicle plans (not fleets) yet"); return; }
  if (k) { // a fleet: one file per vehicle, /plans/{id}/vehicles/{i}/...
    for (let i = 0; i < k; i++) {
      const name = f.name(id).replace(`pde-${id}`, `pde-${id}-v${i}`);
      await save(f.path(id).replace(`plans/${id}/`, `plans/${id}/vehicles/${i}/`) + query, name);
    }
    return;
  }
  await save(f.path(id) + query, f.name(id));
}

async function save(path, filename) {
  const res = await api(path, { raw: true }); // fetched (not a link) so the token goes with it
  if (!res.ok) { showResultError(`download failed: HTTP ${res.status}`); return; }
  const url = URL.createObjectURL(await res.blob());
  const a = document.createElement("a");
  a.href = url; a.download = filename;
  document.body.appendChild(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

async function upload(vehicle, button) {
  const out = $("#upload-result");
  out.className = "hint"; out.textContent = `uploading to ${vehicle}…`;
  $$("#vehicle-buttons button").forEach((b) => (b.disabled = true));
  try {
    const r = await api(`plans/${state.planId}/upload`, { method: "POST",
      body: { vehicle, autopilot: $("#autopilot").value, timeout_s: 30 } });
    if (r.ok) {
      out.className = "ok";
      out.textContent = `${vehicle}: mission accepted (${r.data.items} items, ${r.data.elapsed_s} s)`;
    } else {
      out.className = "bad";
      out.textContent = `${vehicle}: ${detailText(r.data) || "HTTP " + r.status}`;
    }
  } finally {
    $$("#vehicle-buttons button").forEach((b) => (b.disabled = false));
  }
}

function renderVehicles() {
  const box = $("#vehicle-buttons");
  box.innerHTML = "";
  for (const name of state.vehicles) {
    const b = document.createElement("button");
    b.type = "button"; b.textContent = `to ${name}`; b.dataset.vehicle = name;
    b.onclick = () => upload(name, b);
    box.appendChild(b);
  }
}

// ------------------------------------------------------------------ plan list
async function refreshList() {
  const r = await api("plans?limit=50");
  if (!r.ok) return;
  const list = $("#plan-list");
  list.innerHTML = "";
  for (const p of r.data.items) {
    const li = document.createElement("li");
    li.dataset.id = p.id;
    li.classList.toggle("current", p.id === state.planId);
    const when = new Date(p.created_at).toLocaleString([], { month: "short", day: "numeric", hour: "2-digit", minute: "2-digit" });
    const j = p.detection_probability === null ? "" : `J ${p.detection_probability.toFixed(4)}`;
    li.innerHTML = `<span class="name"></span><span class="badge ${p.status}">${p.status}</span>
      <span class="meta">${when}</span><span class="meta">${j}</span>`;
    li.querySelector(".name").textContent = p.name || `plan ${p.id.slice(0, 8)}`;
    li.onclick = () => openPlan(p.id, { fill: true });
    list.appendChild(li);
  }
  $("#plan-count").textContent = r.data.total ? `(${r.data.total})` : "";
  $("#plan-list-empty").hidden = r.data.items.length > 0;
}

// ------------------------------------------------------------------ presets
function applyPreset(name) {
  const p = state.scenarios.find((s) => s.name === name);
  if (!p) return;
  setField("uav.altitude_m", p.altitude_m);
  setField("uav.max_speed_mps", p.uav_speed_mps);
  setField("looks", p.looks);
  setField("camera.hfov_deg", 80); setField("camera.vfov_deg", 60); setField("camera.tilt_deg", 30);
  setField("target.speed_mps", p.target_speed_mps);
  setField("target.course_deg", round(p.target_heading_deg_compass, 3));
}

// ------------------------------------------------------------------ health
async function refreshHealth() {
  const el = $("#health");
  try {
    const r = await fetch("healthz", { headers: state.token ? { Authorization: `Bearer ${state.token}` } : {} });
    const h = await r.json();
    const busy = (h.workers || []).some((w) => w.state === "busy");
    const starting = h.status === "starting"; // no worker ready yet: one loads (or compiles) the planner
    el.textContent = r.ok ? (busy ? "worker busy" : "worker ready") : starting ? "planner warming up" : "no worker";
    el.className = `badge ${r.ok ? "ok" : starting ? "queued" : "bad"}`;
    el.title = r.ok ? `${h.workers.length} worker(s)` : h.detail || "";
    el.dataset.status = h.status || "";
    clearTimeout(state.healthPoll); // until a worker is ready, ask again every few seconds
    if (starting) state.healthPoll = setTimeout(refreshHealth, 3000);
  } catch (_) {
    el.textContent = "server unreachable"; el.className = "badge bad";
  }
}

// ------------------------------------------------------------------ start
async function init() {
  state.config = await (await fetch("ui/config")).json();
  $("#token-button").hidden = !state.config.token_required;
  $("#token-button").onclick = () => askToken();
  setupMap();
  setMode(null);
  $$(".tab").forEach((t) => (t.onclick = () => {
    $$(".tab").forEach((x) => x.classList.toggle("active", x === t));
    $$(".panel").forEach((p) => (p.hidden = p.dataset.panel !== t.dataset.tab));
  }));
  $$(".mode").forEach((b) => (b.onclick = () => setMode(state.mode === b.dataset.mode ? null : b.dataset.mode)));
  form.addEventListener("submit", submitPlan);
  form.addEventListener("change", (e) => { if (e.target.dataset.path) drawForm(); });
  form.addEventListener("input", (e) => { if ((e.target.dataset.path || "").startsWith("wind.")) drawWind(); });
  $("#cancel-button").onclick = cancelPlan;
  $$("[data-download]").forEach((b) => (b.onclick = () => download(b.dataset.download)));
  $("#fleet-upload").onclick = uploadFleet;
  $("#preset").onchange = (e) => applyPreset(e.target.value);

  if (state.config.token_required && !state.token) await askToken();
  const sc = await api("scenarios");
  if (sc.ok) {
    state.scenarios = sc.data.scenarios; state.algorithms = sc.data.algorithms;
    const algo = field("optimizer.algorithm");
    const best = "flyable_pde";  // plans what the vehicle will really fly
    for (const a of state.algorithms) algo.add(new Option(a + (a === best ? " (recommended)" : ""), a));
    algo.value = state.algorithms.includes(best) ? best : "pde";
    for (const s of state.scenarios) $("#preset").add(new Option(s.description, s.name));
  }
  const v = await api("vehicles");
  state.vehicles = v.ok ? v.data.vehicles : [];
  renderVehicles();
  await refreshList();
  refreshHealth();
  setInterval(refreshHealth, 10000);
  setMode("lkp");
  state.ready = true;
}

init();
