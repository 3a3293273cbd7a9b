// Plan panel: parameters -> POST /api/plans (debounced, latest request wins), metrics, exports,
// and sending the plan to a vehicle.

import { api, saveBlob } from "./api.js";
import { PickPointTool } from "./draw_tool.js";
import { duration, fixed, latLon, metres, percent } from "./format.js";
import { $, confirmAction, debounce, fillTable, setStatus, toast } from "./ui.js";

const REPLAN_DELAY_MS = 350;
const START_TEXT = {
  wait_for_pilot: "waits for the pilot to take off and switch to offboard",
  arm_and_takeoff: "arms and takes off by itself",
};
const END_TEXT = { hold: "holds position", return: "returns to launch", land: "lands" };

/** Read a number input; null when empty, NaN when not a number. */
function num(id) {
  const raw = $(id).value.trim();
  return raw === "" ? null : Number(raw);
}

/** Show `bearing` (a number, or "auto" / none for automatic) and the fields the choices allow. */
function showChoices(bearing) {
  $("p-turn-margin").disabled = $("p-flight").value !== "stop-free";
  const auto = bearing === "auto" || bearing === null || bearing === undefined;
  $("p-direction-mode").value = auto ? "auto" : "bearing";
  $("p-bearing").disabled = auto;
  if (!auto) $("p-bearing").value = String(bearing);
}

export class PlanPanel {
  constructor(map, { onPlan, onSent, isOnline, vehicle }) {
    this.map = map;
    this.isOnline = isOnline; // (vehicleId) => bool: sending needs an open link
    this.vehicle = vehicle; // (vehicleId) => the live vehicle (phase, mission) or null
    this.onPlan = onPlan; // (plan | null) => void
    this.onSent = onSent; // (vehicleId) => void
    this.fence = null;
    this.plan = null;
    this.start = null;
    this.seq = 0;
    this.inflight = null;
    this.stored = null; // a stored plan to show as it is when its fence arrives
    this.keepStored = false; // the plan shown is a stored one the operator has not edited
    this.status = $("plan-state");
    this.schedule = debounce(() => this.replan(), REPLAN_DELAY_MS);
    this.bind();
  }

  bind() {
    const form = $("plan-form");
    form.addEventListener("input", () => this.edited());
    form.addEventListener("submit", (e) => e.preventDefault());
    $("p-direction-mode").addEventListener("change", () => {
      $("p-bearing").disabled = $("p-direction-mode").value === "auto";
      this.edited();
    });
    $("p-flight").addEventListener("change", () => {
      $("p-turn-margin").disabled = $("p-flight").value !== "stop-free";
      this.edited();
    });
    $("start-pick").addEventListener("click", () => this.pickStart());
    $("start-clear").addEventListener("click", () => this.setStart(null));
    $("send-vehicle").addEventListener("change", () => {
      this.updateSendButton();
      // the default start is the vehicle's position (a stored plan keeps the one it was made from)
      if (!this.start && !this.keepStored) this.schedule();
    });
    for (const btn of document.querySelectorAll("[data-export]")) {
      btn.addEventListener("click", () => this.export(btn.dataset.export));
    }
    $("send-form").addEventListener("submit", (e) => {
      e.preventDefault();
      this.send();
    });
  }

  /** The operator changed a parameter: from now on the plan follows the form. */
  edited() {
    this.keepStored = false;
    this.schedule();
  }

  setFence(fence) {
    this.fence = fence;
    const stored = this.stored;
    this.stored = null;
    this.keepStored = Boolean(fence && stored && stored.fence_id === fence.id);
    if (!fence) {
      this.setPlan(null);
      setStatus(this.status, "Load or draw a fence to plan.");
      return;
    }
    if (stored && stored.fence_id === fence.id) {
      // The plan already exists: show it as it was made, re-plan only when a field changes.
      this.setPlan(stored);
      setStatus(this.status, `Stored plan ${stored.id} (${new Date(stored.created_at).toLocaleString([], { hour12: false })}): ${stored.metrics.lines} lines at ${fixed(stored.direction_bearing_deg, 1)}°. Change a field to re-plan.`);
      return;
    }
    this.replan();
  }

  /** Fill the form with the API's own defaults (/api/config's `plan_defaults`), by field name. */
  showDefaults(defaults) {
    const form = $("plan-form");
    for (const [name, value] of Object.entries(defaults)) {
      const field = form.elements.namedItem(name);
      if (field && name !== "bearing_deg") field.value = String(value);
    }
    showChoices(defaults.bearing_deg);
  }

  /** Fill the form from a stored plan's parameters; its fence is loaded next (see setFence). */
  showStored(plan) {
    const p = plan.params || {};
    const set = (id, value) => {
      if (value !== undefined && value !== null) $(id).value = String(value);
    };
    set("p-width", p.width_m);
    set("p-margin", p.margin_m);
    set("p-vmax", p.v_max_m_s);
    set("p-amax", p.a_max_m_s2);
    set("p-alt", p.altitude_m);
    set("p-mode", p.mode);
    set("p-flight", p.flight_style ?? "rest-to-rest");
    set("p-turn-margin", p.turn_margin_m ?? 0);
    showChoices(p.bearing_deg);
    // A start the server took from the vehicle's position is the vehicle's position again.
    this.start = p.start && !p.vehicle_id ? { lat: p.start.lat, lon: p.start.lon } : null;
    $("start-clear").disabled = !this.start;
    this.labelStart();
    this.onStart?.(this.start);
    this.stored = plan;
  }

  params() {
    const bearingMode = $("p-direction-mode").value;
    const p = {
      fence_id: this.fence.id,
      width_m: num("p-width"),
      bearing_deg: bearingMode === "auto" ? "auto" : num("p-bearing"),
      margin_m: num("p-margin") ?? 0,
      headland_passes: num("p-headland") ?? 0,
      v_max_m_s: num("p-vmax"),
      a_max_m_s2: num("p-amax"),
      altitude_m: num("p-alt"),
      mode: $("p-mode").value,
      flight_style: $("p-flight").value,
      turn_margin_m: $("p-flight").value === "stop-free" ? (num("p-turn-margin") ?? 0) : 0,
      start: this.start ? { lat: this.start.lat, lon: this.start.lon } : null,
      vehicle_id: $("send-vehicle").value || null,
    };
    // The server checks ranges; empty fields are caught here so the message names the field.
    const labels = { width_m: "Width", bearing_deg: "Bearing", v_max_m_s: "Speed", a_max_m_s2: "Acceleration", altitude_m: "Altitude" };
    for (const [key, label] of Object.entries(labels)) {
      if (p[key] === null || Number.isNaN(p[key])) throw new Error(`${label} is required and must be a number`);
    }
    return p;
  }

  async replan() {
    if (!this.fence || this.keepStored || this.stored) return;
    let body;
    try {
      body = this.params();
    } catch (err) {
      setStatus(this.status, err.message, "error");
      return;
    }
    const seq = ++this.seq;
    this.inflight?.abort();
    this.inflight = new AbortController();
    setStatus(this.status, "Planning…");
    try {
      const plan = await api.post("/api/plans", body, { signal: this.inflight.signal });
      if (seq !== this.seq) return; // a newer request is on its way
      this.setPlan(plan);
      setStatus(this.status, `Plan ready: ${plan.metrics.lines} lines at ${fixed(plan.direction_bearing_deg, 1)}°.`);
    } catch (err) {
      if (err.name === "AbortError" || seq !== this.seq) return;
      this.setPlan(null);
      setStatus(this.status, `Plan: ${err.message}`, "error");
    }
  }

  setPlan(plan) {
    if (plan !== this.plan) this.clearSendResult(); // a send result is about the plan it sent
    this.plan = plan;
    const table = $("plan-metrics");
    table.hidden = !plan;
    $("plan-exports").hidden = !plan;
    this.updateSendButton();
    this.onPlan(plan);
    // What the planner says about the plan (a start far from the field, a narrow neck...).
    $("plan-warnings").replaceChildren(
      ...((plan && plan.warnings) || []).map((w) => {
        const li = document.createElement("li");
        li.textContent = w;
        return li;
      }),
    );
    if (!plan) return;
    const m = plan.metrics || {};
    const total = (m.line_length_m ?? 0) + (m.connection_length_m ?? 0);
    fillTable(table, [
      ["Direction", `${fixed(plan.direction_bearing_deg, 1)}°`],
      ["Lines", String(m.lines ?? "—")],
      ["Turning points", String((plan.turning_points || []).length)],
      ["Line length", metres(m.line_length_m)],
      ["Connection length", metres(m.connection_length_m)],
      ["Path length", metres(total)],
      ["Field area", fixed(m.area_ha, 2, "ha")],
      ["Coverage", percent(m.coverage_fraction)],
      ["Coverage (swath)", percent(m.coverage_fraction_swath)],
      ["Flight time", duration(m.flight_time_s)],
      ["Working rate", fixed(m.rate_ha_h, 1, "ha/h")],
      ["Flight", plan.flight_style === "stop-free" ? "stop-free" : "rest to rest"],
      ["Lines at cruise speed", percent(m.cruise_fraction)],
      ...(plan.flight_style === "stop-free"
        ? [["Turn area", `fence + ${metres(plan.turn_margin_m)}${slowedText(plan.point_speeds_m_s)}`]]
        : []),
      ...sortieRows(plan),
      ...photoRows(plan.camera),
    ]);
  }

  pickStart() {
    if (this.map.tool && this.map.tool.vertices) {
      setStatus(this.status, "Save or cancel the fence drawing before picking a start.", "error");
      return;
    }
    setStatus(this.status, "Click on the map where the vehicle will start.");
    const tool = new PickPointTool((p) => {
      this.map.setTool(null);
      this.setStart(p);
    });
    tool.cancel = () => this.map.setTool(null);
    this.map.setTool(tool);
  }

  setStart(point) {
    this.keepStored = false;
    this.start = point;
    $("start-clear").disabled = !point;
    this.labelStart();
    this.onStart?.(point);
    this.schedule();
  }

  labelStart() {
    const p = this.start;
    // without a picked start the server plans from the vehicle's position, if one is chosen
    const auto = $("send-vehicle").value ? "vehicle position" : "automatic";
    $("start-label").textContent = p ? `Start: ${latLon(p.lat, p.lon)}` : `Start: ${auto}`;
  }

  updateSendButton() {
    this.labelStart();
    const id = $("send-vehicle").value;
    const online = Boolean(id) && this.isOnline(id);
    $("send-button").disabled = !(this.plan && online);
    const state = $("send-state");
    // say why the button is disabled, unless a send result is on show
    if (!state.textContent || state.dataset.hint === "1") {
      const hint = !id ? "No vehicle is registered." : !online ? `${id} is offline: no open link.` : "";
      state.textContent = hint;
      state.dataset.hint = hint ? "1" : "";
    }
  }

  async export(kind) {
    if (!this.plan) return;
    try {
      const blob = await api.blob(`/api/plans/${encodeURIComponent(this.plan.id)}/export.${kind}`);
      saveBlob(blob, `plan-${this.plan.id}.${kind}`);
    } catch (err) {
      toast(`Export ${kind}: ${err.message}`, "error");
    }
  }

  clearSendResult() {
    const state = $("send-state");
    if (state.dataset.hint !== "1") {
      setStatus(state, "");
      this.updateSendButton();
    }
  }

  async send() {
    const vehicleId = $("send-vehicle").value;
    const plan = this.plan;
    if (!plan || !vehicleId) return;
    const start = $("send-start").value;
    const end = $("send-end").value;
    const v = this.vehicle?.(vehicleId);
    const phase = v?.telemetry?.phase;
    const m = plan.metrics || {};
    // A vehicle waiting for its pilot keeps waiting whatever a new version says: arming and
    // taking off instead needs that mission ended first, so the send aborts it (on the ground).
    const abortFirst = phase === "waiting_for_pilot" && start === "arm_and_takeoff" && Boolean(v?.mission);
    const text = [
      `Send plan ${plan.id} (${m.lines ?? "?"} lines, about ${duration(m.flight_time_s)}) to ${vehicleId}?`,
      `At start it ${START_TEXT[start] || start}; at the end it ${END_TEXT[end] || end}.`,
      abortFirst ? `${vehicleId} is waiting for a pilot under mission ${v.mission.id} v${v.mission.version}: that mission is aborted first.` : "",
    ].filter(Boolean).join(" ");
    const danger = start === "arm_and_takeoff";
    if (!(await confirmAction("Send mission", text, abortFirst ? "Abort and send" : "Send mission", danger))) return;
    const state = $("send-state");
    const button = $("send-button");
    button.disabled = true;
    state.dataset.hint = "";
    const path = `/api/vehicles/${encodeURIComponent(vehicleId)}`;
    try {
      if (abortFirst) {
        setStatus(state, `Aborting mission ${v.mission.id} on ${vehicleId}…`);
        await api.post(`${path}/commands`, { kind: "abort" });
      }
      setStatus(state, `Sending to ${vehicleId}, waiting for its acknowledgement…`);
      const r = await api.post(`${path}/mission`, {
        plan_id: plan.id,
        start_behaviour: start,
        end_behaviour: end,
        tracker: $("send-tracker").value,
      });
      setStatus(state, `Mission ${r.mission_id} v${r.version} acknowledged by ${vehicleId}.`);
      toast(`Mission v${r.version} on ${vehicleId}`, "ok");
      this.onSent(vehicleId);
    } catch (err) {
      setStatus(state, `Send to ${vehicleId}: ${err.message}`, "error");
    } finally {
      this.updateSendButton();
    }
  }
}

/** Battery sorties of a plan: how many, and each one's share of the pack. */
export function sortieRows(plan) {
  const e = plan.energy;
  if (!e) return [];
  if (e.error) return [["Battery sorties", "none can fly a segment (see the warnings)"]];
  const shares = (plan.sorties || []).map((s) => percent(s.energy_fraction, 0)).join(" · ");
  const count = e.sortie_count === 1 ? "1 (one pack)" : `${e.sortie_count}: ${shares} of a pack`;
  return [["Battery sorties", count]];
}

/** The photos of a plan made with a camera. */
export function photoRows(camera) {
  if (!camera) return [];
  return [
    ["Camera", `${camera.camera.name}, ${fixed(camera.gsd_cm, 2, "cm/px")} at ${fixed(camera.altitude_m, 1, "m")}`],
    ["Photos", `${camera.trigger_count}, every ${metres(camera.trigger_distance_m)} on a line`],
    ["Image coverage", percent(camera.footprint_coverage)],
  ];
}

/** How many line ends a stop-free plan slows (or stops) to keep its turns in the turn area. */
function slowedText(speeds) {
  if (!Array.isArray(speeds) || !speeds.length) return "";
  const top = Math.max(...speeds);
  const slowed = speeds.filter((v) => v < top).length;
  const stops = speeds.filter((v) => v === 0).length;
  if (!slowed) return "";
  return `; ${slowed} line ends slowed to fit${stops ? `, ${stops} of them stops` : ""}`;
}
