// swarmdelay live page: a Foxglove WebSocket client (JSON channels only), no libraries.
// It subscribes to /live/agents and draws the agents, the CoM trail, the state and the
// simulated time. World -> pixel: px = W/2 + scale (x - cx), py = H/2 - scale (y - cy),
// with (cx, cy) the frame's centre of mass; window.swarmLive.view holds the numbers of
// the frame on screen (for tests and for the curious).
"use strict";
(function () {
  const canvas = document.getElementById("view");
  const ctx = canvas.getContext("2d");
  const $ = (id) => document.getElementById(id);
  const live = { paused: false, frames: 0, view: null, last: null };
  window.swarmLive = live;
  const params = new URLSearchParams(location.search);
  const wsPort = params.get("ws") || String(Number(location.port) - 1);
  const url = "ws://" + location.hostname + ":" + wsPort;
  const CCW = "rgb(51,115,242)", CW = "rgb(242,128,26)";
  const decoder = new TextDecoder();

  function draw(f) {
    const W = canvas.width, H = canvas.height;
    const cx = f.com[0], cy = f.com[1];
    let extent = 0.5;
    for (let i = 0; i < f.x.length; i++) {
      extent = Math.max(extent, Math.abs(f.x[i] - cx), Math.abs(f.y[i] - cy));
    }
    const scale = (0.42 * Math.min(W, H)) / extent;
    const px = (x) => W / 2 + scale * (x - cx), py = (y) => H / 2 - scale * (y - cy);
    ctx.fillStyle = "#000";
    ctx.fillRect(0, 0, W, H);
    ctx.strokeStyle = "#fff";
    ctx.lineWidth = 1;
    ctx.beginPath();
    f.trail.forEach((p, i) => (i ? ctx.lineTo(px(p[0]), py(p[1])) : ctx.moveTo(px(p[0]), py(p[1]))));
    ctx.stroke();
    for (let i = 0; i < f.x.length; i++) {
      ctx.fillStyle = f.sense[i] > 0 ? CCW : CW;
      ctx.beginPath();
      ctx.arc(px(f.x[i]), py(f.y[i]), 4, 0, 2 * Math.PI);
      ctx.fill();
    }
    ctx.fillStyle = "#fff";
    ctx.fillRect(px(cx) - 2, py(cy) - 2, 5, 5);
    $("t").textContent = f.t.toFixed(2);
    $("step").textContent = String(f.step);
    $("state").textContent = f.state || "-";
    live.view = { step: f.step, t: f.t, cx: cx, cy: cy, scale: scale, width: W, height: H };
    live.frames += 1;
  }

  function connect() {
    const ws = new WebSocket(url, ["foxglove.sdk.v1", "foxglove.websocket.v1"]);
    ws.binaryType = "arraybuffer";
    const subs = {};
    ws.onopen = () => ($("conn").textContent = "connected to " + url);
    ws.onclose = () => {
      $("conn").textContent = "disconnected; retrying";
      setTimeout(connect, 1000);
    };
    ws.onmessage = (ev) => {
      if (typeof ev.data === "string") {
        const msg = JSON.parse(ev.data);
        if (msg.op === "advertise") {
          const want = msg.channels.filter((c) => c.topic === "/live/agents");
          const list = want.map((c, i) => ({ id: 100 + Object.keys(subs).length + i, channelId: c.id }));
          list.forEach((s, i) => (subs[s.id] = want[i].topic));
          if (list.length) ws.send(JSON.stringify({ op: "subscribe", subscriptions: list }));
        }
        return;
      }
      const view = new DataView(ev.data);
      if (view.getUint8(0) !== 1) return;          // message data
      const sub = view.getUint32(1, true);          // then log time (8 bytes), payload
      if (subs[sub] !== "/live/agents") return;
      const f = JSON.parse(decoder.decode(new Uint8Array(ev.data, 13)));
      live.last = f;
      if (!live.paused) draw(f);
    };
  }
  connect();
})();
