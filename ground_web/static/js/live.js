// Live state of the vehicles, fed by GET /api/vehicles and the /ws/ui push stream.
//
// The socket reconnects by itself with a capped back-off; on every (re)connect the server sends one
// "vehicle" message per vehicle, so the store never needs to replay anything.

const STALE_AFTER_MS = 3000; // telemetry older than this: the link is there but nothing flows
const TRAIL_MAX = 40_000;
const TRAIL_MIN_STEP_DEG = 2e-6; // ~0.2 m: skip repeats while hovering
const EVENTS_MAX = 200;

export class VehicleStore {
  constructor() {
    this.vehicles = new Map();
    this.events = [];
    this.listeners = new Set();
    this.seedTrail = null; // async (vehicle) => [[lat, lon], ...], set by the app
  }

  subscribe(fn) {
    this.listeners.add(fn);
  }

  emit(kind, id) {
    for (const fn of this.listeners) fn(kind, id);
  }

  ensure(id) {
    let v = this.vehicles.get(id);
    if (!v) {
      v = { id, connected: false, last_seen_s: null, telemetry: null, mission: null, flight_id: null, plan: null, trail: [], receivedAtMs: 0, queue: [], withdrawn: [], alerts: [] };
      this.vehicles.set(id, v);
    }
    return v;
  }

  applyVehicle(data) {
    const v = this.ensure(data.id);
    if (data.flight_id !== v.flight_id) {
      v.trail = []; // a new flight starts a new trail
      if (data.flight_id && this.seedTrail) {
        const flightId = data.flight_id;
        this.seedTrail(data).then((points) => {
          if (v.flight_id === flightId && points.length && v.trail.length < points.length) {
            v.trail = points.concat(v.trail);
            this.emit("telemetry", v.id);
          }
        }).catch(() => {});
      }
    }
    v.connected = Boolean(data.connected);
    v.last_seen_s = data.last_seen_s ?? v.last_seen_s;
    v.mission = data.mission ?? null;
    v.flight_id = data.flight_id ?? null;
    v.queue = data.queue ?? [];
    v.withdrawn = data.withdrawn ?? [];
    v.alerts = data.alerts ?? [];
    // The last known telemetry shows where the vehicle is, but it is not news: the link state
    // is judged only from telemetry frames as they arrive.
    if (data.telemetry && (!v.telemetry || (data.telemetry.t_s ?? 0) >= (v.telemetry.t_s ?? 0))) {
      v.telemetry = data.telemetry;
    }
    this.emit("vehicle", v.id);
  }

  applyTelemetry(id, t) {
    const v = this.ensure(id);
    v.telemetry = t;
    v.connected = true;
    v.receivedAtMs = Date.now();
    if (Number.isFinite(t.lat) && Number.isFinite(t.lon) && (t.in_air ?? true)) {
      const last = v.trail[v.trail.length - 1];
      if (!last || Math.abs(last[0] - t.lat) + Math.abs(last[1] - t.lon) > TRAIL_MIN_STEP_DEG) {
        v.trail.push([t.lat, t.lon]);
        // halve the resolution of the older half instead of cutting the track
        if (v.trail.length > TRAIL_MAX) v.trail = v.trail.filter((_, i) => i % 2 === 0 || i > TRAIL_MAX / 2);
      }
    }
    this.emit("telemetry", id);
  }

  applyEvent(id, event) {
    this.events.unshift({ vehicle_id: id, ...event });
    if (this.events.length > EVENTS_MAX) this.events.length = EVENTS_MAX;
    this.emit("event", id);
  }

  applyMission(id, mission, plan) {
    const v = this.ensure(id);
    if (plan) v.plan = plan;
    if (mission) {
      const id = mission.mission_id ?? mission.id ?? v.mission?.id;
      const version = mission.version ?? v.mission?.version;
      const same = v.mission && v.mission.id === id && v.mission.version === version;
      v.mission = {
        id,
        version,
        plan_id: mission.plan_id ?? plan?.id ?? v.mission?.plan_id,
        // a version just sent is not acknowledged until the vehicle says so
        acked: mission.acked ?? (same ? v.mission.acked : false),
      };
    }
    this.emit("mission", id);
  }

  /** "online" (fresh telemetry), "stale" (connected, telemetry late) or "offline". */
  linkState(v) {
    if (!v || !v.connected) return "offline";
    if (!v.receivedAtMs || Date.now() - v.receivedAtMs > STALE_AFTER_MS) return "stale";
    return "online";
  }

  isLive(v) {
    return this.linkState(v) === "online";
  }
}

export class LiveLink {
  constructor(store, { tokenProvider, onStatus = () => {}, onAuthFailed = () => {} }) {
    this.store = store;
    this.tokenProvider = tokenProvider;
    this.onStatus = onStatus;
    this.onAuthFailed = onAuthFailed;
    this.ws = null;
    this.backoffMs = 500;
    this.timer = 0;
    this.stopped = false;
  }

  connect() {
    this.stopped = false;
    clearTimeout(this.timer);
    const token = this.tokenProvider();
    if (!token) {
      this.onStatus("offline");
      return;
    }
    const scheme = location.protocol === "https:" ? "wss" : "ws";
    const ws = new WebSocket(`${scheme}://${location.host}/ws/ui?token=${encodeURIComponent(token)}`);
    this.ws = ws;
    this.onStatus("connecting");
    ws.onopen = () => {
      this.backoffMs = 500;
      this.onStatus("online");
    };
    ws.onmessage = (e) => this.dispatch(e.data);
    ws.onclose = (e) => {
      if (this.ws !== ws) return;
      this.ws = null;
      if (e.code === 4401 || e.code === 1008) {
        this.onStatus("offline");
        this.onAuthFailed(e.reason || "the operator token was refused");
        return;
      }
      if (this.stopped) return;
      this.onStatus("connecting");
      this.timer = setTimeout(() => this.connect(), this.backoffMs);
      this.backoffMs = Math.min(this.backoffMs * 2, 5000);
    };
  }

  reconnect() {
    this.close();
    this.connect();
  }

  close() {
    this.stopped = true;
    clearTimeout(this.timer);
    if (this.ws) {
      const ws = this.ws;
      this.ws = null;
      ws.close();
    }
  }

  dispatch(text) {
    let msg;
    try {
      msg = JSON.parse(text);
    } catch {
      return; // a frame we cannot read is dropped, the stream goes on
    }
    const s = this.store;
    switch (msg.type) {
      case "vehicle":
        if (msg.vehicle && msg.vehicle.id) s.applyVehicle(msg.vehicle);
        break;
      case "telemetry":
        if (msg.vehicle_id && msg.telemetry) s.applyTelemetry(msg.vehicle_id, msg.telemetry);
        break;
      case "event":
        if (msg.vehicle_id && msg.event) s.applyEvent(msg.vehicle_id, msg.event);
        break;
      case "mission":
        if (msg.vehicle_id) s.applyMission(msg.vehicle_id, msg.mission, msg.plan);
        break;
      default:
        break;
    }
  }
}
