// Flights panel: history, one flight's planned-vs-flown map, statistics and error plot.

import { fillFlightAlerts } from "./alerts_panel.js";
import { api, saveBlob } from "./api.js";
import { dateTime, duration, fixed, metres, percent, windSpeedFrom } from "./format.js";
import { drawErrorPlot, parseCsv } from "./plot.js";
import { $, fillTable, toast } from "./ui.js";

export class FlightsPanel {
  constructor({ onFlight }) {
    this.onFlight = onFlight; // (flight | null) => void: the app draws it on the map
    this.flight = null;
    this.plotUrl = null;
    $("flights-refresh").addEventListener("click", () => this.refresh());
    for (const btn of document.querySelectorAll("[data-flight-download]")) {
      btn.addEventListener("click", () => this.download(btn.dataset.flightDownload));
    }
  }

  async refresh() {
    const list = $("flight-list");
    let flights;
    try {
      flights = await api.get("/api/flights");
    } catch (err) {
      toast(`Flights: ${err.message}`, "error");
      return;
    }
    if (!flights.length) {
      const li = document.createElement("li");
      li.className = "muted";
      li.textContent = "No flights yet.";
      list.replaceChildren(li);
      return;
    }
    // newest first: the flight just flown is the one people look for
    flights.sort((a, b) => String(b.started_at).localeCompare(String(a.started_at)));
    list.replaceChildren(
      ...flights.map((f) => {
        const li = document.createElement("li");
        const b = document.createElement("button");
        b.type = "button";
        b.dataset.flightId = f.id;
        b.setAttribute("aria-current", String(this.flight?.id === f.id));
        const title = document.createElement("span");
        title.textContent = `${f.vehicle_id} · ${dateTime(f.started_at)}`;
        const sub = document.createElement("span");
        sub.className = "sub";
        sub.textContent = `${f.ended_at ? `ended${f.end_reason ? ` (${f.end_reason})` : ""}` : "in progress"} · mission ${f.mission_id ?? "—"}${f.versions ? ` · ${Array.isArray(f.versions) ? f.versions.length : f.versions} version(s)` : ""}`;
        b.append(title, sub);
        b.addEventListener("click", () => this.open(f.id));
        li.append(b);
        return li;
      }),
    );
  }

  async open(id) {
    let flight;
    try {
      flight = await api.get(`/api/flights/${encodeURIComponent(id)}`);
    } catch (err) {
      toast(`Flight ${id}: ${err.message}`, "error");
      return;
    }
    this.flight = flight;
    for (const b of document.querySelectorAll("#flight-list button")) b.setAttribute("aria-current", String(b.dataset.flightId === id));
    $("flight-detail").hidden = false;
    $("flight-title").textContent = `Flight ${flight.vehicle_id} · ${dateTime(flight.started_at)}`;
    const s = flight.stats || {};
    fillTable($("flight-stats"), [
      ["State", flight.ended_at ? `ended${flight.end_reason ? ` (${flight.end_reason})` : ""}` : "in progress"],
      ["Duration", duration(s.duration_s)],
      ["Samples", String(s.samples ?? "—")],
      ["Flown length", metres(s.flown_length_m)],
      ["Planned length", metres(s.planned_length_m)],
      ["Mean tracking error", fixed(s.mean_error_m, 2, "m")],
      ["Max tracking error", fixed(s.max_error_m, 2, "m")],
      ["RMS tracking error", fixed(s.rms_error_m, 2, "m")],
      ["Mean deviation from path", fixed(s.mean_path_deviation_m, 2, "m")],
      ["Max deviation from path", fixed(s.max_path_deviation_m, 2, "m")],
      ["Working rate", fixed(s.rate_ha_h, 1, "ha/h")],
      // the field swept along inspection lines, by every version and battery sortie
      ["Field covered", percent(s.covered_fraction)],
      // the share of the lines' length flown within 5 % of cruise speed, and the plan's own
      ["Lines at cruise speed", `${percent(s.cruise_fraction_flown)} (planned ${percent(s.cruise_fraction_planned)})`],
      // the vehicle's own estimates, from its tracking, over every sample that had one
      ["Mean wind", windSpeedFrom(s.wind_mean_m_s, s.wind_from_deg)],
      ["Max wind", fixed(s.wind_max_m_s, 1, "m/s")],
      ["Mission versions", Array.isArray(flight.versions) ? flight.versions.map((v) => `v${v.version ?? v}`).join(", ") : String(flight.versions ?? "—")],
      ...captureRows(flight.captures),
    ]);
    markShortfalls($("flight-stats"), flight.captures);
    for (const b of document.querySelectorAll("[data-needs-photos]")) b.hidden = !flight.captures;
    fillFlightAlerts($("flight-alerts"), flight.alerts);
    this.onFlight(flight);
    try {
      const csv = await api.get(`/api/flights/${encodeURIComponent(id)}/track.csv`);
      drawErrorPlot($("error-plot"), parseCsv(typeof csv === "string" ? csv : ""));
    } catch (err) {
      drawErrorPlot($("error-plot"), []);
      toast(`Track of flight ${id}: ${err.message}`, "error");
    }
    this.loadPlotImage(id);
  }

  /** The server's Fig. 7 style figure; fetched with the token, shown from a Blob URL. */
  async loadPlotImage(id) {
    const img = $("flight-plot-img");
    try {
      const blob = await api.blob(`/api/flights/${encodeURIComponent(id)}/plot.png`);
      if (this.plotUrl) URL.revokeObjectURL(this.plotUrl);
      this.plotUrl = URL.createObjectURL(blob);
      img.src = this.plotUrl;
      img.hidden = false;
    } catch {
      img.hidden = true; // the canvas plot above still shows the error
    }
  }

  async download(name) {
    if (!this.flight) return;
    try {
      const blob = await api.blob(`/api/flights/${encodeURIComponent(this.flight.id)}/${name}`);
      saveBlob(blob, `flight-${this.flight.id}-${name}`);
    } catch (err) {
      toast(`${name}: ${err.message}`, "error");
    }
  }

  close() {
    this.flight = null;
    $("flight-detail").hidden = true;
    this.onFlight(null);
  }
}

/** Rows of a camera flight's photos: taken of planned, the minimum overlaps achieved. */
export function captureRows(captures) {
  if (!captures) return [];
  const overlap = (min, requested) => (min === null || min === undefined ? "—" : `${percent(min)} (planned ${percent(requested)})`);
  const missing = captures.missing.length ? ` · ${captures.missing.length} missing` : "";
  return [
    ["Photos", `${captures.taken} / ${captures.planned}${missing}`],
    ["Front overlap (min)", overlap(captures.front_overlap_min, captures.front_overlap_requested)],
    ["Side overlap (min)", overlap(captures.side_overlap_min, captures.side_overlap_requested)],
  ];
}

/** Highlight the photo rows that fall short: missing photos, an overlap below the plan's. */
function markShortfalls(table, captures) {
  if (!captures) return;
  const short = new Set(captures.shortfalls.map((s) => (s.kind === "front" ? "Front overlap (min)" : "Side overlap (min)")));
  if (captures.missing.length) short.add("Photos");
  for (const tr of table.tBodies[0].rows) {
    const label = tr.cells[0].textContent;
    if (!short.has(label)) continue;
    tr.classList.add("shortfall");
    const n = label === "Photos" ? captures.missing.length : captures.shortfalls.filter((s) => label.startsWith(s.kind === "front" ? "Front" : "Side")).length;
    tr.title = label === "Photos" ? `${n} planned photo(s) not taken` : `short of the plan in ${n} place(s)`;
  }
}
