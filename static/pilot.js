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

  // The page's WebGL renderer (e.g. "SwiftShader ..." for software WebGL): the server
  // lights the arena more cheaply for a CPU rasteriser (playground/lighting.py).
  function glRenderer() {
    try {
      var gl = document.createElement("canvas").getContext("webgl");
      if (!gl) return "none";
      var info = gl.getExtension("WEBGL_debug_renderer_info");
      var name = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
      var lose = gl.getExtension("WEBGL_lose_context");
      if (lose) lose.loseContext(); // a probe only: give the context back at once
      return name;
    } catch (e) {
      return "";
    }
  }
  P.glRenderer = glRenderer();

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
      ws.send(JSON.stringify({ t: "gl", r: P.glRenderer }));
      P.connected = true;
      showOffline(false);
      P.lastView = ""; // the server hears the layout again
      // Keys held while (re)connecting are re-announced so the server's view is complete.
      Object.keys(P.held).forEach(function (code) {
        send({ t: "k", c: code, d: 1, ts: now() });
      });
    };
    ws.onmessage = function (ev) {
      try {
        var m = JSON.parse(ev.data);
        if (m.t === "keys") {
          setCodes(m.codes);
          buildPad(m.pad);
        }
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
      // lost for more than a moment (not a config swap's reconnect): a stopped server would
      // otherwise look like a blank page
      if (!P.offlineTimer) P.offlineTimer = setTimeout(function () { showOffline(!P.connected); }, 2000);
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
        // _italic_ as a whole word or phrase: it opens after a space and closes before one, so the
        // underscores inside a file name (tank_dqn.safetensors) neither open, close nor end it
        html = html.replace(/(^|\s)_(\S(?:.*?\S)??)_(?=\s|$)/g, "$1<i>$2</i>");
        return h ? '<div style="font-size:1.7em;font-weight:700">' + html + "</div>" : "<div>" + html + "</div>";
      })
      .join("");
  }

  function canvasRect() {
    // the 3D view: the widest canvas (the panel sits beside or over it)
    var best = null;
    var canvases = document.querySelectorAll("canvas");
    for (var i = 0; i < canvases.length; i++) {
      var r = canvases[i].getBoundingClientRect();
      if (!best || r.width * r.height > best.width * best.height) best = r;
    }
    return best && best.width > 0 ? best : { left: 0, top: 0, width: window.innerWidth, height: window.innerHeight };
  }

  // Phones. The pointer is coarse: pilot.js draws a touch pad over the canvas's bottom
  // corners (direction keys as a cross, the other controls beside it), each button sent as
  // its key. Below viser's mobile breakpoint the panel is a bottom sheet that opens
  // expanded over most of the arena: it is folded once (a tap on its bar opens it) and
  // the pad hides while it is open. The page reports where the arena may go so the top
  // view fits it clear of the HUD, the pad and the sheet (ArenaScene.top_pose).
  function touchUI() {
    return !!(window.matchMedia && window.matchMedia("(pointer: coarse)").matches);
  }

  // viser's mobile bottom sheet: a fixed Mantine Paper on the window's bottom edge (it has
  // no id or class of its own); its bar is the first element in it that takes clicks
  function findSheet() {
    var papers = document.querySelectorAll(".mantine-Paper-root");
    for (var i = 0; i < papers.length; i++) {
      if (getComputedStyle(papers[i]).position !== "fixed") continue;
      if (Math.abs(papers[i].getBoundingClientRect().bottom - window.innerHeight) < 2) return papers[i];
    }
    return null;
  }

  function foldSheet(sheet) {
    if (!sheet || P.sheetSeen === sheet) return; // once per sheet: a sheet the player opened stays open
    P.sheetSeen = sheet;
    if (sheet.getBoundingClientRect().height < 80) return;
    var divs = sheet.querySelectorAll("div");
    for (var i = 0; i < divs.length; i++) {
      if (getComputedStyle(divs[i]).cursor === "pointer") {
        divs[i].click();
        return;
      }
    }
  }

  var DPAD = { KeyW: "1 / 2", ArrowUp: "1 / 2", KeyA: "2 / 1", ArrowLeft: "2 / 1", KeyD: "2 / 3", ArrowRight: "2 / 3", KeyS: "3 / 2", ArrowDown: "3 / 2" };
  var ARROWS = { "1 / 2": "\u25B2", "2 / 1": "\u25C0", "2 / 3": "\u25B6", "3 / 2": "\u25BC" };
  // the cross's corners hold two directions at once (one thumb goes diagonal)
  var CORNERS = [["1 / 1", "1 / 2", "2 / 1", "\u25E4"], ["1 / 3", "1 / 2", "2 / 3", "\u25E5"],
                 ["3 / 1", "3 / 2", "2 / 1", "\u25E3"], ["3 / 3", "3 / 2", "2 / 3", "\u25E2"]];
  var PAD_IDLE = "rgba(16,18,24,0.55)";
  var PAD_HELD = "rgba(77,171,247,0.75)";

  // A key is down while any pad button holding it is (a corner and an arrow share one):
  // counted per code, and never sent while the keyboard holds the same key.
  function padKey(btn, down, ev) {
    if (btn.__held === down) return;
    btn.__held = down;
    btn.style.background = down ? PAD_HELD : PAD_IDLE;
    P.padCount = P.padCount || {};
    btn.__codes.forEach(function (code) {
      var n = (P.padCount[code] || 0) + (down ? 1 : -1);
      P.padCount[code] = Math.max(0, n);
      if ((down ? n === 1 : n === 0) && !P.held[code]) send({ t: "k", c: code, d: down ? 1 : 0, ts: evTime(ev), h: now(), s: "touch" });
    });
  }

  function padButton(codes, label, aria) {
    var btn = document.createElement("button");
    btn.type = "button";
    btn.__codes = codes;
    btn.setAttribute("aria-label", aria);
    btn.setAttribute("data-code", codes.join(" "));
    btn.style.cssText =
      "border:1px solid rgba(241,243,245,0.35);border-radius:10px;color:#f1f3f5;padding:2px;touch-action:none;" +
      "font:600 12px/1.1 system-ui,sans-serif;background:" + PAD_IDLE;
    btn.textContent = label;
    btn.addEventListener("pointerdown", function (ev) {
      ev.preventDefault();
      // a touch is captured by the button it lands on; let go, so sliding the thumb onto
      // the next button (rolling the cross) leaves this one and enters that one
      if (btn.hasPointerCapture && btn.hasPointerCapture(ev.pointerId)) btn.releasePointerCapture(ev.pointerId);
      padKey(btn, true, ev);
    });
    btn.addEventListener("pointerenter", function (ev) {
      if (ev.pointerType !== "mouse" || ev.buttons) padKey(btn, true, ev); // a finger slid onto it
    });
    ["pointerup", "pointercancel", "pointerleave", "lostpointercapture"].forEach(function (t) {
      btn.addEventListener(t, function (ev) {
        padKey(btn, false, ev);
      });
    });
    return btn;
  }

  function buildPad(spec) {
    var key = JSON.stringify(spec || []) + touchUI();
    if (P.padKey === key) return;
    P.padKey = key;
    (P.padEls || []).forEach(function (box) {
      box.querySelectorAll("button").forEach(function (b) {
        if (b.__held) padKey(b, false, {});
      });
      box.remove();
    });
    P.padEls = null;
    if (!spec || !spec.length || !touchUI()) return;
    var box = "position:fixed;z-index:140;display:grid;gap:6px;touch-action:none;user-select:none;-webkit-user-select:none;";
    var cross = document.createElement("div");
    cross.id = "arena-pad-move";
    cross.style.cssText = box + "grid-template-columns:repeat(3,54px);grid-template-rows:repeat(3,54px)";
    var rest = document.createElement("div");
    rest.id = "arena-pad-act";
    rest.style.cssText = box + "grid-template-columns:repeat(2,68px);grid-auto-rows:54px;align-content:end";
    var byCell = {};
    spec.forEach(function (b) {
      var cell = DPAD[b[0]];
      if (cell && !byCell[cell]) {
        var btn = padButton([b[0]], ARROWS[cell], b[1]);
        btn.setAttribute("data-cell", cell);
        btn.style.gridArea = cell;
        btn.style.fontSize = "20px";
        byCell[cell] = btn;
        cross.appendChild(btn);
      } else {
        rest.appendChild(padButton([b[0]], b[1].replace(/\s*\(.*?\)/g, ""), b[1])); // "turret left (ccw)" -> "turret left"
      }
    });
    CORNERS.forEach(function (c) {
      var a = byCell[c[1]], b = byCell[c[2]];
      if (!a || !b) return;
      var btn = padButton(a.__codes.concat(b.__codes), c[3], a.getAttribute("aria-label") + " + " + b.getAttribute("aria-label"));
      btn.style.gridArea = c[0];
      btn.style.fontSize = "16px";
      btn.style.opacity = "0.75";
      cross.appendChild(btn);
    });
    P.padEls = [cross, rest].filter(function (el) {
      if (!el.children.length) return false;
      // a touch that misses a button must not orbit the camera underneath
      el.addEventListener("pointerdown", function (ev) {
        ev.preventDefault();
        ev.stopPropagation();
      });
      el.addEventListener("contextmenu", function (ev) {
        ev.preventDefault();
      });
      document.body.appendChild(el);
      return true;
    });
    layout();
  }

  function frac(r, c) {
    return [
      +((r.left - c.left) / c.width).toFixed(3),
      +((r.top - c.top) / c.height).toFixed(3),
      +((r.right - c.left) / c.width).toFixed(3),
      +((r.bottom - c.top) / c.height).toFixed(3),
    ];
  }

  function layout() {
    var el = P.hudEl;
    var c = canvasRect();
    var touch = touchUI();
    var sheet = findSheet();
    foldSheet(sheet); // a phone's, or a narrow desktop window's: it opens expanded over the arena
    var sr = sheet ? sheet.getBoundingClientRect() : null;
    var sheetOpen = !!sr && sr.height > 80;
    var pads = P.padEls || [];
    // the pad: the canvas's bottom corners, above a folded sheet's bar; hidden while the sheet is open
    var lift = sr && !sheetOpen ? window.innerHeight - sr.top + 8 : 12;
    pads.forEach(function (pad, i) {
      pad.style.display = sheetOpen ? "none" : "grid";
      pad.style.bottom = Math.max(lift, window.innerHeight - (c.top + c.height) + 12) + "px";
      if (i === 0) pad.style.left = c.left + 12 + "px";
      else pad.style.right = Math.max(0, window.innerWidth - (c.left + c.width)) + 12 + "px";
    });
    var sides = touch && pads.length && c.width > 1.2 * c.height; // a phone held sideways: the HUD takes the right column
    if (el) {
      el.style.right = Math.max(0, window.innerWidth - (c.left + c.width)) + 8 + "px";
      el.style.top = Math.max(c.top, 0) + 8 + "px";
      // beside the toasts (about 330 px wide) when the view is wide enough for both
      el.style.maxWidth =
        (sides
          ? Math.max(150, Math.min(260, 0.27 * c.width))
          : Math.max(200, Math.min(560, c.width > 700 ? c.width - 350 : c.width - 16))) + "px";
    }
    var hud = null;
    if (el && el.style.display !== "none" && el.innerHTML) {
      // the HUD's box as reserved for it in this window: the largest it has been, and a
      // line more, so the arena is not refitted (and does not wobble) whenever the clock's
      // digits or a status line change the HUD's size a little
      var dims = [c.width, c.height, el.style.maxWidth, P.padKey].join();
      if (!P.hudMax || P.hudMax.dims !== dims) {
        P.hudMax = { dims: dims, w: 0, h: 0 };
        el.style.minWidth = ""; // measured afresh in a new window size
      }
      hud = el.getBoundingClientRect();
      // nor does the box itself narrow again: its edge would jump as a line gets shorter
      el.style.minWidth = hud.width + "px";
      if (hud.width > P.hudMax.w) P.hudMax.w = hud.width + 24;
      if (hud.height > P.hudMax.h) P.hudMax.h = hud.height + 18;
      hud = { left: hud.right - P.hudMax.w, top: hud.top, right: hud.right, bottom: hud.top + P.hudMax.h };
    }
    // toasts (viser: top left, 20em wide) go below a HUD that spans the view's width
    var toasts = document.querySelector('.mantine-Notifications-root[data-position="top-left"]');
    if (toasts) {
      var tr = toasts.getBoundingClientRect();
      var parent = toasts.offsetParent ? toasts.offsetParent.getBoundingClientRect().top : 0;
      var below = hud && hud.left < tr.left + Math.max(tr.width, 300);
      document.documentElement.style.setProperty("--arena-toast-top", below ? hud.bottom - parent + 6 + "px" : "1em");
    }
    // where the top view may put the arena: clear of the HUD, the pad and an open sheet
    var avoid = [], fit = [];
    var box = { left: c.left, top: c.top, right: c.left + c.width, bottom: c.top + c.height };
    var top = box.top, bottom = box.bottom, left = box.left, right = box.right;
    if (hud) {
      avoid.push(frac(hud, c));
      top = hud.bottom + 6;
    }
    pads.forEach(function (pad, i) {
      if (pad.style.display === "none") return;
      var r = pad.getBoundingClientRect();
      avoid.push(frac(r, c));
      bottom = Math.min(bottom, r.top - 6);
      if (i === 0) left = Math.max(left, r.right + 6);
      else right = Math.min(right, r.left - 6);
    });
    if (sheetOpen && sr.top < box.bottom) {
      avoid.push(frac(sr, c));
      bottom = Math.min(bottom, sr.top - 6);
      fit.push(frac({ left: box.left, top: top, right: sr.left - 6, bottom: box.bottom }, c));
    }
    var colRight = hud ? Math.min(right, hud.left - 6) : right;
    fit.push(frac({ left: box.left, top: top, right: box.right, bottom: bottom }, c)); // below the HUD, above the pad
    fit.push(frac({ left: left, top: box.top, right: colRight, bottom: box.bottom }, c)); // between the pad's columns
    fit.push(frac({ left: left, top: top, right: right, bottom: box.bottom }, c));
    // phones and tablets: the docked panel (beside the arena, half a tablet's width) starts minimized
    var small = touch && Math.min(window.innerWidth, window.innerHeight) < 900;
    // a touch device's open sheet hides the pad and most of the arena: the server pauses my match meanwhile
    var msg = JSON.stringify({ t: "view", fit: fit, avoid: avoid, small: small, sheet: !!(touch && sheetOpen) });
    if (msg !== P.lastView && send(JSON.parse(msg))) P.lastView = msg;
  }

  // A fixed box of text over the page (the HUD, the lost-connection notice), in the HUD's type.
  function overlay(id, role, css) {
    var el = document.createElement("div");
    el.id = id;
    el.setAttribute("role", role);
    el.style.cssText =
      "position:fixed;border-radius:8px;font-family:system-ui,-apple-system,'Segoe UI',sans-serif;" +
      "text-align:center;" + css;
    document.body.appendChild(el);
    return el;
  }

  function showOffline(on) {
    if (P.offlineTimer) {
      clearTimeout(P.offlineTimer);
      P.offlineTimer = null;
    }
    if (!on && !P.offlineEl) return;
    if (!P.offlineEl) {
      P.offlineEl = overlay("arena-offline", "alert",
        "z-index:160;left:50%;top:40%;transform:translate(-50%,-50%);max-width:80vw;" +
        "background:rgba(120,20,20,0.9);color:#fff;padding:10px 16px;font-size:14px;line-height:1.4");
      P.offlineEl.textContent =
        "Lost the connection to the playground server: it may have stopped. This page reconnects by " +
        "itself once the server runs again; the rounds already played are kept.";
    }
    P.offlineEl.style.display = on ? "" : "none";
  }

  function showHud(md) {
    if (!P.hudEl) {
      P.hudEl = overlay("arena-hud", "status",
        "z-index:150;pointer-events:none;background:rgba(16,18,24,0.72);color:#f1f3f5;padding:6px 12px;" +
        "font-size:13px;line-height:1.4;white-space:normal;box-sizing:border-box;font-variant-numeric:tabular-nums");
    }
    P.hudEl.innerHTML = hudHtml(md || "");
    P.hudEl.style.display = "";
    layout();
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
    buildPad(P.cfg.pad);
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

  // A dialog's buttons (the blind session's "Human or bot?") answer to a click or a touch, not
  // to Enter or Space: the dialog opens with its first button focused, so a stray key would
  // answer for the person.
  function onDialogKey(ev) {
    var t = ev.target;
    if ((ev.key !== "Enter" && ev.key !== " ") || !t || t.tagName !== "BUTTON" || !t.closest) return;
    if (!t.closest('[role="dialog"]')) return;
    ev.preventDefault(); // (no click)
    // a press goes no further; a release still reaches onKeyUp, or a key held into the dialog
    // would stay down in the game
    if (ev.type === "keydown") ev.stopImmediatePropagation();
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
    // the pad's buttons too: a count left at 1 would swallow that key's next press and release
    P.padCount = {};
    (P.padEls || []).forEach(function (box) {
      box.querySelectorAll("button").forEach(function (b) {
        b.__held = false;
        b.style.background = PAD_IDLE;
      });
    });
    send({ t: "rel", ts: now() });
    if (P.lastPad) {
      P.lastPad = "";
      send({ t: "pad", ax: null, bt: null, ts: now() });
    }
  }

  window.addEventListener("resize", layout);
  setInterval(layout, 500); // a sheet opened, a panel minimized: the canvas moves without a resize event
  // viser's "Software WebGL rendering detected" notice never closes by itself and sits over the
  // arena's corner; the server already gives such a page simple lighting, so the notice closes
  // after WEBGL_NOTICE_MS (looked for during the page's first half minute only)
  var WEBGL_NOTICE_MS = 10000, started = now();
  var webglNotice = setInterval(function () {
    if (now() - started > 30000 + WEBGL_NOTICE_MS) return clearInterval(webglNotice);
    document.querySelectorAll(".mantine-Notification-root").forEach(function (n) {
      if (n.textContent.indexOf("Software WebGL rendering detected") !== 0) return;
      if (!n.dataset.arenaSeen) n.dataset.arenaSeen = String(now());
      var close = n.querySelector(".mantine-Notification-closeButton");
      if (close && now() - Number(n.dataset.arenaSeen) > WEBGL_NOTICE_MS) {
        close.click();
        P.webglNoticeClosed = true;
      }
    });
  }, 1000);
  var toastCss = document.createElement("style");
  toastCss.textContent = '.mantine-Notifications-root[data-position="top-left"]{top:var(--arena-toast-top,1em)!important}';
  document.head.appendChild(toastCss);

  window.addEventListener("keydown", onDialogKey, true);
  window.addEventListener("keyup", onDialogKey, true);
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
