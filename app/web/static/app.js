/* CBF Lab's page script, linked into viser's page by app/web/gate.py.
 *
 * It talks to the tab's session through one hidden text input labelled "cbf-bridge": each
 * message is a small JSON object written into it as a user would type it, which viser sends
 * to the server like any other edit. The server treats every message as untrusted input.
 * Server -> page: the session writes attributes on a hidden ".cbf-state" element.
 *
 *   boot    {query, width, height}   once per session, when its bridge appears:
 *                                    ?lesson=...&gamma=...
 *   ready   {open}                   the lesson text of open #N has rendered: start playing
 *                                    (sent again every second until data-started says N)
 *   key     {key}                    space / reset / step / back, outside text fields
 *
 * The address's query also travels in the "cbf-link" cookie, set by the page's first script
 * (app/web/gate.py) and kept on the address here: a websocket handshake carries it, so a
 * session is built on the linked lesson from the start.
 *
 * It also names the tab, names sliders and number boxes for screen readers ("γ [1/s] = 5"),
 * keeps the address bar on the open lesson (?lesson=ID&..., once boot has read it), hides
 * the index box of logarithmic sliders (whose number box above shows the real value), keeps
 * arrow keys on a focused slider from also moving viser's camera, and clears a file input
 * after each choice, so choosing the same file again (after an error) uploads it again.
 */
(() => {
  "use strict";
  const BRIDGE = "cbf-bridge";
  let bridge = null;
  let count = 0;
  let booted = false;
  let bootedWith = null;  // the bridge input boot went through: a reconnect brings a new one
  let readyFor = null;
  let readyTimer = null;
  document.title = "CBF Lab";

  const rowOf = (label) => label.closest(".mantine-Flex-root");
  const labelText = (label) => label.textContent.replace(/\s+/g, " ").trim();

  function findBridge() {
    for (const label of document.querySelectorAll("label")) {
      if (labelText(label) !== BRIDGE) continue;
      const row = rowOf(label);
      const input = row && row.querySelector("input");
      if (!input) continue;
      (row.parentElement || row).style.display = "none";
      return input;
    }
    return null;
  }

  function send(kind, fields) {
    if (!bridge || !document.contains(bridge)) bridge = findBridge();
    if (!bridge) return false;
    const text = JSON.stringify(Object.assign({ n: ++count, kind }, fields));
    const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    setter.call(bridge, text);
    bridge.dispatchEvent(new Event("input", { bubbles: true }));
    return true;
  }

  // After a reconnect (the server restarted, the network dropped) viser rebuilds the GUI for
  // a new session: a new bridge input. That session boots from the address bar too, which
  // has followed the lesson and its parameters, so the tab comes back where it was.
  function boot() {
    const current = findBridge();
    if (current !== null) {
      if (current !== bootedWith) booted = false;
      bridge = current;
    }
    if (booted) return;
    if (send("boot", { query: location.search.slice(1, 2001), width: innerWidth,
                       height: innerHeight })) {
      booted = true;
      bootedWith = bridge;
      readyFor = null;
    }
  }

  function state() { return document.querySelector(".cbf-state"); }

  function followState() {
    const el = state();
    if (!el) return;
    const query = el.getAttribute("data-query");
    if (booted && query && /^[\w=&.,%+:-]*$/.test(query)) {
      const want = query ? "?" + query : location.pathname;
      if (location.search !== (query ? "?" + query : "")) {
        history.replaceState(null, "", want);
        // the websocket of a reconnect carries the address in this cookie (see gate.py)
        document.cookie = "cbf-link=" + encodeURIComponent(query.slice(0, 2000)) +
          ";path=/;SameSite=Strict";
      }
    }
    const open = el.getAttribute("data-open");
    const started = el.getAttribute("data-started");
    const text = document.querySelector(".cbf-text");
    if (open && open !== readyFor && text && text.getAttribute("data-open") === open) {
      readyFor = open;
      // two frames: the text has been laid out and painted before the run starts
      requestAnimationFrame(() => requestAnimationFrame(() => sendReady(open)));
    }
    if (started === open && readyTimer !== null) {
      clearInterval(readyTimer);
      readyTimer = null;
    }
    hideIndexBoxes(el.getAttribute("data-log-sliders"));
  }

  function sendReady(open) {
    send("ready", { open });
    if (readyTimer !== null) clearInterval(readyTimer);
    // an edit of the bridge can be lost if two come too close together: say it again
    readyTimer = setInterval(() => {
      const el = state();
      if (!el || el.getAttribute("data-open") !== open ||
          el.getAttribute("data-started") === open) {
        clearInterval(readyTimer);
        readyTimer = null;
        return;
      }
      send("ready", { open });
    }, 1000);
  }

  function hideIndexBoxes(json) {
    if (!json) return;
    let names;
    try { names = JSON.parse(json); } catch (e) { return; }
    if (!Array.isArray(names)) return;
    for (const label of document.querySelectorAll("label")) {
      if (!names.includes(labelText(label))) continue;
      const row = rowOf(label);
      if (!row || !row.querySelector("[role=slider]")) continue;
      const box = row.querySelector(".mantine-NumberInput-root");
      if (box) box.style.display = "none";
      // the number box above is labelled already; this label stays for screen readers
      label.style.visibility = "hidden";
    }
  }

  function nameControls() {
    for (const label of document.querySelectorAll("label")) {
      const row = rowOf(label);
      if (!row) continue;
      const name = labelText(label);
      const number = row.querySelector("input:not([type=hidden])");
      for (const thumb of row.querySelectorAll("[role=slider]")) {
        const shown = number && number.value !== "" ? number.value
          : thumb.getAttribute("aria-valuenow");
        thumb.setAttribute("aria-label", name);
        thumb.setAttribute("aria-valuetext", `${name} = ${shown}`);
      }
      if (number && !number.getAttribute("aria-label")) number.setAttribute("aria-label", name);
    }
  }

  const KEYS = { " ": "space", r: "reset", R: "reset", ArrowRight: "step", ArrowLeft: "back" };

  function onKey(event) {
    const key = KEYS[event.key];
    if (!key || event.ctrlKey || event.metaKey || event.altKey) return;
    const t = event.target;
    if (t && (t.closest("input, textarea, select, [contenteditable], [role=slider], " +
                         "[role=combobox], [role=listbox], [role=option], button") !== null)) {
      return;
    }
    if (send("key", { key })) event.preventDefault();
  }

  let pending = false;
  function onChange() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => {
      pending = false;
      boot();
      followState();
      nameControls();
    });
  }

  // viser's camera listens for arrow keys on the document and does not know a slider thumb
  // is a form element: stop them at the body (after React handled them for the slider).
  document.body.addEventListener("keydown", (event) => {
    const t = event.target;
    if (t && t.closest && t.closest("[role=slider]")) event.stopPropagation();
  });

  // A file input fires "change" only when its value changes: choosing the same file again
  // (to retry after fixing it, or after an error) would do nothing. viser has read the
  // chosen file by the time this bubbling listener runs; clearing the value re-arms it.
  document.addEventListener("change", (event) => {
    const t = event.target;
    if (t instanceof HTMLInputElement && t.type === "file") {
      setTimeout(() => { t.value = ""; }, 0);
    }
  });

  new MutationObserver(onChange).observe(document.documentElement,
    { childList: true, subtree: true, attributes: true,
      attributeFilter: ["data-open", "data-started", "data-query", "aria-valuenow", "value"] });
  document.addEventListener("keydown", onKey);
  document.addEventListener("input", onChange, true);
  onChange();
})();
