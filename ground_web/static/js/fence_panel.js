// Fence panel: upload (file picker or drop), stored fences, drawing and editing on the map.

import { api } from "./api.js";
import { PolygonTool } from "./draw_tool.js";
import { fixed } from "./format.js";
import { $, fillKv, setStatus, toast, confirmAction } from "./ui.js";

export class FencePanel {
  constructor(map, { onFence }) {
    this.map = map;
    this.onFence = onFence; // (fence | null) => void
    this.fence = null;
    this.tool = null;
    this.status = $("fence-state");
    this.bind();
  }

  bind() {
    $("fence-file").addEventListener("change", (e) => {
      const file = e.target.files[0];
      if (file) this.upload(file);
      e.target.value = ""; // picking the same file again must upload again
    });
    $("fence-select").addEventListener("change", (e) => this.select(e.target.value));
    $("fence-delete").addEventListener("click", () => this.deleteSelected());
    $("draw-start").addEventListener("click", () => this.startDrawing([]));
    $("draw-edit").addEventListener("click", () => this.editCurrent());
    $("draw-finish").addEventListener("click", () => this.saveDrawing());
    $("draw-cancel").addEventListener("click", () => this.stopDrawing());
    this.bindDrop();
  }

  // Drops anywhere on the map or the fence card upload the file.
  bindDrop() {
    const overlay = $("drop-overlay");
    const zone = $("drop-zone");
    const targets = [document.querySelector(".map-wrap"), zone];
    let depth = 0;
    const hasFiles = (e) => Array.from(e.dataTransfer?.types || []).includes("Files");
    for (const t of targets) {
      t.addEventListener("dragenter", (e) => {
        if (!hasFiles(e)) return;
        e.preventDefault();
        depth++;
        overlay.hidden = false;
        zone.classList.add("active");
      });
      t.addEventListener("dragover", (e) => {
        if (hasFiles(e)) e.preventDefault();
      });
      t.addEventListener("dragleave", () => {
        depth = Math.max(0, depth - 1);
        if (!depth) {
          overlay.hidden = true;
          zone.classList.remove("active");
        }
      });
      t.addEventListener("drop", (e) => {
        e.preventDefault();
        depth = 0;
        overlay.hidden = true;
        zone.classList.remove("active");
        const file = e.dataTransfer.files[0];
        if (file) this.upload(file);
      });
    }
  }

  async refreshList() {
    const fences = await api.get("/api/fences");
    const select = $("fence-select");
    select.replaceChildren(
      new Option(fences.length ? "—" : "No stored fences", ""),
      ...fences.map((f) => new Option(`${f.name || "Unnamed field"} · ${fixed(f.area_ha, 2, "ha")}`, f.id)),
    );
    select.value = this.fence ? this.fence.id : "";
    return fences;
  }

  async upload(file) {
    const form = new FormData();
    form.append("file", file, file.name);
    const feature = $("fence-feature").value.trim();
    if (feature) form.append("feature", feature);
    const simplify = $("fence-simplify").value;
    if (simplify !== "") form.append("simplify_m", simplify);
    setStatus(this.status, `Uploading ${file.name}…`);
    try {
      const fence = await api.upload("/api/fences", form);
      await this.use(fence, true);
      setStatus(this.status, `${file.name} loaded.`);
      toast(`Fence "${fence.name || file.name}" loaded: ${fixed(fence.area_ha, 2, "ha")}`, "ok");
      $("fence-chooser").hidden = true;
      $("fence-feature").value = ""; // a feature name belongs to one file, not the next
    } catch (err) {
      const message = withoutFileName(err.message, file.name);
      if (this.offerFeatures(file, message)) return;
      setStatus(this.status, `${file.name}: ${message}`, "error");
    }
  }

  /**
   * A file with several polygons is not an error: the server's message lists them (as
   * 'name' or '#index'); offer them as a choice. Returns whether it did.
   */
  offerFeatures(file, message) {
    const chooser = $("fence-chooser");
    const many = message.match(/holds (\d+) polygons; choose one/);
    const names = many ? [...message.slice(many.index).matchAll(/'([^']+)'/g)].map((m) => m[1]) : [];
    if (!many || names.length < 2) {
      chooser.hidden = true;
      return false;
    }
    const shown = names.length < Number(many[1]) ? ` (the first ${names.length} are listed; type another name or #index in Feature)` : "";
    setStatus(this.status, `${file.name} holds ${many[1]} fields: choose one below${shown}.`);
    $("fence-choice").replaceChildren(...names.map((n) => new Option(n, n)));
    chooser.hidden = false;
    $("fence-choice").focus();
    $("fence-choice-load").scrollIntoView({ block: "nearest" });
    $("fence-choice-load").onclick = () => {
      $("fence-feature").value = $("fence-choice").value;
      this.upload(file);
    };
    return true;
  }

  async select(id) {
    if (!id) {
      this.use(null);
      return;
    }
    try {
      this.use(await api.get(`/api/fences/${encodeURIComponent(id)}`), true);
    } catch (err) {
      setStatus(this.status, err.message, "error");
    }
  }

  async use(fence, fit = false) {
    this.fence = fence;
    $("draw-edit").disabled = !fence;
    this.renderSummary();
    await this.refreshList().catch(() => {});
    this.onFence(fence, fit);
  }

  renderSummary() {
    const f = this.fence;
    const dl = $("fence-summary");
    const warnings = $("fence-warnings");
    warnings.replaceChildren();
    if (!f) {
      dl.replaceChildren();
      return;
    }
    fillKv(dl, [
      ["Name", f.name || "Unnamed field"],
      ["Area", fixed(f.area_ha, 2, "ha")],
      ["Vertices", String(f.vertices ?? "—")],
      ["Holes", String(f.holes ?? 0)],
      ["Format", f.source_format || "—"],
    ]);
    for (const w of f.warnings || []) {
      const li = document.createElement("li");
      li.textContent = w;
      warnings.append(li);
    }
  }

  async deleteSelected() {
    const id = $("fence-select").value;
    if (!id) return;
    const label = $("fence-select").selectedOptions[0]?.textContent || id;
    if (!(await confirmAction("Delete fence", `Delete the stored fence ${label}? Plans made from it stay.`, "Delete", true))) return;
    try {
      await api.del(`/api/fences/${encodeURIComponent(id)}`);
      if (this.fence && this.fence.id === id) await this.use(null);
      await this.refreshList();
    } catch (err) {
      toast(err.message, "error");
    }
  }

  // ---------- drawing ----------
  startDrawing(vertices, holes = []) {
    this.tool = new PolygonTool({ vertices, holes, onChange: (t) => this.toolChanged(t) });
    this.map.setTool(this.tool);
    this.setDrawing(true);
    this.toolChanged(this.tool);
    this.tool.cancel = () => this.stopDrawing();
  }

  editCurrent() {
    const g = this.fence && this.fence.geometry && (this.fence.geometry.geometry || this.fence.geometry);
    if (!g || g.type !== "Polygon") return;
    const [outer, ...holes] = g.coordinates;
    const ring = outer.slice(0, -1).map(([lon, lat]) => ({ lat, lon })); // drop the closing vertex
    this.startDrawing(ring, holes);
  }

  toolChanged(tool) {
    $("draw-finish").disabled = !tool.complete;
    const n = tool.vertices.length;
    setStatus(this.status, n ? `Drawing: ${n} corner${n === 1 ? "" : "s"}${tool.complete ? "" : " (at least 3 needed)"}` : "Click on the map to place the first corner.");
  }

  setDrawing(on) {
    $("draw-start").hidden = on;
    $("draw-edit").hidden = on;
    $("draw-finish").hidden = !on;
    $("draw-cancel").hidden = !on;
    $("draw-help").hidden = !on;
  }

  stopDrawing() {
    this.tool = null;
    this.map.setTool(null);
    this.setDrawing(false);
    setStatus(this.status, "");
  }

  async saveDrawing() {
    if (!this.tool || !this.tool.complete) return;
    const base = this.fence && this.tool.holes.length ? this.fence.name : null;
    const name = base ? `${base} (edited)` : `Drawn field ${new Date().toISOString().slice(0, 16).replace("T", " ")}`;
    try {
      const fence = await api.post("/api/fences", this.tool.toFeature(name));
      this.stopDrawing();
      await this.use(fence, false);
      toast(`Fence saved: ${fixed(fence.area_ha, 2, "ha")}, ${fence.vertices} corners`, "ok");
    } catch (err) {
      setStatus(this.status, `Drawn fence: ${err.message}`, "error");
    }
  }
}

/** The server's message without the file name it may carry (once or twice) in front. */
function withoutFileName(message, fileName) {
  let text = message;
  while (text.startsWith(`${fileName}: `)) text = text.slice(fileName.length + 2);
  return text;
}
