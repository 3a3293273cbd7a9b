// Link token of the vehicle chosen in the Fly panel: issue a new one (shown once) or revoke it.
// Either closes the vehicle's open link; it reconnects only with a token the station accepts.

import { api } from "./api.js";
import { $, confirmAction, setStatus, toast } from "./ui.js";

export class TokenPanel {
  constructor(vehicleSelect) {
    this.select = vehicleSelect;
    $("link-token-rotate").addEventListener("click", () => this.rotate());
    $("link-token-revoke").addEventListener("click", () => this.revoke());
  }

  path(id) {
    return `/api/vehicles/${encodeURIComponent(id)}/token`;
  }

  async rotate() {
    const id = this.select.value;
    if (!id) return;
    const ok = await confirmAction(
      "New link token",
      `${id} is disconnected and can reconnect only with the new token, shown once here.`,
      "Issue new token",
      true,
    );
    if (!ok) return;
    try {
      const r = await api.post(this.path(id));
      $("link-token-value").value = r.token;
      $("link-token-new").hidden = false;
      setStatus($("link-token-state"), `New token for ${id}: put it in the vehicle's settings now.`);
    } catch (err) {
      setStatus($("link-token-state"), `New token for ${id}: ${err.message}`, "error");
      toast(err.message, "error");
    }
  }

  async revoke() {
    const id = this.select.value;
    if (!id) return;
    const ok = await confirmAction(
      "Revoke link token",
      `${id} is disconnected and no token works until you issue a new one.`,
      "Revoke",
      true,
    );
    if (!ok) return;
    try {
      await api.del(this.path(id));
      $("link-token-new").hidden = true;
      $("link-token-value").value = "";
      setStatus($("link-token-state"), `The token of ${id} is revoked.`);
    } catch (err) {
      setStatus($("link-token-state"), `Revoke for ${id}: ${err.message}`, "error");
      toast(err.message, "error");
    }
  }
}
