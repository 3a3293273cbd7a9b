// Plan panel: parameters -> POST /api/plans (debounced, latest request wins), metrics, exports,
// and sending the plan to a vehicle.

import { api, saveBlob } from "./api.js";
import { PickPointTool } from "./draw_tool.js";
import { duration, fixed, latLon, metres, percent } from "./format.js";
import { $, debounce, fillTable, setStatus, toast } from "./ui.js";

const REPLAN_DELAY_MS = 350;

/** Read a number input; null when empty, NaN when not a number. */
function num(id) {
  const raw = $(id).value.trim();
  return raw === "" ? null : Number(raw);
}

export class PlanPanel {
  constructor(map, { onPlan, onSent, isOnline }) {
    this.map = map;
    this.isOnline = isOnline; // (vehicleId) => bool: sending needs an open link
    this.onPlan = onPlan; // (plan | null) => void
    this.onSent = onSent; // (vehicleId) => void
    this.fence = null;
    this.plan = null;
    this.start = null;
    this.seq = 0;
    this.inflight = null;
    this.status = $("plan-state");
    this.schedule = debounce(() => this.replan(), REPLAN_DELAY_MS);
    this.bind();
  }

  bind() {
    const form = $("plan-form");
    form.addEventListener("input", () => this.schedule());
    form.addEventListener("submit", (e) => e.preventDefault());
    $("p-direction-mode").addEventListener("change", () => {
      $("p-bearing").disabled = $("p-direction-mode").value === "auto";
      this.schedule();
    });
    $("start-pick").addEventListener("click", () => this.pickStart());
    $("start-clear").addEventListener("click", () => this.setStart(null));
    $("send-vehicle").addEventListener("change", () => {
      this.updateSendButton();
      if (!this.start) this.schedule(); // the default start is the vehicle's position
    });
    for (const btn of document.querySelectorAll("[data-export]")) {
      btn.addEventListener("click", () => this.export(btn.dataset.export));
    }
    $("send-form").addEventListener("submit", (e) => {
      e.preventDefault();
      this.send();
    });
  }

  setFence(fence) {
    this.fence = fence;
    if (!fence) {
      this.setPlan(null);
      setStatus(this.status, "Load or draw a fence to plan.");
      return;
    }
    this.replan();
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
    if (!this.fence) return;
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
    this.plan = plan;
    const table = $("plan-metrics");
    table.hidden = !plan;
    $("plan-exports").hidden = !plan;
    this.updateSendButton();
    this.onPlan(plan);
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

  async send() {
    const vehicleId = $("send-vehicle").value;
    if (!this.plan || !vehicleId) return;
    const state = $("send-state");
    const button = $("send-button");
    button.disabled = true;
    state.dataset.hint = "";
    setStatus(state, `Sending to ${vehicleId}, waiting for its acknowledgement…`);
    try {
      const r = await api.post(`/api/vehicles/${encodeURIComponent(vehicleId)}/mission`, {
        plan_id: this.plan.id,
        start_behaviour: $("send-start").value,
        end_behaviour: $("send-end").value,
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
