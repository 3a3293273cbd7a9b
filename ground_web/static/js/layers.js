// Map layers. Each is {visible, draw(ctx, map)} with its data set from outside; drawing only.

import { courseDeg } from "./format.js";

export const COLORS = {
  fenceStroke: "#2e7d32",
  fenceFill: "rgba(46, 125, 50, 0.14)",
  line: "#1565c0",
  connection: "#ef6c00",
  turningPoint: "#ffffff",
  start: "#2e7d32",
  end: "#37474f",
  trail: "#c2185b",
  reference: "#6a1b9a",
  course: "#00838f",
  vehicle: "#d32f2f",
  vehicleStale: "#8d99a6",
  plannedGhost: "rgba(21, 101, 192, 0.45)",
  covered: "rgba(0, 137, 123, 0.30)",
  turnArea: "rgba(239, 108, 0, 0.10)",
  turn: "#ef6c00",
  footprint: "#ff8f00",
};

// ---------- geometry helpers ----------

/** Rings of a GeoJSON Polygon / MultiPolygon (or a Feature of one) as arrays of [lon, lat]. */
function polygonRings(obj) {
  const g = obj && obj.type === "Feature" ? obj.geometry : obj;
  if (!g) return [];
  if (g.type === "Polygon") return g.coordinates;
  if (g.type === "MultiPolygon") return g.coordinates.flat();
  return [];
}

/**
 * Fill a GeoJSON Polygon / MultiPolygon, holes unfilled whatever their winding; the path stays
 * set for a stroke. False (and nothing drawn) for no polygon.
 */
function fillPolygon(ctx, map, obj, color) {
  const rings = polygonRings(obj);
  if (!rings.length) return false;
  ctx.beginPath();
  for (const ring of rings) {
    ring.forEach(([lon, lat], i) => {
      const [x, y] = map.toScreen(lat, lon);
      if (i === 0) ctx.moveTo(x, y);
      else ctx.lineTo(x, y);
    });
    ctx.closePath();
  }
  ctx.fillStyle = color;
  ctx.fill("evenodd");
  return true;
}

/** LineStrings of a FeatureCollection as {kind, coords: [[lon, lat], ...]}. */
export function pathLines(fc) {
  const out = [];
  for (const f of (fc && fc.features) || []) {
    const g = f.geometry;
    const kind = (f.properties && f.properties.kind) || "line";
    const version = f.properties && Number.isFinite(f.properties.version) ? f.properties.version : null;
    if (!g) continue;
    if (g.type === "LineString") out.push({ kind, version, coords: g.coordinates });
    else if (g.type === "MultiLineString") for (const c of g.coordinates) out.push({ kind, version, coords: c });
  }
  return out;
}

// GeoJSON coordinates: [lon, lat].
function tracePath(ctx, map, coords) {
  traceLatLon(ctx, map, coords, true);
}

// [lat, lon] points (a vehicle's trail), or [lon, lat] ones with lonFirst.
function traceLatLon(ctx, map, points, lonFirst = false) {
  ctx.beginPath();
  points.forEach((p, i) => {
    const [x, y] = lonFirst ? map.toScreen(p[1], p[0]) : map.toScreen(p[0], p[1]);
    if (i === 0) ctx.moveTo(x, y);
    else ctx.lineTo(x, y);
  });
}

function marker(ctx, x, y, radius, fill, text) {
  ctx.beginPath();
  ctx.arc(x, y, radius, 0, 2 * Math.PI);
  ctx.fillStyle = fill;
  ctx.fill();
  ctx.lineWidth = 2;
  ctx.strokeStyle = "#fff";
  ctx.stroke();
  if (text) {
    ctx.fillStyle = "#fff";
    ctx.font = `bold ${Math.round(radius * 1.1)}px system-ui, sans-serif`;
    ctx.textAlign = "center";
    ctx.textBaseline = "middle";
    ctx.fillText(text, x, y + 0.5);
  }
}

/** A small chevron at the middle of a segment, pointing the way it is flown. */
function chevron(ctx, a, b, color) {
  const dx = b[0] - a[0];
  const dy = b[1] - a[1];
  const len = Math.hypot(dx, dy);
  if (len < 40) return; // too short on screen to carry an arrow legibly
  const ux = dx / len;
  const uy = dy / len;
  const mx = (a[0] + b[0]) / 2;
  const my = (a[1] + b[1]) / 2;
  ctx.beginPath();
  ctx.moveTo(mx + ux * 5, my + uy * 5);
  ctx.lineTo(mx - ux * 4 - uy * 4.5, my - uy * 4 + ux * 4.5);
  ctx.lineTo(mx - ux * 4 + uy * 4.5, my - uy * 4 - ux * 4.5);
  ctx.closePath();
  ctx.fillStyle = color;
  ctx.fill();
}

// ---------- layers ----------

export function fenceLayer() {
  return {
    feature: null,
    visible: true,
    draw(ctx, map) {
      if (!fillPolygon(ctx, map, this.feature, COLORS.fenceFill)) return;
      ctx.lineWidth = 2;
      ctx.strokeStyle = COLORS.fenceStroke;
      ctx.lineJoin = "round";
      ctx.stroke();
    },
  };
}

/** The planned path: lines solid blue with direction chevrons, connections dashed orange. */
export function planLayer() {
  return {
    plan: null,
    visible: true,
    draw(ctx, map) {
      if (!this.plan) return;
      const lines = pathLines(this.plan.path);
      ctx.lineJoin = "round";
      ctx.lineCap = "round";
      // Stop-free: the area the turns may use (fence + turn margin, holes cut out), the turns.
      fillPolygon(ctx, map, this.plan.turn_area, COLORS.turnArea);
      const turns = this.plan.turns && this.plan.turns.type === "MultiLineString" ? this.plan.turns.coordinates : [];
      for (const coords of turns) {
        ctx.setLineDash([]);
        ctx.lineWidth = 2;
        ctx.strokeStyle = COLORS.turn;
        tracePath(ctx, map, coords);
        ctx.stroke();
      }
      for (const seg of lines) {
        if (seg.kind !== "connection" || turns.length) continue; // stop-free: the turns instead
        ctx.setLineDash([7, 5]);
        ctx.lineWidth = 2;
        ctx.strokeStyle = COLORS.connection;
        tracePath(ctx, map, seg.coords);
        ctx.stroke();
      }
      ctx.setLineDash([]);
      for (const seg of lines) {
        if (seg.kind === "connection") continue;
        ctx.lineWidth = 3;
        ctx.strokeStyle = COLORS.line;
        tracePath(ctx, map, seg.coords);
        ctx.stroke();
        const c = seg.coords;
        if (c.length >= 2) {
          chevron(ctx, map.toScreen(c[0][1], c[0][0]), map.toScreen(c[c.length - 1][1], c[c.length - 1][0]), COLORS.line);
        }
      }
      const tps = this.plan.turning_points || [];
      // turning points only when they are far enough apart to be told apart
      if (tps.length > 1 && tps.length < 4000 && map.groundMpp() < 4) {
        ctx.lineWidth = 1.5;
        ctx.strokeStyle = COLORS.line;
        ctx.fillStyle = COLORS.turningPoint;
        for (const p of tps) {
          const [x, y] = map.toScreen(p.lat, p.lon);
          ctx.beginPath();
          ctx.arc(x, y, 3, 0, 2 * Math.PI);
          ctx.fill();
          ctx.stroke();
        }
      }
      if (tps.length) {
        const last = tps[tps.length - 1];
        const [ex, ey] = map.toScreen(last.lat, last.lon);
        marker(ctx, ex, ey, 8, COLORS.end, "E");
        const [sx, sy] = map.toScreen(tps[0].lat, tps[0].lon);
        marker(ctx, sx, sy, 9, COLORS.start, "S");
      }
    },
  };
}

/** Metres between two {lat, lon} points (equirectangular: segments are short). */
function metresBetween(a, b) {
  const R = 6371008.8;
  const k = Math.PI / 180;
  const x = (b.lon - a.lon) * k * Math.cos(((a.lat + b.lat) / 2) * k);
  const y = (b.lat - a.lat) * k;
  return R * Math.hypot(x, y);
}

/**
 * The ground covered so far along a mission: the lines flown (and the part of the current line)
 * as bands of the working width. From the mission's turning points and the vehicle's reported
 * segment and distance along it; `covered` returns the pieces as [[from, to], ...] {lat, lon}.
 */
export function coveredLayer(store) {
  return {
    vehicleId: null,
    visible: true,
    covered() {
      const v = this.vehicleId ? store.vehicles.get(this.vehicleId) : null;
      const t = v && v.telemetry;
      const plan = v && v.plan;
      const tps = (plan && plan.turning_points) || [];
      const segments = (plan && plan.segments) || [];
      if (!t || !v.mission || t.mission_id !== v.mission.id || tps.length < 2) return [];
      const done = t.phase === "done";
      const current = done ? segments.length : Math.min(t.segment_index ?? 0, segments.length);
      const pieces = [];
      for (let i = 0; i < current; i++) {
        if (segments[i]?.kind === "line") pieces.push([tps[i], tps[i + 1]]);
      }
      // the line being flown, up to where the vehicle is along it
      if (!done && t.phase === "coverage" && segments[current]?.kind === "line") {
        const a = tps[current];
        const b = tps[current + 1];
        const f = Math.min(1, Math.max(0, (t.distance_along_m ?? 0) / Math.max(metresBetween(a, b), 1e-6)));
        if (f > 0) pieces.push([a, { lat: a.lat + f * (b.lat - a.lat), lon: a.lon + f * (b.lon - a.lon) }]);
      }
      return pieces;
    },
    draw(ctx, map) {
      const v = this.vehicleId ? store.vehicles.get(this.vehicleId) : null;
      const widthM = v && v.plan && v.plan.params && v.plan.params.width_m;
      if (!Number.isFinite(widthM)) return;
      // A plan of what is left carries the ground covered before it (earlier versions).
      fillPolygon(ctx, map, v.plan.covered, COLORS.covered);
      const pieces = this.covered();
      if (!pieces.length) return;
      ctx.save();
      ctx.lineCap = "butt";
      ctx.lineWidth = Math.max(2, widthM / map.groundMpp());
      ctx.strokeStyle = COLORS.covered;
      ctx.beginPath();
      for (const [a, b] of pieces) {
        const [x0, y0] = map.toScreen(a.lat, a.lon);
        const [x1, y1] = map.toScreen(b.lat, b.lon);
        ctx.moveTo(x0, y0);
        ctx.lineTo(x1, y1);
      }
      ctx.stroke(); // one path: overlapping bands do not darken
      ctx.restore();
    },
  };
}

/** The start position the operator picked (drawn as a ring so it reads apart from "S"). */
export function startLayer() {
  return {
    point: null,
    visible: true,
    draw(ctx, map) {
      if (!this.point) return;
      const [x, y] = map.toScreen(this.point.lat, this.point.lon);
      ctx.beginPath();
      ctx.arc(x, y, 11, 0, 2 * Math.PI);
      ctx.lineWidth = 3;
      ctx.strokeStyle = COLORS.start;
      ctx.stroke();
      ctx.beginPath();
      ctx.moveTo(x - 16, y);
      ctx.lineTo(x + 16, y);
      ctx.moveTo(x, y - 16);
      ctx.lineTo(x, y + 16);
      ctx.lineWidth = 1.5;
      ctx.stroke();
    },
  };
}

/** Live vehicles: the mission they fly, their flown trail, reference point and a heading arrow. */
export function vehicleLayer(store) {
  return {
    visible: true,
    ghost: true, // draw each vehicle's mission faintly (off where the mission is drawn in full)
    draw(ctx, map) {
      for (const v of store.vehicles.values()) {
        if (this.ghost && v.plan && v.plan.path) {
          ctx.setLineDash([]);
          ctx.lineWidth = 1.5;
          ctx.strokeStyle = COLORS.plannedGhost;
          for (const seg of pathLines(v.plan.path)) {
            tracePath(ctx, map, seg.coords);
            ctx.stroke();
          }
        }
        if (v.trail.length > 1) {
          ctx.lineWidth = 2.5;
          ctx.lineJoin = "round";
          ctx.strokeStyle = COLORS.trail;
          traceLatLon(ctx, map, v.trail);
          ctx.stroke();
        }
        const t = v.telemetry;
        if (!t || !Number.isFinite(t.lat) || !Number.isFinite(t.lon)) continue;
        if (Number.isFinite(t.reference_lat) && Number.isFinite(t.reference_lon)) {
          const [rx, ry] = map.toScreen(t.reference_lat, t.reference_lon);
          ctx.beginPath();
          ctx.arc(rx, ry, 5, 0, 2 * Math.PI);
          ctx.lineWidth = 2;
          ctx.strokeStyle = COLORS.reference;
          ctx.stroke();
        }
        const [x, y] = map.toScreen(t.lat, t.lon);
        const course = courseDeg(t.velocity_ned_m_s);
        if (course !== null) {
          // Course over ground: where the vehicle moves (the arrow shows where it points).
          const [north, east] = t.velocity_ned_m_s;
          const len = Math.min(60, 14 + 4 * Math.hypot(north, east));
          const c = (course * Math.PI) / 180;
          ctx.beginPath();
          ctx.moveTo(x, y);
          ctx.lineTo(x + len * Math.sin(c), y - len * Math.cos(c));
          ctx.setLineDash([]);
          ctx.lineWidth = 2;
          ctx.strokeStyle = COLORS.course;
          ctx.stroke();
        }
        drawVehicle(ctx, x, y, t.heading_deg, store.isLive(v) ? COLORS.vehicle : COLORS.vehicleStale);
        ctx.font = "bold 11px system-ui, sans-serif";
        ctx.textAlign = "left";
        ctx.textBaseline = "middle";
        ctx.lineWidth = 3;
        ctx.strokeStyle = "rgba(255,255,255,0.9)";
        ctx.strokeText(v.id, x + 15, y);
        ctx.fillStyle = "#1b2530";
        ctx.fillText(v.id, x + 15, y);
      }
    },
  };
}

function drawVehicle(ctx, x, y, headingDeg, color) {
  const h = ((Number.isFinite(headingDeg) ? headingDeg : 0) * Math.PI) / 180;
  ctx.save();
  ctx.translate(x, y);
  ctx.rotate(h); // compass heading: clockwise from north, and canvas y points down
  ctx.beginPath();
  ctx.moveTo(0, -13);
  ctx.lineTo(8, 9);
  ctx.lineTo(0, 4);
  ctx.lineTo(-8, 9);
  ctx.closePath();
  ctx.fillStyle = color;
  ctx.fill();
  ctx.lineWidth = 2;
  ctx.strokeStyle = "#fff";
  ctx.stroke();
  ctx.restore();
}

/** A finished flight: its photos' footprints, the planned path under the flown track. */
export function flightLayer() {
  return {
    flight: null,
    visible: true,
    draw(ctx, map) {
      const f = this.flight;
      if (!f) return;
      if (f.fence) {
        const fence = fenceLayer();
        fence.feature = f.fence;
        fence.draw(ctx, map);
      }
      ctx.lineJoin = "round";
      // the photos' footprints under the paths: the plan's rectangle, along its line
      ctx.lineWidth = 1.5;
      ctx.strokeStyle = COLORS.footprint;
      for (const feature of f.captures?.footprints?.features ?? []) {
        for (const ring of polygonRings(feature)) {
          tracePath(ctx, map, ring);
          ctx.closePath();
          ctx.stroke();
        }
      }
      const planned = pathLines(asCollection(f.planned_path));
      // versions replaced in flight are drawn faint, the last one in full
      const last = planned.reduce((m, seg) => Math.max(m, seg.version ?? 0), 0);
      for (const seg of planned) {
        ctx.globalAlpha = seg.version !== null && seg.version < last ? 0.3 : 1;
        ctx.setLineDash(seg.kind === "connection" ? [7, 5] : []);
        ctx.lineWidth = 2;
        ctx.strokeStyle = seg.kind === "connection" ? COLORS.connection : COLORS.line;
        tracePath(ctx, map, seg.coords);
        ctx.stroke();
      }
      ctx.globalAlpha = 1;
      ctx.setLineDash([]);
      for (const seg of pathLines(asCollection(f.flown_track))) {
        ctx.lineWidth = 2.5;
        ctx.strokeStyle = COLORS.trail;
        tracePath(ctx, map, seg.coords);
        ctx.stroke();
      }
    },
  };
}

/** Accept a FeatureCollection, a Feature or a bare geometry. */
export function asCollection(obj) {
  if (!obj) return { type: "FeatureCollection", features: [] };
  if (obj.type === "FeatureCollection") return obj;
  if (obj.type === "Feature") return { type: "FeatureCollection", features: [obj] };
  return { type: "FeatureCollection", features: [{ type: "Feature", properties: {}, geometry: obj }] };
}
