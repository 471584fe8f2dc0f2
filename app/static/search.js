/* The "Search" tab of the map page: a search of several sorties (docs/searches.md).
 *
 * Start a search from the form's incident (last known position, last seen time, drift, area,
 * camera, grid); plan each sortie from the form's UAV, looks and planner with a take-off time;
 * say what each sortie flew (as planned, or its flight log); the standing of the search. A
 * sortie's plan opens in the result card like any plan: its GeoJSON brings the posterior heat
 * map at its start and the earlier sorties' tracks and footprints (app.js draws them).
 * Uses app.js's helpers (api, formRequest, showErrors, openPlan, $). */
"use strict";

const search = { id: null, view: null };
window.pdeSearch = search;

const INCIDENT_FIELDS = ["name", "last_seen", "last_known", "search_area", "target", "camera", "grid"];
const SORTIE_FIELDS = ["uav", "looks", "dt_s", "optimizer"];

function pick(obj, keys) {
  const out = {};
  for (const k of keys) if (obj[k] !== undefined) out[k] = obj[k];
  return out;
}

function searchMessage(text, ok = false) {
  const el = $("#search-message");
  el.hidden = !text; el.textContent = text || ""; el.className = ok ? "hint" : "field-error";
}

async function startSearch() {
  const req = formRequest();
  if (typeof req.last_seen !== "string") {
    searchMessage("A search needs the time the person was last seen: choose \"time (ISO 8601, with zone)\" and " +
                  "give it (e.g. 2026-12-14T09:20:00+07:00).");
    return;
  }
  const r = await api("searches", { method: "POST", body: pick(req, INCIDENT_FIELDS) });
  if (r.status === 422) { showErrors(r.data.detail); searchMessage("See the fields marked in the New plan tab."); return; }
  if (!r.ok) { searchMessage(detailText(r.data) || `HTTP ${r.status}`); return; }
  clearErrors();
  searchMessage("");
  await openSearch(r.data.id);
}

async function openSearch(id) {
  const r = await api(`searches/${id}`);
  if (!r.ok) { searchMessage(detailText(r.data)); return; }
  search.id = id; search.view = r.data;
  renderSearch();
}

async function refreshSearch() { if (search.id) await openSearch(search.id); }

const pct = (v) => (v === null || v === undefined ? "—" : `${(100 * v).toFixed(1)} %`);

function renderSearch() {
  const v = search.view;
  $("#search-none").hidden = !!v;
  $("#search-current").hidden = !v;
  if (!v) return;
  $("#search-title").textContent = v.name || `search ${v.id.slice(0, 8)}`;
  const s = v.standing;
  $("#search-standing").textContent = `last seen ${v.last_seen} · after ${v.sorties.length} sortie(s), ` +
    `${s.flown_looks} looks flown: P(found) ${pct(s.cumulative_detection_probability)}, ` +
    `P(undetected) ${pct(s.p_undetected)}, of it still in the area ${pct(s.p_undetected_in_area)}`;
  const list = $("#sortie-list");
  list.innerHTML = "";
  for (const so of v.sorties) {
    const li = document.createElement("li");
    li.dataset.number = so.number;
    const res = so.result;
    const numbers = res ? `conditional J ${pct(res.conditional_detection_probability)} · P(found) after it ` +
      `${pct(res.cumulative_detection_probability)}` : "";
    li.innerHTML = `<span class="name">sortie ${so.number}</span><span class="badge ${so.status}">${so.status}</span>
      <span class="meta">take-off ${so.takeoff}</span><span class="meta numbers"></span>
      <div class="flown"></div>`;
    li.querySelector(".numbers").textContent = numbers;
    li.querySelector(".name").onclick = () => openPlan(so.plan_id);
    const flown = li.querySelector(".flown");
    if (so.flown) {
      flown.textContent = `flown: ${so.flown.source}${so.flown.filename ? " " + so.flown.filename : ""}, ` +
        `${so.flown.looks} looks (sha256 ${so.flown.sha256.slice(0, 12)}…)`;
    } else {
      const asPlanned = document.createElement("button");
      asPlanned.type = "button"; asPlanned.textContent = "flown as planned"; asPlanned.className = "as-planned";
      asPlanned.disabled = so.status !== "succeeded";
      asPlanned.onclick = () => recordAsPlanned(so.number);
      const file = document.createElement("input");
      file.type = "file"; file.className = "log-file"; file.accept = ".tlog,.bin,.ulg,.gpx";
      file.title = "the sortie's flight log";
      file.onchange = () => file.files.length && uploadLog(so.number, file.files[0]);
      flown.append(asPlanned, " or log ", file);
    }
    list.appendChild(li);
  }
  const open = v.sorties.some((so) => !so.flown);
  $("#sortie-button").disabled = open;
  $("#sortie-hint").textContent = open ? "Say what the last sortie flew before planning the next." : "";
}

async function planSortie() {
  const req = formRequest();
  const body = pick(req, SORTIE_FIELDS);
  const takeoff = $("#sortie-takeoff").value.trim();
  body.takeoff = takeoff || new Date().toISOString();
  const r = await api(`searches/${search.id}/sorties`, { method: "POST", body });
  if (r.status === 422) {
    const general = r.data.detail.filter((e) => e.loc.join(".") === "body.takeoff");
    if (general.length) searchMessage(`take-off: ${general[0].msg}`); else { showErrors(r.data.detail); searchMessage("See the fields marked in the New plan tab."); }
    return;
  }
  if (!r.ok) { searchMessage(detailText(r.data) || `HTTP ${r.status}`); return; }
  searchMessage("");
  await refreshSearch();
  openPlan(r.data.plan_id);
  watchSortie(r.data.plan_id);
}

/* Refresh the search once the sortie's plan has finished (the result card polls the plan itself). */
function watchSortie(planId) {
  const tick = async () => {
    const r = await api(`plans/${planId}`);
    if (r.ok && ["queued", "running"].includes(r.data.status)) { setTimeout(tick, 1000); return; }
    refreshSearch();
  };
  setTimeout(tick, 1000);
}

async function recordAsPlanned(number) {
  const r = await api(`searches/${search.id}/sorties/${number}/flown`, { method: "POST", body: { as_planned: true } });
  if (!r.ok) { searchMessage(detailText(r.data) || `HTTP ${r.status}`); return; }
  searchMessage(`sortie ${number}: ${r.data.flown.looks} looks recorded as planned`, true);
  refreshSearch();
}

async function uploadLog(number, file) {
  const headers = { "Content-Type": "application/octet-stream" };
  if (state.token) headers["Authorization"] = `Bearer ${state.token}`;
  const res = await fetch(`searches/${search.id}/sorties/${number}/log?filename=${encodeURIComponent(file.name)}`,
    { method: "POST", headers, body: await file.arrayBuffer() });
  const data = await res.json();
  if (!res.ok) { searchMessage(`${file.name}: ${detailText(data) || "HTTP " + res.status}`); refreshSearch(); return; }
  const rep = data.report;
  searchMessage(`${file.name}: ${rep.looks} looks (${rep.source}), ${rep.samples} samples, ` +
    `${rep.gaps.length} gap(s), ${rep.time_span_utc.join(" .. ")}`, true);
  refreshSearch();
}

function initSearch() {
  $("#search-start").onclick = startSearch;
  $("#sortie-button").onclick = planSortie;
  renderSearch();
}

initSearch();
