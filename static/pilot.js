// Arena Playground pilot script: keyboard and gamepad input for one viser tab.
//
// Injected by the server with window.__arenaPilotConfig = {port, token, codes} set first.
// Idempotent: listeners are installed once per page; a re-injection (server restart,
// arena change) only swaps the config and reconnects. Keys are reported by their
// physical code (KeyW, ArrowUp, Space, ...) on down and up, auto-repeat ignored, and
// everything is released when the window loses focus. Pilot keys are swallowed in the
// capture phase so viser's own camera keys (WASD/QE/arrows) never move the camera,
// except while typing in a GUI field.
(function () {
  "use strict";
  var cfg = window.__arenaPilotConfig || {};
  var P = window.__arenaPilot;
  if (P && P.installed) {
    P.configure(cfg);
    return;
  }
  P = window.__arenaPilot = {
    installed: true,
    cfg: cfg,
    ws: null,
    connected: false,
    codes: {},
    held: {},
    sent: 0,
    lastPad: "",
    padIndex: null,
    reconnectTimer: null,
  };

  function now() {
    return performance.timeOrigin + performance.now();
  }

  // When the browser created the event (before any main-thread queueing), as epoch ms.
  function evTime(ev) {
    var t = ev.timeStamp;
    return t > 0 && t <= performance.now() + 1 ? performance.timeOrigin + t : now();
  }

  function send(obj) {
    if (P.ws && P.ws.readyState === 1) {
      P.ws.send(JSON.stringify(obj));
      P.sent += 1;
      return true;
    }
    return false;
  }

  function setCodes(list) {
    P.codes = {};
    (list || []).forEach(function (c) {
      P.codes[c] = true;
    });
  }

  function connect() {
    if (P.reconnectTimer) {
      clearTimeout(P.reconnectTimer);
      P.reconnectTimer = null;
    }
    if (P.ws) {
      try {
        P.ws.onclose = null;
        P.ws.close();
      } catch (e) {}
    }
    var c = P.cfg;
    if (!c.port || !c.token) return;
    var proto = location.protocol === "https:" ? "wss://" : "ws://";
    var ws = new WebSocket(proto + location.hostname + ":" + c.port + "/");
    P.ws = ws;
    ws.onopen = function () {
      ws.send(JSON.stringify({ t: "hello", token: c.token }));
      P.connected = true;
      // Keys held while (re)connecting are re-announced so the server's view is complete.
      Object.keys(P.held).forEach(function (code) {
        send({ t: "k", c: code, d: 1, ts: now() });
      });
    };
    ws.onmessage = function (ev) {
      try {
        var m = JSON.parse(ev.data);
        if (m.t === "keys") setCodes(m.codes);
        else if (m.t === "hud") showHud(m.md);
        // the server acted on a text field (a complete join code): it lets go of the keyboard
        else if (m.t === "done_typing" && typing(document.activeElement)) document.activeElement.blur();
      } catch (e) {}
    };
    ws.onclose = function (ev) {
      P.connected = false;
      // a frozen clock and health would mislead: the panel shows the HUD until the stream is back
      if (P.hudEl) P.hudEl.style.display = "none";
      if (P.ws !== ws) return;
      // 4000: tab closed by the server, 4001: stale token (a newer injection will come).
      if (ev.code === 4001 || ev.code === 4000) return;
      P.reconnectTimer = setTimeout(connect, 1000);
    };
  }

  // The HUD floats over the arena, top right (viser's toasts take the top left), so it never
  // scrolls away with the panel (on a laptop the panel's folders push it off screen; on a
  // phone the panel covers the arena's lower part). The server sends its text (the few
  // markdown forms playground/hud.py writes).
  function escapeHtml(t) {
    return t.replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;");
  }

  function hudHtml(md) {
    return md
      .split(/ {2}\n|\n/)
      .map(function (line) {
        var h = /^## /.test(line);
        var html = escapeHtml(h ? line.slice(3) : line).replace(/\*\*(.+?)\*\*/g, "<b>$1</b>");
        // _italic_ as a whole word or phrase (never the underscores inside a file name)
        html = html.replace(/(^|\s)_([^_]+)_(?=\s|$)/g, "$1<i>$2</i>");
        return h ? '<div style="font-size:1.7em;font-weight:700">' + html + "</div>" : "<div>" + html + "</div>";
      })
      .join("");
  }

  function placeHud() {
    var el = P.hudEl;
    if (!el) return;
    // over the 3D view: centred on the widest canvas (the panel sits beside or over it)
    var best = null;
    var canvases = document.querySelectorAll("canvas");
    for (var i = 0; i < canvases.length; i++) {
      var r = canvases[i].getBoundingClientRect();
      if (!best || r.width * r.height > best.width * best.height) best = r;
    }
    var left = best ? best.left : 0;
    var width = best && best.width > 0 ? best.width : window.innerWidth;
    el.style.right = Math.max(0, window.innerWidth - (left + width)) + 8 + "px";
    el.style.top = (best ? Math.max(best.top, 0) : 0) + 8 + "px";
    // beside the toasts (about 330 px wide) when the view is wide enough for both
    el.style.maxWidth = Math.max(200, Math.min(560, width > 700 ? width - 350 : width - 16)) + "px";
  }

  function showHud(md) {
    if (!P.hudEl) {
      var el = document.createElement("div");
      el.id = "arena-hud";
      el.setAttribute("role", "status");
      el.style.cssText =
        "position:fixed;z-index:150;pointer-events:none;" +
        "background:rgba(16,18,24,0.72);color:#f1f3f5;border-radius:8px;padding:6px 12px;" +
        "font:13px/1.4 system-ui,-apple-system,'Segoe UI',sans-serif;text-align:center;white-space:normal";
      document.body.appendChild(el);
      P.hudEl = el;
      window.addEventListener("resize", placeHud);
    }
    P.hudEl.innerHTML = hudHtml(md || "");
    P.hudEl.style.display = "";
    placeHud();
  }

  P.configure = function (c) {
    var prev = P.cfg;
    P.cfg = c || {};
    // The server re-sends the script when the stream is slow to come up (a loaded machine):
    // the same port and token with a socket open or opening keeps that socket, since a
    // reconnect would drop the stream (and the keys held) for nothing; its key list stays
    // the one the server sent over it, which may be newer than this config's.
    var live = P.ws && (P.ws.readyState === 0 || P.ws.readyState === 1);
    if (live && prev && prev.port === P.cfg.port && prev.token === P.cfg.token) return;
    setCodes(P.cfg.codes);
    connect();
  };

  // Controls nobody types into keep focus after a click (a button, a checkbox, a slider, a
  // closed dropdown): keys still drive then, and a game key never reaches the control, so
  // Space fires instead of pressing Rematch or Pause again.
  var UNTYPED = { checkbox: 1, radio: 1, range: 1, button: 1, submit: 1, reset: 1 };

  function typing(target) {
    if (!target || !target.tagName) return false;
    var tag = target.tagName;
    if (tag === "BUTTON") return false;
    if (tag === "INPUT" && UNTYPED[(target.getAttribute("type") || "text").toLowerCase()]) return false;
    if (tag === "INPUT" && target.getAttribute("role") === "combobox" && target.getAttribute("aria-expanded") !== "true")
      return false;
    return tag === "INPUT" || tag === "TEXTAREA" || tag === "SELECT" || target.isContentEditable;
  }

  // Enter in a text field (the player name, a replay time) is done typing: once the GUI has
  // taken it, the field lets go of the keyboard so the keys drive again.
  function onEnter(ev) {
    var t = ev.target;
    if (ev.key !== "Enter" || !t || t.tagName !== "INPUT" || !typing(t) || t.getAttribute("role") === "combobox") return;
    setTimeout(function () {
      if (document.activeElement === t) t.blur();
    }, 0);
  }

  function onKeyDown(ev) {
    var code = ev.code;
    if (!P.codes[code] || typing(ev.target)) return;
    ev.stopImmediatePropagation();
    ev.preventDefault();
    if (ev.repeat || P.held[code]) return;
    P.held[code] = true;
    send({ t: "k", c: code, d: 1, ts: evTime(ev), h: now() });
  }

  function onKeyUp(ev) {
    var code = ev.code;
    // A release is always reported, even into a text field, so no key stays stuck.
    if (P.held[code]) {
      delete P.held[code];
      send({ t: "k", c: code, d: 0, ts: evTime(ev), h: now() });
    }
    if (P.codes[code] && !typing(ev.target)) {
      ev.stopImmediatePropagation();
      ev.preventDefault();
    }
  }

  function releaseAll() {
    P.held = {};
    send({ t: "rel", ts: now() });
    if (P.lastPad) {
      P.lastPad = "";
      send({ t: "pad", ax: null, bt: null, ts: now() });
    }
  }

  window.addEventListener("keydown", onKeyDown, true);
  window.addEventListener("keydown", onEnter, true);
  window.addEventListener("keyup", onKeyUp, true);
  window.addEventListener("blur", releaseAll);
  document.addEventListener("visibilitychange", function () {
    if (document.hidden) releaseAll();
  });

  // Gamepad: polled (the API has no events for axes), sent only when something changed.
  function pollPad() {
    var pads = navigator.getGamepads ? navigator.getGamepads() : [];
    var pad = null;
    for (var i = 0; i < pads.length; i++) {
      if (pads[i] && pads[i].connected) {
        pad = pads[i];
        break;
      }
    }
    if (!pad) {
      if (P.lastPad) {
        P.lastPad = "";
        send({ t: "pad", ax: null, bt: null, ts: now() });
      }
      return;
    }
    var ax = Array.prototype.map.call(pad.axes, function (v) {
      return Math.round(v * 100) / 100;
    });
    var bt = Array.prototype.map.call(pad.buttons, function (b) {
      return Math.round((b.pressed ? Math.max(b.value, 0.5) : b.value) * 100) / 100;
    });
    var key = ax.join(",") + "|" + bt.join(",");
    if (key !== P.lastPad && send({ t: "pad", ax: ax, bt: bt, ts: now() })) P.lastPad = key;
  }
  var padTimer = null;
  window.addEventListener("gamepadconnected", function () {
    if (!padTimer) padTimer = setInterval(pollPad, 16);
  });
  window.addEventListener("gamepaddisconnected", function () {
    pollPad();
  });

  P.configure(cfg);
})();
