// Skywriter's live page: plain JavaScript and canvases, nothing loaded from elsewhere.
// Live runs stream over a WebSocket (/api/ws); finished runs are replayed from
// /api/replay and /api/frame/{i}. Actions go to POST /api/action with the token of the
// URL the terminal printed (kept for this tab, then removed from the address bar).
'use strict';

const COLORS = {
  live: '#ffd24a',     // commanding: the test looks for exactly this colour
  stopped: '#4aa3ff',
  killed: '#ff4a4a',
  delayed: '#ff9f1a',
  silent: '#9a9a9a',   // no command reached the world this step, for no known fault
};
const PIXEL = '#3d4a66';

const S = {
  meta: null, status: {}, rows: [], faults: [], frame: null, latency: null,
  missed: 0, late: 0, frames: 0, selected: null, token: '', replay: null,
  ri: 0, playing: false, summary: null, files: [], speed: [], wsOpen: false,
};
window.skyw = S; // for tests and curious users

const $ = (id) => document.getElementById(id);

function takeToken() {
  const u = new URL(location.href);
  const t = u.searchParams.get('token');
  if (t) {
    sessionStorage.setItem('skywriter-token', t);
    u.searchParams.delete('token');
    history.replaceState(null, '', u.pathname + u.search + u.hash);
  }
  S.token = t || sessionStorage.getItem('skywriter-token') || '';
}

function fmtH(h) { return (h === undefined || h === null || !isFinite(h)) ? '–' : h.toFixed(2) + ' h'; }
function fmtM(m) { return !isFinite(m) ? '–' : (m >= 1000 ? (m / 1000).toFixed(2) + ' km' : m.toFixed(0) + ' m'); }

function say(text, err) {
  const m = $('msg');
  m.textContent = text;
  m.className = err ? 'msg err' : 'msg';
}

// ---- satellites' states from the faults carried out up to a step ----
function satStates(upToStep) {
  const n = S.meta ? S.meta.satellites : 0;
  const st = new Array(n).fill('live');
  for (const f of S.faults) {
    if (upToStep !== undefined && f.step > upToStep) continue;
    if (!f.result || !f.result.startsWith('ok') || f.sat >= n) continue;
    switch (f.action) {
      case 'kill': st[f.sat] = 'killed'; break;
      case 'restart': st[f.sat] = 'live'; break;
      case 'stop': st[f.sat] = 'stopped'; break;
      case 'cont': if (st[f.sat] === 'stopped') st[f.sat] = 'live'; break;
      case 'delay': st[f.sat] = (f.delay_ms === 0) ? 'live' : 'delayed'; break;
      case 'delay_end': if (st[f.sat] === 'delayed') st[f.sat] = 'live'; break;
    }
  }
  return st;
}

// ---- the sky ----
let view = { cx: 0, cy: 0, scale: 1, pts: [] };

function rotated(x, y, phase, upright) {
  if (!upright) return [x, y];
  const c = Math.cos(-phase), s = Math.sin(-phase);
  return [c * x - s * y, s * x + c * y];
}

function drawSky() {
  const cv = $('sky'), g = cv.getContext('2d');
  const W = cv.width, H = cv.height;
  g.fillStyle = '#060a16';
  g.fillRect(0, 0, W, H);
  const f = S.frame;
  if (!f || !f.sats || f.sats.length === 0) {
    g.fillStyle = '#8a96b3';
    g.font = '14px system-ui';
    g.fillText(S.meta ? 'waiting for the first frame…' : 'loading…', 20, 30);
    view.pts = [];
    return;
  }
  const up = $('upright').checked;
  const st = satStates(S.replay ? f.step : undefined);
  const isLive = (s) => s.fresh && (st[s.sat] || 'live') !== 'killed' && st[s.sat] !== 'stopped';
  // The ground view of the report's image plots, (x, −y) with y up: along-track x to
  // the right, cross-track y downwards (the canvas's y grows downwards).
  const P = f.sats.map((s) => {
    const [x, y] = rotated(s.x, s.y, f.phase, up);
    const [dx, dy] = rotated(s.dx, s.dy, f.phase, up);
    return { sat: s.sat, x, y, dx, dy, fresh: s.fresh, live: isLive(s) };
  });
  // Positions are relative to the centroid of the whole swarm; satellites that are not
  // live (killed, stopped, silent) drift off and pull it along. The live satellites are
  // drawn about their own centroid set on that of their pixels, as the report's final
  // image draws the live swarm: a shift of all by the mean of (pixel − position) over
  // the live ones (none when every satellite is live).
  const L = P.filter((p) => p.live);
  const shifted = L.length > 0 && L.length < P.length;
  if (shifted) {
    const ox = L.reduce((a, p) => a + p.dx - p.x, 0) / L.length;
    const oy = L.reduce((a, p) => a + p.dy - p.y, 0) / L.length;
    for (const p of P) { p.x += ox; p.y += oy; }
  }
  // What was drawn, for the tests: the live satellites counted, and the mean of their
  // (position − pixel) in metres (0 when the shift is right, or when all are live).
  view.live = L.length;
  view.offset = L.length ? Math.hypot(L.reduce((a, p) => a + p.x - p.dx, 0) / L.length,
    L.reduce((a, p) => a + p.y - p.dy, 0) / L.length) : 0;
  let xs = P.map((p) => p.dx), ys = P.map((p) => p.dy);
  if ($('fitall').checked) { xs = xs.concat(P.map((p) => p.x)); ys = ys.concat(P.map((p) => p.y)); }
  const span = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys),
    (S.meta && S.meta.spacing_m) || 700);
  const scale = Math.min(W, H) / (span * ($('fitall').checked ? 1.15 : 1.6));
  const cx = (Math.max(...xs) + Math.min(...xs)) / 2, cy = (Math.max(...ys) + Math.min(...ys)) / 2;
  const X = (x) => W / 2 + (x - cx) * scale, Y = (y) => H / 2 + (y - cy) * scale;
  // Scale bar.
  const bar = Math.pow(10, Math.floor(Math.log10(span / 3)));
  g.strokeStyle = '#8a96b3'; g.fillStyle = '#8a96b3'; g.lineWidth = 1;
  g.beginPath(); g.moveTo(16, H - 16); g.lineTo(16 + bar * scale, H - 16); g.stroke();
  g.font = '12px system-ui';
  g.fillText(fmtM(bar), 16, H - 22);
  if ($('showpix').checked) {
    g.strokeStyle = PIXEL; g.lineWidth = 1.5;
    for (const p of P) { g.beginPath(); g.arc(X(p.dx), Y(p.dy), 7, 0, 2 * Math.PI); g.stroke(); }
  }
  view.pts = [];
  for (const p of P) {
    let x = X(p.x), y = Y(p.y);
    const off = x < 4 || y < 4 || x > W - 4 || y > H - 4;
    x = Math.min(Math.max(x, 4), W - 4); y = Math.min(Math.max(y, 4), H - 4);
    let k = st[p.sat] || 'live';
    if (k === 'live' && !p.fresh) k = 'silent';
    g.fillStyle = COLORS[k];
    g.beginPath(); g.arc(x, y, off ? 3 : 5, 0, 2 * Math.PI); g.fill();
    if (S.selected === p.sat) {
      g.strokeStyle = '#ffffff'; g.lineWidth = 2;
      g.beginPath(); g.arc(x, y, 9, 0, 2 * Math.PI); g.stroke();
    }
    view.pts.push({ sat: p.sat, x, y, state: k });
  }
  g.fillStyle = '#8a96b3';
  g.fillText(`${up ? 'upright (turned back by the phase ' + (f.phase % (2 * Math.PI)).toFixed(2) + ' rad)' : 'as seen now'}${shifted ? ` · centred on the ${L.length} live` : ''} · step ${f.step}`, 16, 18);
}

// The live satellites drawn and the mean of their (position − pixel), m.
S.drawnLive = () => ({ live: view.live, offset_m: view.offset });

// Where satellite k is drawn, in page coordinates (tests click there).
S.satXY = function (k) {
  const p = view.pts.find((q) => q.sat === k);
  if (!p) return null;
  const r = $('sky').getBoundingClientRect();
  const sx = r.width / $('sky').width, sy = r.height / $('sky').height;
  return { x: r.left + p.x * sx, y: r.top + p.y * sy, state: p.state };
};

function pick(ev) {
  const cv = $('sky'), r = cv.getBoundingClientRect();
  const x = (ev.clientX - r.left) * cv.width / r.width, y = (ev.clientY - r.top) * cv.height / r.height;
  let best = null, bd = 14 * 14;
  for (const p of view.pts) {
    const d = (p.x - x) ** 2 + (p.y - y) ** 2;
    if (d < bd) { bd = d; best = p; }
  }
  S.selected = best ? best.sat : null;
  showSelected();
  draw();
}

function showSelected() {
  $('selsat').textContent = S.selected === null ? '– (click one)' : String(S.selected);
  const st = S.selected === null ? '' : (view.pts.find((p) => p.sat === S.selected) || {}).state || '';
  $('selstate').textContent = st;
  $('selstate').style.color = COLORS[st] || '';
}

// ---- curves ----
function axes(g, W, H, pad) {
  g.fillStyle = '#060a16'; g.fillRect(0, 0, W, H);
  g.strokeStyle = '#22305a'; g.lineWidth = 1;
  g.strokeRect(pad.l, pad.t, W - pad.l - pad.r, H - pad.t - pad.b);
}

function tRange() {
  const dur = S.meta ? S.meta.n_steps * S.meta.step_s / 3600 : 1;
  return [0, Math.max(dur, 1e-6)];
}

// The faults on the time axis: a dashed line each, labelled in a band above the plot
// (`pad.t` pixels high, FAULT_LINES lines). Faults of one action at one time share a
// label ("kill 5, 17, 40"); a label that would overlap one before it goes a line lower,
// and one that would run off the right edge ends at its line instead.
const FAULT_LINES = 3;
function drawFaultMarks(g, X, pad, W, H, upTo) {
  g.font = '10px system-ui';
  const groups = [];
  for (const f of S.faults) {
    if (upTo !== undefined && f.at_h > upTo) continue;
    const last = groups[groups.length - 1];
    if (last && last.action === f.action && Math.abs(last.at_h - f.at_h) < 1e-9) last.sats.push(f.sat);
    else groups.push({ action: f.action, at_h: f.at_h, sats: [f.sat] });
  }
  const ends = new Array(FAULT_LINES).fill(-Infinity);
  for (const f of groups) {
    const x = X(f.at_h);
    g.strokeStyle = f.action === 'kill' ? COLORS.killed : f.action === 'stop' ? COLORS.stopped
      : f.action.startsWith('delay') ? COLORS.delayed : '#7fd18b';
    g.setLineDash([3, 3]); g.beginPath(); g.moveTo(x, 2); g.lineTo(x, H - pad.b); g.stroke(); g.setLineDash([]);
    g.fillStyle = g.strokeStyle;
    const label = `${f.action.replace('_', ' ')} ${f.sats.join(', ')}`;
    const w = g.measureText(label).width;
    const lx = x + 2 + w > W - 2 ? x - 2 - w : x + 2;
    let k = ends.findIndex((e) => lx > e + 6);
    if (k < 0) k = ends.indexOf(Math.min(...ends));
    ends[k] = Math.max(ends[k], lx + w);
    g.fillText(label, lx, 11 + 11 * k);
  }
}

function line(g, rows, X, Y, key, color, dash) {
  g.strokeStyle = color; g.setLineDash(dash || []); g.lineWidth = 1.4;
  g.beginPath();
  let on = false;
  // At most about 3000 points per curve (a long run has many more steps than pixels).
  const every = Math.max(1, Math.ceil(rows.length / 3000));
  for (let i = 0; i < rows.length; i += every) {
    const r = rows[i];
    const v = r[key];
    if (!isFinite(v)) { on = false; continue; }
    const x = X(r.t_h), y = Y(v);
    if (on) g.lineTo(x, y); else { g.moveTo(x, y); on = true; }
  }
  g.stroke(); g.setLineDash([]);
}

function cursorT() {
  if (S.replay && S.frame) return S.frame.t_s / 3600;
  return undefined;
}

function drawErrors() {
  const cv = $('errors'), g = cv.getContext('2d'), W = cv.width, H = cv.height;
  const pad = { l: 52, r: 44, t: 8 + 11 * FAULT_LINES, b: 22 };
  axes(g, W, H, pad);
  const [t0, t1] = tRange();
  const X = (t) => pad.l + (t - t0) / (t1 - t0) * (W - pad.l - pad.r);
  const lo = 1, hi = 1e6;
  const Y = (m) => H - pad.b - (Math.log10(Math.min(Math.max(m, lo), hi)) - 0) / 6 * (H - pad.t - pad.b);
  const Yf = (f) => H - pad.b - f * (H - pad.t - pad.b);
  g.fillStyle = '#8a96b3'; g.font = '10px system-ui';
  for (let e = 0; e <= 6; e++) {
    const y = Y(Math.pow(10, e));
    g.fillText(e < 3 ? `${Math.pow(10, e)} m` : `${Math.pow(10, e - 3)} km`, 4, y + 3);
    g.strokeStyle = '#141c33'; g.beginPath(); g.moveTo(pad.l, y); g.lineTo(W - pad.r, y); g.stroke();
  }
  for (let f = 0; f <= 1; f += 0.5) g.fillText(`${f * 100}%`, W - pad.r + 4, Yf(f) + 3);
  const ticks = Math.max(1, Math.round((t1 - t0) / 8));
  for (let t = 0; t <= t1; t += ticks) g.fillText(`${t} h`, X(t) - 6, H - 6);
  const ct = cursorT();
  const rows = ct === undefined ? S.rows : S.rows.filter((r) => r.t_h <= ct + 1e-9);
  drawFaultMarks(g, X, pad, W, H, ct);
  line(g, rows, X, Y, 'median_m', '#ffffff');
  line(g, rows, X, Y, 'p90_m', '#c9a0ff', [5, 3]);
  line(g, rows, X, Y, 'live_median_m', COLORS.live, [2, 2]);
  line(g, rows, X, Yf, 'in_place', '#7fd18b');
  g.font = '11px system-ui';
  const key = [['median (3-D)', '#ffffff'], ['90th pct (plane)', '#c9a0ff'], ['live median', COLORS.live], ['in place', '#7fd18b']];
  key.forEach(([k, c], i) => { g.fillStyle = c; g.fillText(k, pad.l + 8 + i * 110, pad.t + 22); });
  if (ct !== undefined) { g.strokeStyle = '#ffffff'; g.beginPath(); g.moveTo(X(ct), pad.t); g.lineTo(X(ct), H - pad.b); g.stroke(); }
}

function drawAltitude() {
  const cv = $('altitude'), g = cv.getContext('2d'), W = cv.width, H = cv.height;
  const pad = { l: 44, r: 10, t: 10, b: 22 };
  axes(g, W, H, pad);
  const ct = cursorT();
  const rows = ct === undefined ? S.rows : S.rows.filter((r) => r.t_h <= ct + 1e-9);
  if (S.rows.length === 0) return;
  const [t0, t1] = tRange();
  let a = Infinity, b = -Infinity;
  for (const r of S.rows) {
    if (isFinite(r.alt_min_km)) a = Math.min(a, r.alt_min_km);
    if (isFinite(r.alt_max_km)) b = Math.max(b, r.alt_max_km);
  }
  if (!isFinite(a) || !isFinite(b)) return;
  if (b - a < 1) { a -= 0.5; b += 0.5; }
  const X = (t) => pad.l + (t - t0) / (t1 - t0) * (W - pad.l - pad.r);
  const Y = (h) => H - pad.b - (h - a) / (b - a) * (H - pad.t - pad.b);
  g.fillStyle = '#8a96b3'; g.font = '10px system-ui';
  for (let i = 0; i <= 4; i++) { const h = a + (b - a) * i / 4; g.fillText(h.toFixed(0), 4, Y(h) + 3); }
  g.fillStyle = 'rgba(74,163,255,0.25)';
  g.beginPath();
  const every = Math.max(1, Math.ceil(rows.length / 3000));
  for (let i = 0; i < rows.length; i += every) {
    const x = X(rows[i].t_h), y = Y(rows[i].alt_max_km);
    if (i) g.lineTo(x, y); else g.moveTo(x, y);
  }
  for (let i = rows.length - 1; i >= 0; i -= every) g.lineTo(X(rows[i].t_h), Y(rows[i].alt_min_km));
  g.fill();
  line(g, rows, X, Y, 'alt_mean_km', '#4aa3ff');
}

function drawLatency() {
  const cv = $('latency'), g = cv.getContext('2d'), W = cv.width, H = cv.height;
  const pad = { l: 10, r: 10, t: 10, b: 22 };
  axes(g, W, H, pad);
  const L = S.latency;
  g.fillStyle = '#8a96b3'; g.font = '12px system-ui';
  if (!L || !L.buckets || L.buckets.length === 0) {
    g.fillText(S.meta && S.meta.mode === 'in-process' ? 'in-process: no messaging' : 'no round trips yet', 20, 30);
    return;
  }
  const lx = (us) => Math.log10(Math.max(us, 1));
  const a = Math.floor(lx(L.buckets[0][0]) - 0.2), b = Math.ceil(lx(L.buckets[L.buckets.length - 1][0]) + 0.1);
  const X = (us) => pad.l + (lx(us) - a) / Math.max(b - a, 1e-9) * (W - pad.l - pad.r);
  const top = L.buckets.reduce((m, x) => Math.max(m, x[1]), 1);
  g.fillStyle = '#4aa3ff';
  let prev = L.buckets[0][0] / Math.pow(2, 0.25);
  for (const [up, c] of L.buckets) {
    const h = c / top * (H - pad.t - pad.b - 30);
    g.fillRect(X(prev), H - pad.b - h, Math.max(X(up) - X(prev) - 1, 1), h);
    prev = up;
  }
  g.fillStyle = '#8a96b3'; g.font = '10px system-ui';
  for (let e = a; e <= b; e++) g.fillText(e < 3 ? `${Math.pow(10, e)} µs` : `${Math.pow(10, e - 3)} ms`, X(Math.pow(10, e)) - 8, H - 6);
  g.fillStyle = '#dfe6f5'; g.font = '12px system-ui';
  g.fillText(`p50 ${L.p50_us.toFixed(0)} µs  p99 ${L.p99_us.toFixed(0)} µs  max ${L.max_us.toFixed(0)} µs  (${L.count})`, pad.l + 8, pad.t + 14);
}

// ---- header ----
function drawHeader() {
  const m = S.meta; if (!m) return;
  const f = S.frame;
  $('name').textContent = m.name;
  $('mode').textContent = S.replay ? `replay · ${m.mode}` : m.mode;
  const st = $('state');
  if (S.status.error) { st.textContent = 'failed'; st.className = 'badge failed'; }
  else if (S.status.finished) { st.textContent = 'finished'; st.className = 'badge finished'; }
  else if (S.status.paused) { st.textContent = 'paused'; st.className = 'badge paused'; }
  else { st.textContent = S.replay ? (S.playing ? 'playing' : 'stopped') : 'running'; st.className = 'badge'; }
  $('nsteps').textContent = m.n_steps;
  $('step').textContent = f ? f.step : '–';
  $('simtime').textContent = f ? `${fmtH(f.t_s / 3600)} / ${fmtH(m.n_steps * m.step_s / 3600)}` : '–';
  const last = S.rows.length ? S.rows[S.rows.length - 1] : null;
  const row = S.replay && f ? S.rows.find((r) => r.step === f.step) || last : last;
  $('livecount').textContent = row ? `${row.live} / ${row.separated}` : '–';
  $('missed').textContent = S.missed; $('late').textContent = S.late;
  if (!S.replay && S.speed.length >= 2) {
    const [a, b] = [S.speed[0], S.speed[S.speed.length - 1]];
    const dw = b.wall - a.wall, dt = b.t - a.t;
    $('speed').textContent = dw > 0 ? `×${(dt / dw).toFixed(0)} (${((b.step - a.step) / dw).toFixed(0)} steps/s)` : '–';
  } else if (S.replay) {
    $('speed').textContent = `${$('rspeed').value} steps/s`;
  }
  $('tokennote').hidden = !(m.actions.length > 0 && !S.token);
  for (const b of document.querySelectorAll('#satactions button, #clockbox button, #clockbox select')) {
    b.disabled = m.actions.length === 0 || S.status.finished;
  }
  $('satbox').hidden = m.actions.length === 0;
  $('clockbox').hidden = m.actions.length === 0;
}

function drawFaults() {
  const ol = $('faults');
  const ct = cursorT();
  const items = S.faults.filter((f) => ct === undefined || f.at_h <= ct + 1e-9)
    .map((f) => `${f.at_h.toFixed(2)} h (step ${f.step}): ${f.action} ${f.sat}${f.delay_ms ? ' ' + f.delay_ms + ' ms' : ''} — ${f.result}${f.source && f.source !== 'scenario' ? ' [' + f.source + ']' : ''}`);
  const html = items.map((t) => `<li>${t.replace(/</g, '&lt;')}</li>`).join('');
  if (ol.innerHTML !== html) ol.innerHTML = html;
}

function drawLegend() {
  const l = $('legend');
  if (l.childElementCount) return;
  for (const [k, c] of Object.entries(COLORS)) {
    const s = document.createElement('span');
    s.innerHTML = `<i style="background:${c}"></i>${k}`;
    l.appendChild(s);
  }
  const s = document.createElement('span');
  s.innerHTML = `<i style="border:1.5px solid ${PIXEL};background:none"></i>desired pixel`;
  l.appendChild(s);
}

// The clock and the sky are drawn at the frame rate, the plots at most every PLOT_MS
// while the run goes on (they change little between two frames, and a browser on the
// machine of the run takes its processors from the run).
const PLOT_MS = 250;
let dirty = false, lastPlots = -Infinity, plotTimer = null;
function draw() {
  if (dirty) return;
  dirty = true;
  requestAnimationFrame(() => {
    dirty = false;
    drawHeader(); drawSky(); drawLegend(); showSelected();
    const now = performance.now();
    if (S.replay || S.status.finished || now - lastPlots >= PLOT_MS) {
      lastPlots = now;
      drawErrors(); drawAltitude(); drawLatency(); drawFaults();
    } else if (!plotTimer) {
      plotTimer = setTimeout(() => { plotTimer = null; draw(); }, PLOT_MS - (now - lastPlots));
    }
  });
}

// ---- files ----
async function loadFiles() {
  try {
    const r = await fetch('api/files');
    if (!r.ok) return;
    const v = await r.json();
    const ul = $('files');
    ul.innerHTML = '';
    for (const f of v) {
      const li = document.createElement('li');
      const a = document.createElement('a');
      a.href = 'files/' + encodeURIComponent(f.name);
      a.textContent = f.name;
      a.download = f.name;
      li.appendChild(a);
      li.appendChild(document.createTextNode(` ${(f.bytes / 1024).toFixed(1)} KiB`));
      ul.appendChild(li);
    }
  } catch (e) { /* the server is gone: keep the list */ }
}

// ---- actions ----
async function act(body) {
  say(`${body.op}${body.sat !== undefined ? ' ' + body.sat : ''}…`);
  try {
    const r = await fetch('api/action', {
      method: 'POST',
      headers: { 'Content-Type': 'application/json', 'X-Skywriter-Token': S.token },
      body: JSON.stringify(body),
    });
    const v = await r.json().catch(() => ({}));
    S.lastAction = { status: r.status, body: v };
    if (r.ok) say(`${body.op}${body.sat !== undefined ? ' ' + body.sat : ''}: ${v.message || 'ok'}`);
    else say(`refused (${r.status}): ${v.error || r.statusText}`, true);
  } catch (e) {
    S.lastAction = { status: 0, body: { error: String(e) } };
    say(`the server did not answer: ${e}`, true);
  }
}

function wire() {
  $('sky').addEventListener('click', pick);
  for (const b of document.querySelectorAll('#satactions button')) {
    b.addEventListener('click', () => {
      if (S.selected === null) { say('click a satellite first', true); return; }
      const body = { op: b.dataset.op, sat: S.selected };
      if (b.dataset.op === 'delay') body.ms = Number($('delayms').value);
      act(body);
    });
  }
  $('pause').addEventListener('click', () => act({ op: 'pause' }));
  $('resume').addEventListener('click', () => act({ op: 'resume' }));
  $('pace').addEventListener('change', () => act({ op: 'pace', pace: Number($('pace').value) }));
  for (const id of ['upright', 'showpix', 'fitall']) $(id).addEventListener('change', draw);
  window.addEventListener('keydown', (e) => {
    if (e.key === ' ' && S.replay) { e.preventDefault(); togglePlay(); }
  });
}

// ---- live ----
// The pace the run has, in the menu (a pace from --pace that is none of its entries
// gets an entry of its own).
function showPace(p) {
  const sel = $('pace'), v = String(p);
  if (![...sel.options].some((o) => o.value === v)) {
    const o = document.createElement('option');
    o.value = v;
    o.textContent = `${v} steps/s`;
    sel.appendChild(o);
  }
  sel.value = v;
}

function onData(m) {
  if (m.rows) S.rows.push(...m.rows);
  if (m.faults) S.faults.push(...m.faults);
  if (m.status) {
    const was = S.status.finished;
    S.status = m.status;
    if (m.status.pace !== undefined) showPace(m.status.pace || 0);
    if (m.status.finished && !was) { say(m.status.error ? `the run failed: ${m.status.error}` : 'the run has finished', !!m.status.error); loadFiles(); }
  }
  if (m.summary) S.summary = m.summary;
  if (m.frame) {
    S.frame = m.frame;
    S.frames += 1;
    S.missed = m.frame.missed; S.late = m.frame.late;
    if (m.frame.latency) S.latency = m.frame.latency;
    S.speed.push({ wall: m.frame.wall_s, t: m.frame.t_s, step: m.frame.step });
    while (S.speed.length > 2 && S.speed[S.speed.length - 1].wall - S.speed[0].wall > 3) S.speed.shift();
  }
  draw();
}

function connect() {
  const u = new URL('api/ws', location.href);
  u.protocol = u.protocol === 'https:' ? 'wss:' : 'ws:';
  const ws = new WebSocket(u);
  ws.onopen = () => { S.wsOpen = true; };
  ws.onmessage = (e) => {
    let m;
    try { m = JSON.parse(e.data); } catch (err) { return; }
    if (m.t === 'hello') { S.meta = m.meta; S.status = m.status; S.rows = []; S.faults = []; draw(); }
    else if (m.t === 'data') onData(m);
  };
  ws.onclose = () => {
    S.wsOpen = false;
    if (!S.status.finished) say('disconnected from the run (it has ended, or the launcher is gone)', true);
    draw();
  };
}

// ---- replay ----
let fetching = false, wanted = null;
async function showFrame(i) {
  wanted = i;
  if (fetching) return;
  fetching = true;
  try {
    while (wanted !== null) {
      const k = wanted; wanted = null;
      const r = await fetch(`api/frame/${k}`);
      if (!r.ok) { say(`frame ${k}: ${r.status}`, true); break; }
      S.frame = await r.json();
      S.ri = k;
      S.frames += 1;
      draw();
    }
  } finally { fetching = false; }
}

function togglePlay() {
  S.playing = !S.playing;
  $('play').textContent = S.playing ? '❚❚ pause' : '▶ play';
  if (S.playing && S.ri >= S.replay.frames.length - 1) { $('slider').value = 0; showFrame(0); }
  draw();
}

function playLoop() {
  let last = performance.now(), acc = 0;
  const tick = (now) => {
    const dt = (now - last) / 1000; last = now;
    if (S.playing && S.replay && !fetching) {
      acc += dt * Number($('rspeed').value);
      const steps = Math.floor(acc);
      if (steps >= 1) {
        acc -= steps;
        // Frames are steps apart (or 10 minutes apart from image_frames.csv).
        const fr = S.replay.frames, cur = fr[S.ri] ? fr[S.ri].step : 0;
        let j = S.ri;
        while (j < fr.length - 1 && fr[j + 1].step <= cur + steps) j++;
        if (j === S.ri && j < fr.length - 1) j++;
        $('slider').value = j;
        showFrame(j);
        if (j >= fr.length - 1) togglePlay();
      }
    } else acc = 0;
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
}

async function startReplay() {
  const r = await fetch('api/replay');
  if (!r.ok) { say(`cannot load the run: ${r.status}`, true); return; }
  const v = await r.json();
  S.replay = v;
  S.rows = v.rows; S.faults = v.faults; S.latency = v.latency; S.summary = v.summary;
  S.status = {};
  S.missed = (v.summary && v.summary.missed_commands) || 0;
  S.late = (v.summary && v.summary.late_commands) || 0;
  $('replay').hidden = false;
  const sl = $('slider');
  sl.max = Math.max(v.frames.length - 1, 0);
  sl.addEventListener('input', () => showFrame(Number(sl.value)));
  $('play').addEventListener('click', togglePlay);
  $('rspeed').addEventListener('change', draw);
  await showFrame(0);
  playLoop();
  say(`replay of ${S.meta.dir || 'a finished run'} (${v.frames.length} frames from ${v.positions_from}); space plays and pauses`);
}

async function main() {
  takeToken();
  wire();
  draw();
  const r = await fetch('api/meta');
  const v = await r.json();
  S.meta = v.meta;
  S.status = v.status;
  loadFiles();
  if (S.meta.live) {
    connect();
    setInterval(() => { if (!S.status.finished) loadFiles(); }, 15000);
  } else {
    await startReplay();
  }
  draw();
}

main().catch((e) => say(`the page failed to start: ${e}`, true));
