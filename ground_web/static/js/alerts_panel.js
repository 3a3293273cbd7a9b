// The alert area: every vehicle's alerts above every view, critical first, until acknowledged.
//
// The ground station decides what is an alert and keeps its state (ground_web/alerts.py); this
// shows the vehicle views' "alerts" lists and sends the operator's acknowledgements. No sound:
// the area is large, coloured by level, counted in the page title, and critical ones pulse
// (a steady thick border when the operator asked for reduced motion).

import { api } from "./api.js";
import { clock } from "./format.js";
import { $, toast } from "./ui.js";

const LEVEL_WORD = { critical: "Critical", warning: "Warning" };
const STATE_NOTE = {
  active: "",
  acknowledged: "acknowledged, still active",
  cleared: "cleared",
};

export class AlertsPanel {
  constructor(store) {
    this.store = store;
    this.baseTitle = document.title;
    this.shownIds = new Set();
    $("alerts-ack-all").addEventListener("click", () => this.ackAll());
    store.subscribe((kind) => {
      if (kind === "vehicle") this.render();
    });
  }

  /** [vehicle, alert] pairs, critical first, then newest first. */
  alerts() {
    const all = [];
    for (const v of this.store.vehicles.values()) for (const a of v.alerts || []) all.push([v, a]);
    const rank = (a) => (a.level === "critical" ? 0 : 1);
    return all.sort(([, a], [, b]) => rank(a) - rank(b) || b.raised_s - a.raised_s);
  }

  render() {
    const alerts = this.alerts();
    const list = $("alert-list");
    list.replaceChildren(...alerts.map(([v, a]) => this.item(v, a)));
    $("alerts").hidden = alerts.length === 0;
    const unacked = alerts.filter(([, a]) => a.acked_s == null);
    $("alerts-ack-all").hidden = unacked.length < 2;
    document.title = unacked.length ? `(${unacked.length}) ${this.baseTitle}` : this.baseTitle;
    const critical = unacked.some(([, a]) => a.level === "critical");
    $("alerts").classList.toggle("has-critical", critical);
    this.shownIds = new Set(alerts.map(([v, a]) => `${v.id}/${a.id}`));
  }

  item(vehicle, alert) {
    const li = document.createElement("li");
    li.className = `alert alert-${alert.level}${alert.acked_s == null ? " unacked" : ""}`;
    li.dataset.alertId = alert.id;
    li.dataset.vehicleId = vehicle.id;
    const level = document.createElement("strong");
    level.className = "alert-level";
    level.textContent = LEVEL_WORD[alert.level] || alert.level;
    const text = document.createElement("span");
    text.className = "alert-text";
    const count = alert.count > 1 ? ` (×${alert.count})` : "";
    text.textContent = `${vehicle.id}: ${alert.text}${count}`;
    const when = document.createElement("span");
    when.className = "alert-when muted";
    const note = STATE_NOTE[alert.state] ?? alert.state;
    const cleared = alert.state === "cleared" && alert.cleared_s > alert.raised_s ? ` at ${clock(alert.cleared_s)}` : "";
    when.textContent = `${clock(alert.raised_s)}${note ? ` · ${note}${cleared}` : ""}`;
    li.append(level, text, when);
    if (alert.acked_s == null) {
      const ack = document.createElement("button");
      ack.type = "button";
      ack.className = "alert-ack";
      ack.textContent = "Acknowledge";
      ack.setAttribute("aria-label", `Acknowledge: ${vehicle.id}: ${alert.text}`);
      ack.addEventListener("click", () => this.ack(vehicle.id, alert.id));
      li.append(ack);
    }
    return li;
  }

  async ack(vehicleId, alertId) {
    try {
      await api.post(`/api/vehicles/${encodeURIComponent(vehicleId)}/alerts/${encodeURIComponent(alertId)}/ack`);
      await this.refresh(vehicleId);
    } catch (err) {
      toast(`Acknowledge: ${err.message}`, "error");
    }
  }

  async ackAll() {
    const ids = new Set(this.alerts().filter(([, a]) => a.acked_s == null).map(([v]) => v.id));
    for (const id of ids) await this.ack(id, "all");
  }

  /** The answer arrives on the live link too; fetching it makes the click visible at once. */
  async refresh(vehicleId) {
    const view = await api.get(`/api/vehicles/${encodeURIComponent(vehicleId)}`);
    this.store.applyVehicle(view);
  }
}

/** Fill a flight's alert list (the Flights view): every alert raised during the flight. */
export function fillFlightAlerts(list, alerts) {
  if (!alerts || !alerts.length) {
    const li = document.createElement("li");
    li.className = "muted";
    li.textContent = "No alerts.";
    list.replaceChildren(li);
    return;
  }
  list.replaceChildren(
    ...alerts.map((a) => {
      const li = document.createElement("li");
      li.className = `alert-${a.level}`;
      const acked = a.acked_s != null ? `acknowledged ${clock(a.acked_s)}` : "not acknowledged";
      const count = a.count > 1 ? ` (×${a.count})` : "";
      li.textContent = `${clock(a.raised_s)} ${LEVEL_WORD[a.level] || a.level}: ${a.text}${count} · ${acked}`;
      return li;
    }),
  );
}
