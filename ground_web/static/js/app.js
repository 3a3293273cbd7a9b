// Entry point: builds the map and the panels, asks for the operator token once, and keeps the
// live link to the ground station open.

import { api, getToken, setToken, setUnauthorizedHandler } from "./api.js";
import { AlertsPanel } from "./alerts_panel.js";
import { FencePanel } from "./fence_panel.js";
import { FlightsPanel } from "./flights_panel.js";
import { FlyPanel } from "./fly_panel.js";
import { coveredLayer, fenceLayer, flightLayer, planLayer, startLayer, vehicleLayer } from "./layers.js";
import { LiveLink, VehicleStore } from "./live.js";
import { MapView } from "./map.js";
import { PlanPanel } from "./plan_panel.js";
import { TilesPanel } from "./tiles_panel.js";
import { geojsonPoints } from "./projection.js";
import { TokenPanel } from "./token_panel.js";
import { $, toast } from "./ui.js";

const map = new MapView($("map"), { readout: $("map-readout"), attribution: $("map-attribution") });
const store = new VehicleStore();

const layers = {
  fence: map.addLayer(fenceLayer()),
  covered: map.addLayer(coveredLayer(store)), // under the path: what is left stays in full
  plan: map.addLayer(planLayer()),
  mission: map.addLayer(planLayer()), // the selected vehicle's mission, in the Fly view
  flight: map.addLayer(flightLayer()),
  start: map.addLayer(startLayer()),
  vehicles: map.addLayer(vehicleLayer(store)),
};
let activeTab = "plan";

// ---------- panels ----------
const planPanel = new PlanPanel(map, {
  onPlan: (plan) => {
    layers.plan.plan = plan;
    redraw();
  },
  onSent: (vehicleId) => {
    flyPanel.select(vehicleId);
    showTab("fly");
  },
  isOnline: (vehicleId) => store.linkState(store.vehicles.get(vehicleId)) !== "offline",
  vehicle: (vehicleId) => store.vehicles.get(vehicleId) || null,
});
planPanel.onStart = (point) => {
  layers.start.point = point;
  redraw();
};

const fencePanel = new FencePanel(map, {
  onFence: (fence, fit) => {
    if (fence && fit) fitTo(geojsonPoints(fence.geometry));
    if (fence) {
      const pts = geojsonPoints(fence.geometry);
      const lat = pts.reduce((s, p) => s + p[0], 0) / pts.length;
      const lon = pts.reduce((s, p) => s + p[1], 0) / pts.length;
      map.setGridOrigin(lat, lon); // grid labels read as metres from the field's middle
    }
    planPanel.setFence(fence);
    redraw();
  },
});

const flyPanel = new FlyPanel(map, store, { getPlan: () => planPanel.plan });
new AlertsPanel(store);
new TokenPanel($("fly-vehicle"));

const flightsPanel = new FlightsPanel({
  onFlight: (flight) => {
    layers.flight.flight = flight;
    if (flight) fitTo([...geojsonPoints(flight.fence), ...geojsonPoints(flight.planned_path), ...geojsonPoints(flight.flown_track)]);
    redraw();
  },
});

// ---------- tabs ----------
const TABS = ["plan", "fly", "flights"];
function showTab(name) {
  activeTab = name;
  if (name !== "fly") flyPanel.setFollow(false); // following belongs to the Fly view's map
  for (const tab of TABS) {
    $(`tab-${tab}`).setAttribute("aria-selected", String(tab === name));
    $(`tab-${tab}`).tabIndex = tab === name ? 0 : -1;
    $(`panel-${tab}`).hidden = tab !== name;
  }
  document.querySelector(".sidebar").scrollTop = 0;
  if (name === "flights") flightsPanel.refresh();
  redraw();
}
for (const tab of TABS) $(`tab-${tab}`).addEventListener("click", () => showTab(tab));
// Arrow keys move between tabs, as the ARIA tabs pattern expects.
document.querySelector(".tabs").addEventListener("keydown", (e) => {
  const step = { ArrowRight: 1, ArrowLeft: -1 }[e.key];
  if (!step) return;
  const next = TABS[(TABS.indexOf(activeTab) + step + TABS.length) % TABS.length];
  showTab(next);
  $(`tab-${next}`).focus();
});

// ---------- map content ----------
function selectedVehicle() {
  return store.vehicles.get(flyPanel.vehicleId) || null;
}

function redraw() {
  const v = selectedVehicle();
  // In the fly view the fence is the one of the mission flown (the page may have been opened
  // mid-flight, with no fence picked in the plan view).
  const missionFence = activeTab === "fly" && v && v.plan && v.plan.fence;
  layers.fence.feature = missionFence || (fencePanel.fence ? fencePanel.fence.geometry : null);
  layers.fence.visible = activeTab !== "flights";
  layers.plan.visible = activeTab === "plan";
  layers.start.visible = activeTab === "plan";
  layers.mission.visible = activeTab === "fly";
  layers.covered.visible = activeTab === "fly";
  layers.covered.vehicleId = v ? v.id : null;
  layers.mission.plan = v ? v.plan : null;
  layers.flight.visible = activeTab === "flights";
  layers.vehicles.visible = activeTab !== "flights";
  layers.vehicles.ghost = activeTab === "plan";
  map.requestRender();
  describeMap();
}

/** The canvas's accessible name says what is drawn, so the map is not a blank image to a screen reader. */
function describeMap() {
  const parts = [];
  const fence = fencePanel.fence;
  if (fence && layers.fence.visible && activeTab === "plan") parts.push(`fence ${fence.name || fence.id} (${fence.area_ha?.toFixed(2)} ha)`);
  const plan = layers.plan.visible ? layers.plan.plan : layers.mission.visible ? layers.mission.plan : null;
  if (plan) parts.push(`planned path with ${plan.metrics?.lines} lines and ${(plan.turning_points || []).length} turning points`);
  if (layers.vehicles.visible) {
    for (const v of store.vehicles.values()) {
      const t = v.telemetry;
      if (t && Number.isFinite(t.lat)) parts.push(`vehicle ${v.id} at ${t.lat.toFixed(6)}, ${t.lon.toFixed(6)} heading ${Math.round(t.heading_deg ?? 0)}°, flown track ${v.trail.length} points`);
    }
  }
  if (layers.covered.visible) {
    const lines = (layers.mission.plan?.segments || []).filter((seg) => seg.kind === "line").length;
    const covered = layers.covered.covered().length;
    if (lines) parts.push(`covered: ${covered} of ${lines} lines (the line in flight counts once begun)`);
  }
  const f = layers.flight.visible ? layers.flight.flight : null;
  if (f) parts.push(`flight ${f.id}: planned path and flown track of ${geojsonPoints(f.flown_track).length} points${f.captures ? `, ${f.captures.footprints.features.length} photo footprints` : ""}`);
  $("map").setAttribute("aria-label", parts.length ? `Map: ${parts.join("; ")}` : "Map: empty");
}

function fitTo(points) {
  if (points.length) map.fit(points);
}

function fitContent() {
  const pts = [];
  if (layers.flight.visible && layers.flight.flight) {
    pts.push(...geojsonPoints(layers.flight.flight.planned_path), ...geojsonPoints(layers.flight.flight.flown_track));
  } else {
    if (layers.fence.feature) pts.push(...geojsonPoints(layers.fence.feature));
    const plan = activeTab === "fly" ? layers.mission.plan : layers.plan.plan;
    if (plan && plan.path) pts.push(...geojsonPoints(plan.path));
    for (const v of store.vehicles.values()) {
      if (v.telemetry && Number.isFinite(v.telemetry.lat)) pts.push([v.telemetry.lat, v.telemetry.lon]);
    }
  }
  fitTo(pts);
}

$("zoom-in").addEventListener("click", () => map.zoomAt(1.6));
$("zoom-out").addEventListener("click", () => map.zoomAt(1 / 1.6));
$("zoom-fit").addEventListener("click", fitContent);
$("tiles-toggle").addEventListener("click", (e) => {
  map.setTilesOn(!map.tilesOn);
  e.currentTarget.setAttribute("aria-pressed", String(map.tilesOn));
});

// The browser keeps tiles for a while (Cache-Control): after an upload the tile URLs change, so
// the map asks for the new file's tiles at once, also after a reload.
const TILES_STAMP_KEY = "fieldInspection.tilesStamp";

/** Draw the station's tiles (/api/config's `tiles`), turned on, with the toggle shown. */
function useTiles(tiles) {
  if (!tiles?.url) return;
  const stamp = localStorage.getItem(TILES_STAMP_KEY);
  // always the station's /tiles: it answers from an MBTiles file, its cache or the upstream
  map.setTileUrl(stamp ? `${tiles.url}?v=${encodeURIComponent(stamp)}` : tiles.url, tiles);
  const toggle = $("tiles-toggle");
  toggle.hidden = false;
  toggle.setAttribute("aria-pressed", "true");
}

const tilesPanel = new TilesPanel({
  onTiles: (tiles) => {
    localStorage.setItem(TILES_STAMP_KEY, String(Date.now()));
    useTiles(tiles);
  },
});

// ---------- live vehicles ----------
store.seedTrail = async (vehicle) => {
  // joining mid-flight: start the trail with what was flown before this page opened
  const flight = await api.get(`/api/flights/${encodeURIComponent(vehicle.flight_id)}`);
  return geojsonPoints(flight.flown_track);
};

let firstVehicleFix = true;
store.subscribe((kind, id) => {
  const v = store.vehicles.get(id);
  if (v && v.mission && v.mission.plan_id && (!v.plan || v.plan.id !== v.mission.plan_id)) {
    const planId = v.mission.plan_id;
    v.plan = { id: planId }; // a placeholder so the plan is fetched once
    api.get(`/api/plans/${encodeURIComponent(planId)}`).then((plan) => {
      if (v.mission && v.mission.plan_id === planId) {
        v.plan = plan;
        redraw();
      }
    }).catch(() => {});
  }
  if (kind === "telemetry" && firstVehicleFix && !fencePanel.fence && v?.telemetry && Number.isFinite(v.telemetry.lat)) {
    firstVehicleFix = false; // nothing else to look at yet: show where the vehicle is
    map.centerOn(v.telemetry.lat, v.telemetry.lon);
  }
  if (kind === "vehicle") planPanel.updateSendButton();
  redraw();
});

const liveStatus = $("live-status");
const link = new LiveLink(store, {
  tokenProvider: getToken,
  onStatus: (state) => {
    liveStatus.className = `pill ${state === "online" ? "pill-on" : state === "connecting" ? "pill-wait" : "pill-off"}`;
    liveStatus.textContent = `Live: ${state === "online" ? "connected" : state === "connecting" ? "reconnecting" : "offline"}`;
  },
  onAuthFailed: (reason) => askToken(`The live link refused the token: ${reason}`),
});

// ---------- token ----------
let asking = null;
function askToken(message = "") {
  if (asking) return asking;
  const dialog = $("token-dialog");
  const input = $("token-input");
  $("token-error").textContent = message;
  input.value = "";
  dialog.showModal();
  input.focus();
  asking = new Promise((resolve) => {
    const onSubmit = async (e) => {
      e.preventDefault();
      const token = input.value.trim();
      if (!token) {
        $("token-error").textContent = "Enter the operator token.";
        return;
      }
      setToken(token);
      try {
        await api.get("/api/vehicles"); // proves the token before it is kept
      } catch (err) {
        setToken("");
        $("token-error").textContent = err.status === 401 ? "The ground station refused this token." : err.message;
        return;
      }
      $("token-form").removeEventListener("submit", onSubmit);
      dialog.close();
      asking = null;
      resolve(token);
      start();
    };
    $("token-form").addEventListener("submit", onSubmit);
    $("token-cancel").onclick = () => {
      if (getToken()) {
        $("token-form").removeEventListener("submit", onSubmit);
        dialog.close();
        asking = null;
      }
    };
  });
  return asking;
}
// If the ground station restarts with a new token, ask again instead of failing silently.
setUnauthorizedHandler(() => {
  setToken("");
  link.close();
  askToken("The ground station refused the stored token; enter the current one.");
});
$("token-button").addEventListener("click", () => askToken());
// Escape must not leave the dialog open-less without a token
$("token-dialog").addEventListener("cancel", (e) => {
  if (!getToken()) e.preventDefault();
});

// ---------- start ----------
let openedNewestPlan = false;

/** Open on the newest stored plan (the demo's, or the operator's last one) with its field. */
async function openNewestPlan() {
  if (openedNewestPlan || fencePanel.fence) return;
  openedNewestPlan = true;
  const [newest] = await api.get("/api/plans?limit=1");
  if (!newest) return;
  const plan = await api.get(`/api/plans/${encodeURIComponent(newest.id)}`);
  let fence;
  try {
    fence = await api.get(`/api/fences/${encodeURIComponent(plan.fence_id)}`);
  } catch (err) {
    if (err.status === 404) return; // its fence was deleted since: start empty
    throw err;
  }
  if (fencePanel.fence) return; // the operator picked a field meanwhile
  planPanel.showStored(plan);
  await fencePanel.use(fence, true);
}

async function start() {
  try {
    const [vehicles] = await Promise.all([api.get("/api/vehicles"), fencePanel.refreshList()]);
    for (const v of vehicles) store.applyVehicle(v);
  } catch (err) {
    if (err.status !== 401) toast(err.message, "error");
    return;
  }
  link.reconnect();
  openNewestPlan().catch((err) => toast(`Newest plan: ${err.message}`, "error"));
}

async function boot() {
  try {
    const config = await api.get("/api/config");
    for (const warning of config.tiles?.warnings || []) toast(`Map tiles: ${warning}`);
    tilesPanel.show(config.tiles);
    if (config.tile_url) useTiles({ ...config.tiles, url: config.tile_url });
    if (config.version) $("server-version").textContent = `v${config.version}`;
    // "Wait for pilot" unless this station's vehicles have none (the demo's simulated one).
    if (config.default_start_behaviour) $("send-start").value = config.default_start_behaviour;
    // The plan form starts from the API's defaults: the page keeps none of its own.
    if (config.plan_defaults) planPanel.showDefaults(config.plan_defaults);
  } catch (err) {
    toast(`Configuration: ${err.message}`, "error");
  }
  showTab("plan");
  if (getToken()) start();
  else askToken();
}

boot();
