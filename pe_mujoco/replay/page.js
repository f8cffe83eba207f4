// The replay page: arenas on 2-D canvases driven by one scrubber (docs/replay.md).
"use strict";
(function () {
  const traces = JSON.parse(document.getElementById("trace-data").textContent);
  const COLOURS = JSON.parse(document.getElementById("colour-data").textContent);
  const N = traces[0].meta.frames_per_step;
  const nFrames = Math.max(...traces.map(t => t.meta.steps * t.meta.frames_per_step + 1));
  const PX = 440;
  const rgb = c => `rgb(${c[0]},${c[1]},${c[2]})`;
  const state = {frame: 0, playing: false, speed: 1, selected: null, sensing: false, trails: false,
                 lastDraw: 0};
  const views = traces.map((trace, k) => makeView(trace, k));

  function makeView(trace, k) {
    const m = trace.meta, s = trace.scale;
    const cell = Math.floor(PX / Math.max(m.width, m.height));
    const box = document.createElement("div");
    box.className = "arena";
    const head = document.createElement("div");
    head.className = "meta";
    head.id = `meta-${k}`;
    const profile = m.backend === "mujoco" ?
      ` · physics ${m.physics_profile || "default"} (${m.conflicts})` : "";
    head.textContent = `${m.scenario} · ${m.policy} · seed ${m.seed} · ${m.backend}${profile}` +
      ` · ${m.outcome}, ${m.captured}/${m.n_evaders} captured in ${m.steps} steps`;
    const canvas = document.createElement("canvas");
    canvas.width = cell * m.width;
    canvas.height = cell * m.height;
    canvas.id = `arena-${k}`;
    const status = document.createElement("div");
    status.className = "status";
    status.id = `status-${k}`;
    const panel = document.createElement("canvas");
    panel.width = canvas.width;
    panel.height = 90;
    panel.id = `weights-${k}`;
    box.append(head, canvas, status, panel);
    document.getElementById("arenas").append(box);
    const view = {trace, m, s, cell, canvas, ctx: canvas.getContext("2d"), status, panel,
                  pctx: panel.getContext("2d"), k, K: m.heads.length};
    canvas.addEventListener("click", ev => {
      const r = canvas.getBoundingClientRect();
      const x = (ev.clientX - r.left) / cell - 0.5, y = m.height - (ev.clientY - r.top) / cell - 0.5;
      const p = bodiesAt(view, localFrame(view)).pursuers;
      let best = null, bd = 0.7;
      p.forEach((q, i) => { const d = Math.hypot(q[0] - x, q[1] - y); if (d < bd) { bd = d; best = i; } });
      if (best !== null) select(k, best);
    });
    drawWeightsBackground(view);
    return view;
  }

  const localFrame = v => Math.min(state.frame, v.m.steps * v.m.frames_per_step);
  const localStep = v => Math.min(Math.floor(localFrame(v) / v.m.frames_per_step), v.m.steps);

  function rows(flat, offset, n, width, s) {
    const out = [];
    for (let i = 0; i < n; i++) {
      const row = [];
      for (let d = 0; d < width; d++) row.push(flat[offset + i * width + d] / s);
      out.push(row);
    }
    return out;
  }
  function bodiesAt(v, f) {
    const m = v.m, fr = v.trace.frames;
    return {pursuers: rows(fr.pursuers, f * m.n_pursuers * 2, m.n_pursuers, 2, v.s),
            evaders: rows(fr.evaders, f * m.n_evaders * 2, m.n_evaders, 2, v.s),
            dynamic: rows(fr.dynamic, f * m.n_dynamic * 2, m.n_dynamic, 2, v.s)};
  }
  // The decision of step t (the last step's for the end frame).
  function decisionAt(v, t) {
    const m = v.m, st = v.trace.steps, P = m.n_pursuers, K = v.K;
    const d = Math.min(t, m.steps - 1);
    const E = m.n_evaders;
    return {
      weights: m.has_weights ? rows(st.weights, d * P * K, P, K, v.s) : null,
      forces: rows(st.forces, d * P * K * 2, P * K, 2, v.s),
      control: rows(st.control, d * P * 2, P, 2, v.s),
      move: st.move.slice(d * P, d * P + P),
      invalid: st.invalid.slice(d * P, d * P + P),
      seenPursuers: rows(st.seen_pursuers, d * P * 12, P, 12, v.s),
      seenEvaders: rows(st.seen_evaders, d * P * 6, P, 6, v.s),
      memory: m.memory ? rows(st.memory, d * P * 4, P, 4, v.s) : null,
      alive: st.alive.slice(t * E, t * E + E),
      captured: st.captured[t],
    };
  }

  function drawArena(v) {
    const {ctx, cell, m} = v;
    const f = localFrame(v), t = localStep(v);
    const X = x => (x + 0.5) * cell, Y = y => (m.height - y - 0.5) * cell;
    ctx.fillStyle = "#f4f1ea";
    ctx.fillRect(0, 0, v.canvas.width, v.canvas.height);
    ctx.strokeStyle = "#ddd8cc";
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let i = 0; i <= m.width; i++) { ctx.moveTo(i * cell, 0); ctx.lineTo(i * cell, m.height * cell); }
    for (let j = 0; j <= m.height; j++) { ctx.moveTo(0, j * cell); ctx.lineTo(m.width * cell, j * cell); }
    ctx.stroke();
    ctx.strokeStyle = "#444";
    ctx.lineWidth = 3;
    ctx.strokeRect(1.5, 1.5, v.canvas.width - 3, v.canvas.height - 3);
    ctx.fillStyle = "#8c8c8c";
    const obst = v.trace.obstacles;
    for (let i = 0; i < obst.length; i += 2)
      ctx.fillRect(X(obst[i] / v.s) - cell / 2, Y(obst[i + 1] / v.s) - cell / 2, cell, cell);
    const b = bodiesAt(v, f), dec = decisionAt(v, t);
    ctx.fillStyle = "#8b5a2b";
    b.dynamic.forEach(q => ctx.fillRect(X(q[0]) - cell * 0.45, Y(q[1]) - cell * 0.45, cell * 0.9, cell * 0.9));
    if (state.trails) {  // the last 10 steps of every pursuer, read from the flat frames
      const fr = v.trace.frames.pursuers, P = m.n_pursuers, first = Math.max(0, f - 10 * m.frames_per_step);
      ctx.strokeStyle = "rgba(40,90,200,0.35)";
      ctx.lineWidth = 2;
      ctx.beginPath();
      for (let i = 0; i < P; i++) {
        for (let g = first; g <= f; g++) {
          const o = (g * P + i) * 2, x = X(fr[o] / v.s), y = Y(fr[o + 1] / v.s);
          g === first ? ctx.moveTo(x, y) : ctx.lineTo(x, y);
        }
      }
      ctx.stroke();
    }
    // An evader caught during the step vanishes at the step's end.
    const aliveNow = v.trace.steps.alive.slice(t * m.n_evaders, t * m.n_evaders + m.n_evaders);
    b.evaders.forEach((q, e) => {
      if (!aliveNow[e]) {
        ctx.strokeStyle = rgb(COLOURS.evader);
        ctx.lineWidth = 2;
        ctx.beginPath();
        ctx.moveTo(X(q[0]) - cell * 0.25, Y(q[1]) - cell * 0.25); ctx.lineTo(X(q[0]) + cell * 0.25, Y(q[1]) + cell * 0.25);
        ctx.moveTo(X(q[0]) + cell * 0.25, Y(q[1]) - cell * 0.25); ctx.lineTo(X(q[0]) - cell * 0.25, Y(q[1]) + cell * 0.25);
        ctx.stroke();
        return;
      }
      ctx.fillStyle = rgb(COLOURS.evader);
      ctx.beginPath(); ctx.arc(X(q[0]), Y(q[1]), cell * 0.32, 0, 2 * Math.PI); ctx.fill();
    });
    b.pursuers.forEach((q, i) => {
      let colour = COLOURS.neutral;
      if (dec.weights) {
        const w = dec.weights[i];
        colour = COLOURS.heads[m.heads[w.indexOf(Math.max(...w))]];
      }
      if (state.sensing) {
        ctx.strokeStyle = "rgba(40,90,200,0.3)";
        ctx.lineWidth = 1;
        ctx.beginPath(); ctx.arc(X(q[0]), Y(q[1]), m.r_s * cell, 0, 2 * Math.PI); ctx.stroke();
      }
      ctx.fillStyle = rgb(colour);
      ctx.beginPath(); ctx.arc(X(q[0]), Y(q[1]), cell * 0.36, 0, 2 * Math.PI); ctx.fill();
      if (state.selected && state.selected[0] === v.k && state.selected[1] === i) {
        ctx.strokeStyle = "#000"; ctx.lineWidth = 3;
        ctx.beginPath(); ctx.arc(X(q[0]), Y(q[1]), cell * 0.5, 0, 2 * Math.PI); ctx.stroke();
      }
      if (t < m.steps) drawArrows(v, X(q[0]), Y(q[1]), i, dec);
    });
    v.status.textContent = `step ${t} / ${m.steps} · captured ${dec.captured} / ${m.n_evaders}` +
      (t === m.steps ? ` · ${m.outcome}` : "");
    v.status.dataset.step = t;
    v.status.dataset.captured = dec.captured;
  }

  // Arrow length 1.2 sqrt(|wF|) cells, at most 2.5 (video.palette); the sum near-black.
  function arrow(ctx, x, y, vx, vy, cell, colour, minimum) {
    const mag = Math.hypot(vx, vy);
    if (mag < 1e-9) return;
    const len = Math.max(Math.min(COLOURS.gain * Math.sqrt(mag), COLOURS.max), minimum) * cell;
    const ux = vx / mag, uy = -vy / mag;
    const ex = x + ux * len, ey = y + uy * len;
    ctx.strokeStyle = colour; ctx.fillStyle = colour; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(ex, ey); ctx.stroke();
    ctx.beginPath(); ctx.moveTo(ex, ey);
    ctx.lineTo(ex - 6 * ux + 3 * uy, ey - 6 * uy - 3 * ux); ctx.lineTo(ex - 6 * ux - 3 * uy, ey - 6 * uy + 3 * ux);
    ctx.fill();
  }
  function drawArrows(v, x, y, i, dec) {
    for (let h = 0; h < v.K; h++) {
      const w = dec.weights ? dec.weights[i][h] : 1, f = dec.forces[i * v.K + h];
      arrow(v.ctx, x, y, w * f[0], w * f[1], v.cell, rgb(COLOURS.heads[v.m.heads[h]]), 0);
    }
    const c = dec.control[i];
    if (dec.move[i] !== 4) arrow(v.ctx, x, y, c[0], c[1], v.cell, rgb(COLOURS.total), COLOURS.total_min);
  }

  // The weights panel: the mean weight of every head over the pursuers (the selected
  // pursuer's alone once one is clicked), drawn once; the cursor is drawn per frame.
  function drawWeightsBackground(v) {
    const {pctx, panel, m} = v;
    const off = document.createElement("canvas");
    off.width = panel.width; off.height = panel.height;
    const c = off.getContext("2d");
    c.fillStyle = "#fff"; c.fillRect(0, 0, off.width, off.height);
    if (m.has_weights && m.steps > 0) {
      const P = m.n_pursuers, K = v.K, w = v.trace.steps.weights;
      const sel = state.selected && state.selected[0] === v.k ? state.selected[1] : null;
      for (let h = 0; h < K; h++) {
        c.strokeStyle = rgb(COLOURS.heads[m.heads[h]]); c.lineWidth = 1.5;
        c.beginPath();
        for (let t = 0; t < m.steps; t++) {
          let sum = 0;
          if (sel === null) { for (let i = 0; i < P; i++) sum += w[(t * P + i) * K + h]; sum /= P; }
          else sum = w[(t * P + sel) * K + h];
          const x = (t + 0.5) / m.steps * off.width, y = off.height - 4 - sum / v.s * (off.height - 8);
          t === 0 ? c.moveTo(x, y) : c.lineTo(x, y);
        }
        c.stroke();
      }
      c.fillStyle = "#333"; c.font = "11px sans-serif";
      c.fillText(sel === null ? "mean weights" : `pursuer ${sel} weights`, 4, 12);
    } else {
      c.fillStyle = "#777"; c.font = "12px sans-serif";
      c.fillText(`${m.policy}: no role weights`, 6, 16);
    }
    v.panelImage = off;
    pctx.drawImage(off, 0, 0);
  }
  function drawCursor(v) {
    v.pctx.drawImage(v.panelImage, 0, 0);
    const x = localFrame(v) / Math.max(1, v.m.steps * v.m.frames_per_step) * v.panel.width;
    v.pctx.strokeStyle = "#000"; v.pctx.lineWidth = 1;
    v.pctx.beginPath(); v.pctx.moveTo(x, 0); v.pctx.lineTo(x, v.panel.height); v.pctx.stroke();
  }

  const MOVE_NAMES = ["up", "down", "left", "right", "stay"];
  const fmt = x => x.toFixed(3);
  function drawSide() {
    const side = document.getElementById("side");
    if (!state.selected) { side.innerHTML = "<p>Click a pursuer to see what it saw and why it moved.</p>"; return; }
    const [k, i] = state.selected, v = views[k], t = Math.min(localStep(v), v.m.steps - 1);
    const dec = decisionAt(v, t), m = v.m;
    const sp = dec.seenPursuers[i], se = dec.seenEvaders[i];
    const neighbours = (row, n) => {
      const out = [];
      for (let j = 0; j < n; j++) if (row[3 * j + 2] > 0.5)
        out.push(`(${fmt(row[3 * j] * m.r_s)}, ${fmt(row[3 * j + 1] * m.r_s)})`);
      return out.length ? out.join(" ") : "none";
    };
    let html = `<h3>${views.length > 1 ? `${m.label} · ` : ""}pursuer ${i} at step ${t}</h3><table>`;
    if (dec.weights) m.heads.forEach((h, j) => {
      html += `<tr><td>w ${COLOURS.labels[h]}</td><td class="w" data-head="${h}">${fmt(dec.weights[i][j])}</td></tr>`;
    });
    m.heads.forEach((h, j) => {
      const f = dec.forces[i * v.K + j];
      html += `<tr><td>F ${h}</td><td>(${fmt(f[0])}, ${fmt(f[1])})</td></tr>`;
    });
    const c = dec.control[i];
    html += `<tr><td>F total</td><td>(${fmt(c[0])}, ${fmt(c[1])})</td></tr>`;
    html += `<tr><td>move (Eq. 19)</td><td id="side-move">${MOVE_NAMES[dec.move[i]]}</td></tr>`;
    html += `<tr><td>invalid move</td><td id="side-invalid">${dec.invalid[i] ? "yes" : "no"}</td></tr>`;
    html += `<tr><td>pursuers seen</td><td>${neighbours(sp, 4)}</td></tr>`;
    html += `<tr><td>evaders seen</td><td>${neighbours(se, 2)}</td></tr>`;
    if (dec.memory) {
      const mm = dec.memory[i];
      html += `<tr><td>memory</td><td>${mm[3] > 0.5 ? `(${fmt(mm[0] * m.r_s)}, ${fmt(mm[1] * m.r_s)}), age ${Math.round(mm[2] * 20)}` : "none"}</td></tr>`;
    }
    side.innerHTML = html + "</table>";
  }

  function draw() {
    const t0 = performance.now();
    views.forEach(v => { drawArena(v); drawCursor(v); });
    drawSide();
    const scrub = document.getElementById("scrub");
    scrub.value = state.frame;
    document.getElementById("clock").textContent = `frame ${state.frame} / ${nFrames - 1}`;
    state.lastDraw = performance.now() - t0;
  }
  function seek(f) { state.frame = Math.max(0, Math.min(nFrames - 1, Math.round(f))); draw(); }
  function select(k, i) {
    state.selected = [k, i];
    views.forEach(drawWeightsBackground);
    draw();
  }

  let last = null;
  function tick(now) {
    if (!state.playing) { last = null; return; }
    if (last !== null) {
      const fps = N / traces[0].meta.step_seconds * state.speed;
      const advance = (now - last) / 1000 * fps;
      if (advance >= 1) { last = now; if (state.frame >= nFrames - 1) { togglePlay(); return; } seek(state.frame + Math.floor(advance)); }
    } else last = now;
    requestAnimationFrame(tick);
  }
  function togglePlay() {
    state.playing = !state.playing;
    document.getElementById("play").textContent = state.playing ? "pause" : "play";
    if (state.playing) requestAnimationFrame(tick);
  }
  const stepBy = d => seek((Math.floor(state.frame / N) + d) * N);

  const scrub = document.getElementById("scrub");
  scrub.max = nFrames - 1;
  scrub.addEventListener("input", () => seek(Number(scrub.value)));
  document.getElementById("play").addEventListener("click", togglePlay);
  document.getElementById("back").addEventListener("click", () => stepBy(-1));
  document.getElementById("forward").addEventListener("click", () => stepBy(1));
  document.getElementById("speed").addEventListener("change", e => { state.speed = Number(e.target.value); });
  document.getElementById("sensing").addEventListener("change", e => { state.sensing = e.target.checked; draw(); });
  document.getElementById("trails").addEventListener("change", e => { state.trails = e.target.checked; draw(); });
  document.addEventListener("keydown", e => {
    if (e.key === " ") { e.preventDefault(); togglePlay(); }
    else if (e.key === "ArrowLeft") stepBy(-1);
    else if (e.key === "ArrowRight") stepBy(1);
  });
  const legend = document.getElementById("legend");
  legend.innerHTML = [...new Set(traces.flatMap(t => t.meta.heads))].map(h =>
    `<span style="color:${rgb(COLOURS.heads[h])}">■ ${COLOURS.labels[h]}</span>`).join(" ") +
    ` <span style="color:${rgb(COLOURS.evader)}">● evader</span> <span>→ sum (F total)</span>`;

  // For tests and scripts: what the page shows now, read from the trace it draws.
  window.replay = {
    seek, select, frames: nFrames, framesPerStep: N,
    step: k => localStep(views[k || 0]),
    state: k => {
      const v = views[k || 0], t = localStep(v), dec = decisionAt(v, t);
      return {frame: localFrame(v), step: t, captured: dec.captured, alive: dec.alive,
              weights: dec.weights, move: dec.move, ...bodiesAt(v, localFrame(v))};
    },
    drawTime: () => state.lastDraw,
    views: views.length,
    readyAt: 0,
  };
  draw();
  window.replay.readyAt = performance.now();
  document.body.dataset.ready = "1";
})();
