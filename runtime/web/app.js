// mission web: the page. Everything it shows is derived from the run's
// events (the journal's lines) plus the run's description (machine tree,
// declared feedback, map), so a live run and a replayed journal look alike.
'use strict';

const TOKEN = new URLSearchParams(location.search).get('token');
const api = (p) => (TOKEN ? p + (p.includes('?') ? '&' : '?') + 'token=' + encodeURIComponent(TOKEN) : p);
const $ = (id) => document.getElementById(id);
const NS = 'http://www.w3.org/2000/svg';

function svg(tag, attrs, parent) {
  const e = document.createElementNS(NS, tag);
  for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}
function html(tag, attrs, text, parent) {
  const e = document.createElement(tag);
  for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
  if (text !== undefined && text !== null) e.textContent = text;
  if (parent) parent.appendChild(e);
  return e;
}
const BAD = new Set(['error', 'timeout', 'aborted', 'estopped', 'interrupted', 'link_lost']);
const fmt = (x) => (typeof x === 'number' ? (Math.abs(x) >= 1000 || (x !== 0 && Math.abs(x) < 0.01) ? x.toExponential(2) : x.toFixed(3).replace(/\.?0+$/, '')) : String(x));
const COLORS = ['#2563eb', '#dc2626', '#16a34a', '#9333ea', '#ea580c', '#0891b2', '#4b5563', '#ca8a04'];

// ------------------------------------------------------------------ state

const App = {
  info: { control: false, live: false },
  runs: [],
  run: null,          // selected run id
  runInfo: null,      // its entry in /api/runs
  meta: null,         // /api/runs/{run}/meta
  es: null,           // EventSource
  events: [],         // every event of the run, in seq order
  synced: false,
  follow: true,       // the cursor follows the newest event
  cursor: 0,          // elapsed time shown (s), when not following
  model: null,
  applied: 0,         // events[0..applied) are in the model
  layout: null,
  nodes: new Map(),   // path -> {g, kind, ...}
  plotsBySkill: {},
  playing: false,
  dirty: false,
  arrived: [],        // events received since the last render (latency)
  stats: { latencies: [], arrivals: [], renders: 0, renderMs: [], frames: [], parts: {} },
};
window.monitor = App;

/// Keeps a measurement, and only the newest 200,000 of a kind: a page left
/// open for days must not grow without bound.
function keep(list, v) {
  list.push(v);
  if (list.length > 200000) list.splice(0, list.length - 200000);
}

function newModel() {
  return {
    seq: -1, t: 0, mission: '', states: new Map(), active: new Set(), bars: [], open: new Map(), order: [],
    series: new Map(), trail: [], route: null, blackboard: new Map(), bbVersion: 0, paused: false,
    finished: null, skillOf: new Map(), exits: new Map(),
  };
}

function stateInfo(m, path) {
  let s = m.states.get(path);
  if (!s) {
    s = { visits: 0, retries: 0, outcome: null, halted: false };
    m.states.set(path, s);
    m.order.push(path);
  }
  return s;
}

function dig(v, path) {
  for (const k of path.split('.')) {
    if (v === null || v === undefined) return undefined;
    v = v[k];
  }
  return v;
}

function apply(m, e) {
  m.seq = e.seq;
  m.t = Math.max(m.t, e.elapsed || 0);
  switch (e.event) {
    case 'mission_started': m.mission = e.mission || ''; break;
    case 'state_entered': {
      const s = stateInfo(m, e.state);
      s.visits += 1;
      if (e.attempt > 0) s.retries += 1;
      if (e.skill) m.skillOf.set(e.state, e.skill);
      m.active.add(e.state);
      const bar = { path: e.state, start: e.elapsed, end: null, outcome: null };
      m.bars.push(bar);
      m.open.set(e.state, bar);
      break;
    }
    case 'state_exited': {
      const s = stateInfo(m, e.state);
      s.outcome = e.outcome;
      s.halted = !!e.halted;
      m.active.delete(e.state);
      const bar = m.open.get(e.state);
      if (bar) { bar.end = e.elapsed; bar.outcome = e.outcome; bar.halted = !!e.halted; m.open.delete(e.state); }
      if (e.next && e.next.startsWith('outcome:')) {
        const parent = e.state.split('/').slice(0, -1).join('/');
        m.exits.set(parent + '|' + e.next.slice(8), e.seq);
      }
      break;
    }
    case 'skill_feedback': {
      const skill = m.skillOf.get(e.state) || e.skill;
      const specs = App.plotsBySkill[skill] || [];
      for (const p of specs) {
        const v = dig(e.data, p.path);
        if (p.role === 'route') { if (Array.isArray(v)) m.route = v; continue; }
        if (p.role === 'pose' && Array.isArray(v) && v.length >= 2) m.trail.push([v[0], v[1], v[2] || 0, e.elapsed]);
        const vals = p.lines === 1 ? [v] : (Array.isArray(v) ? v : []);
        if (!vals.length || !vals.every((x) => typeof x === 'number')) continue;
        const key = skill + '|' + p.path + '|' + e.state;
        let s = m.series.get(key);
        if (!s) { s = { skill, field: p.path, state: e.state, lines: p.lines, doc: p.description, pts: [], lo: Infinity, hi: -Infinity }; m.series.set(key, s); }
        s.pts.push([e.elapsed, vals]);
        for (const x of vals) { if (x < s.lo) s.lo = x; if (x > s.hi) s.hi = x; }
      }
      break;
    }
    case 'blackboard_set': m.blackboard.set(e.key, e.value); m.bbVersion += 1; break;
    case 'paused': m.paused = true; break;
    case 'resumed': m.paused = false; break;
    case 'mission_resumed': m.paused = false; break;
    case 'mission_finished': {
      m.finished = { outcome: e.outcome, success: e.success };
      m.active.clear();
      m.exits.set(m.mission + '|' + e.outcome, e.seq);
      for (const bar of m.open.values()) bar.end = e.elapsed;
      m.open.clear();
      break;
    }
    default: break;
  }
}

// ------------------------------------------------------------------ data

async function getJSON(p) {
  const r = await fetch(api(p), { cache: 'no-store' });
  if (!r.ok) throw new Error((await r.json().catch(() => ({}))).error || r.statusText);
  return r.json();
}

async function refreshRuns() {
  try {
    App.runs = await getJSON('/api/runs');
    $('conn').textContent = App.info.live ? 'following the network' : 'replaying journals';
  } catch (err) {
    $('conn').textContent = 'monitor unreachable: ' + err.message;
    return;
  }
  const wanted = new URLSearchParams(location.search).get('run');
  if (!App.run) {
    const pick = (wanted && App.runs.find((r) => r.run === wanted))
      || (!wanted && (App.runs.find((r) => r.alive) || App.runs[App.runs.length - 1]));
    if (pick) select(pick.run);
  }
  App.runInfo = App.runs.find((r) => r.run === App.run) || App.runInfo;
  if (App.run && !App.meta?.machine && App.events.length) loadMeta();
  drawRuns();
  drawHeader();
}

function drawRuns() {
  const ul = $('runs');
  ul.textContent = '';
  $('no-runs').hidden = App.runs.length > 0;
  for (const r of App.runs) {
    const li = html('li', { 'data-run': r.run }, null, ul);
    if (r.run === App.run) li.className = 'selected';
    const dot = html('span', { class: 'dot' + (r.alive ? ' alive' : r.success === true ? ' ok' : r.success === false ? ' bad' : '') }, null, li);
    dot.title = r.alive ? 'alive' : 'finished';
    html('span', { class: 'id' }, r.run, li);
    const what = r.alive ? 'running' : (r.outcome || (r.source === 'journal' ? 'journal' : 'gone'));
    html('div', { class: 'sub' }, `${r.mission || '?'} · ${what} · ${r.events} events`, li);
    li.onclick = () => select(r.run);
  }
}

async function loadMeta() {
  if (App.loadingMeta) return;
  App.loadingMeta = true;
  try {
    const meta = await getJSON(`/api/runs/${encodeURIComponent(App.run)}/meta`);
    if (!meta.machine && App.meta) return;
    App.meta = meta;
    App.plotsBySkill = meta.plots || {};
    buildGraph();
    rebuild();
  } catch (err) {
    toast('run description: ' + err.message);
  } finally {
    App.loadingMeta = false;
  }
}

function select(run) {
  if (App.es) App.es.close();
  Object.assign(App, { run, meta: null, events: [], synced: false, follow: true, cursor: 0, model: newModel(), applied: 0, plotsBySkill: {} });
  App.runInfo = App.runs.find((r) => r.run === run) || null;
  const u = new URL(location.href);
  u.searchParams.set('run', run);
  history.replaceState(null, '', u);
  $('graph').textContent = '';
  $('graph').dataset.seq = '-1';
  App.nodes = new Map();
  App.layout = null;
  loadMeta();
  const es = new EventSource(api(`/api/runs/${encodeURIComponent(run)}/events?from=0`));
  App.es = es;
  es.onmessage = (m) => {
    const e = JSON.parse(m.data);
    if (e.seq < App.events.length) return;
    App.events.push(e);
    // Latency counts live events only, not the history a late joiner gets.
    if (App.synced) {
      App.arrived.push(e);
      keep(App.stats.arrivals, Date.now() - Date.parse(e.time));
    }
    if (e.event === 'mission_started' && !App.meta?.machine) loadMeta();
    schedule();
  };
  es.addEventListener('synced', () => { App.synced = true; App.stats.syncedAt = Date.now(); schedule(); });
  es.onerror = () => { $('conn').textContent = 'reconnecting…'; };
  drawRuns();
}

// ------------------------------------------------------------------ cursor

function lastTime() {
  const n = App.events.length;
  return n ? App.events[n - 1].elapsed || 0 : 0;
}

function shownTime() { return App.follow ? lastTime() : App.cursor; }

/// Brings the model to the cursor: forwards by applying, backwards by
/// starting again (a 50,000-event run replays in a few milliseconds).
function catchUp() {
  const t = shownTime();
  if (!App.model) App.model = newModel();
  if (!App.follow && App.applied > 0 && App.events[App.applied - 1].elapsed > t) {
    App.model = newModel();
    App.applied = 0;
  }
  const ev = App.events;
  while (App.applied < ev.length && (App.follow || (ev[App.applied].elapsed || 0) <= t)) {
    apply(App.model, ev[App.applied]);
    App.applied += 1;
  }
}

function rebuild() { App.model = newModel(); App.applied = 0; schedule(); }

function seek(t) {
  App.follow = false;
  App.cursor = Math.max(0, Math.min(t, lastTime()));
  schedule();
}
App.seek = seek;
App.goLive = () => { App.follow = true; App.playing = false; schedule(); };

function schedule() {
  if (App.dirty) return;
  App.dirty = true;
  requestAnimationFrame(render);
}

// ------------------------------------------------------------------ render

function render() {
  App.dirty = false;
  const t0 = performance.now();
  catchUp();
  // One broken view must not freeze the others.
  for (const draw of [drawHeader, drawGraphState, drawTimeline, drawPlots, drawMap, drawBlackboard, drawLog, drawReplay]) {
    const a = performance.now();
    try { draw(); } catch (err) { App.lastError = `${draw.name}: ${err && err.stack ? err.stack : err}`; console.error(err); }
    App.stats.parts[draw.name] = (App.stats.parts[draw.name] || 0) + performance.now() - a;
  }
  const now = Date.now();
  for (const e of App.arrived) {
    const at = Date.parse(e.time);
    if (!Number.isNaN(at)) keep(App.stats.latencies, now - at);
  }
  App.arrived = [];
  App.stats.renders += 1;
  keep(App.stats.frames, now);
  keep(App.stats.renderMs, performance.now() - t0);
  // The seq the highlighted states belong to (-1: the graph is not drawn yet).
  $('graph').dataset.seq = App.layout ? String(App.model.seq) : '-1';
}

function drawHeader() {
  const m = App.model;
  $('title').textContent = App.run ? `${App.run}${m && m.mission ? ' · ' + m.mission : ''}` : 'no run selected';
  const b = $('badge');
  const alive = App.runInfo && App.runInfo.alive;
  if (!m || !App.run) { b.textContent = ''; b.className = 'badge'; }
  else if (m.finished) { b.textContent = m.finished.outcome; b.className = 'badge ' + (m.finished.success ? 'ok' : 'bad'); }
  else if (m.paused) { b.textContent = 'paused'; b.className = 'badge paused'; }
  else if (alive) { b.textContent = 'running'; b.className = 'badge live'; }
  else { b.textContent = App.runInfo && App.runInfo.source === 'journal' ? 'journal' : 'not finished'; b.className = 'badge'; }
  const controllable = App.info.control && App.runInfo && App.runInfo.source === 'live';
  $('controls').hidden = !controllable;
  if (controllable) {
    const on = alive && m && !m.finished;
    $('btn-pause').disabled = !on || m.paused;
    $('btn-resume').disabled = !on || !m.paused;
    $('btn-abort').disabled = !on;
    $('btn-estop').disabled = !on;
  }
}

// --- the machine graph: laid out once per run, restyled on every render

const G = { CH: 7, LEAF_H: 50, HEAD: 22, PAD: 12, GX: 56, GY: 14, BX: 16, EXIT_H: 20 };

function leafBox(s) {
  const w = Math.max(96, Math.max(s.name.length, (s.skill || '').length) * G.CH + 20, 13 * G.CH);
  return { kind: 'leaf', s, w, h: G.LEAF_H };
}

function stateBox(s) {
  if (s.machine) return machineBox(s.machine, s);
  if (s.concurrent || (s.children && s.children.length)) {
    // Branches (a tree node's children: in their order) side by side.
    const kids = (s.concurrent || s.children).map(stateBox);
    const title = s.name.length + (s.label ? s.label.length + 4 : 0);
    const w = Math.max(kids.reduce((a, k) => a + k.w, 0) + G.BX * (kids.length - 1) + 2 * G.PAD, title * G.CH + 80);
    const h = G.HEAD + G.PAD + Math.max(0, ...kids.map((k) => k.h)) + G.PAD;
    return { kind: 'concurrent', s, w, h, kids };
  }
  return leafBox(s);
}

/// A machine left to right: its states in columns by their distance from
/// the initial state, its outcomes in a last column.
function machineBox(m, s) {
  const index = new Map(m.states.map((x, i) => [x.name, i]));
  const layer = new Array(m.states.length).fill(-1);
  const start = index.get(m.initial) ?? 0;
  layer[start] = 0;
  const queue = [start];
  while (queue.length) {
    const i = queue.shift();
    for (const to of targetsOf(m.states[i]).map((t) => t[0])) {
      const j = index.get(to);
      if (j !== undefined && layer[j] < 0) { layer[j] = layer[i] + 1; queue.push(j); }
    }
  }
  const maxL = Math.max(0, ...layer);
  layer.forEach((l, i) => { if (l < 0) layer[i] = maxL + 1; });
  const cols = [];
  m.states.forEach((st, i) => { (cols[layer[i]] = cols[layer[i]] || []).push(i); });
  const kids = m.states.map(stateBox);
  const colsD = cols.filter(Boolean).map((c) => ({
    idx: c, w: Math.max(...c.map((i) => kids[i].w)), h: c.reduce((a, i) => a + kids[i].h, 0) + G.GY * (c.length - 1),
  }));
  const exits = (m.outcomes || []).map((o) => ({ o, w: o.length * G.CH + 18 }));
  const exitsW = Math.max(0, ...exits.map((x) => x.w));
  const exitsH = exits.length * (G.EXIT_H + 8);
  const innerW = colsD.reduce((a, c) => a + c.w + G.GX, 0) + exitsW;
  const innerH = Math.max(exitsH, ...colsD.map((c) => c.h));
  const title = ((s ? s.name : m.path) || '').length * G.CH + 60;
  return { kind: 'machine', s, m, w: Math.max(innerW, title) + 2 * G.PAD, h: G.HEAD + G.PAD + innerH + G.PAD + 16, innerH, kids, cols: colsD, exits, exitsW, exitsH, layer };
}

function place(box, x, y, out) {
  box.x = x; box.y = y;
  const path = box.s ? box.s.path : box.m.path;
  if (box.kind === 'leaf') { out.leaves.push(box); return; }
  out.clusters.push(box);
  if (box.kind === 'concurrent') {
    let cx = x + G.PAD;
    for (const k of box.kids) { place(k, cx, y + G.HEAD + G.PAD, out); cx += k.w + G.BX; }
    return;
  }
  const top = y + G.HEAD + G.PAD;
  let cx = x + G.PAD;
  for (const c of box.cols) {
    let cy = top + (box.innerH - c.h) / 2;
    for (const i of c.idx) { const k = box.kids[i]; place(k, cx + (c.w - k.w) / 2, cy, out); cy += k.h + G.GY; }
    cx += c.w + G.GX;
  }
  box.exitPos = new Map();
  let ey = top + (box.innerH - box.exitsH) / 2;
  for (const e of box.exits) {
    box.exitPos.set(e.o, { x: cx, y: ey, w: e.w, h: G.EXIT_H });
    ey += G.EXIT_H + 8;
  }
  out.machines.push({ box, path });
}

/// Where a state can go, each with its label: its conditional transitions
/// (`outcome [condition]`, or `if condition` for a choice) before the plain
/// ones (`outcome [else]` when the outcome has conditions).
function targetsOf(st) {
  const out = [];
  const guarded = new Set();
  for (const c of st.conditions || []) {
    out.push([c.to, st.choice ? `if ${c.if}` : `${c.outcome} [${c.if}]`]);
    guarded.add(c.outcome);
  }
  for (const [o, to] of Object.entries(st.transitions || {})) {
    out.push([to, guarded.has(o) ? (st.choice ? 'else' : `${o} [else]`) : o]);
  }
  return out;
}

function edgesOf(mbox, out) {
  const m = mbox.m;
  const index = new Map(m.states.map((x, i) => [x.name, i]));
  const below = mbox.y + mbox.h - 10;
  let k = 0;
  m.states.forEach((st, i) => {
    const src = mbox.kids[i];
    const groups = new Map();
    for (const [to, o] of targetsOf(st)) groups.set(to, [...(groups.get(to) || []), o]);
    for (const [to, outs] of groups) {
      let tgt;
      let back = false;
      if (to.startsWith('exit:')) {
        tgt = mbox.exitPos.get(to.slice(5));
        if (!tgt) continue;
      } else {
        const j = index.get(to);
        if (j === undefined) continue;
        tgt = mbox.kids[j];
        back = mbox.layer[j] <= mbox.layer[i];
      }
      const label = outs.join(', ');
      let d, lx, ly;
      if (!back) {
        const sx = src.x + src.w, sy = src.y + src.h / 2, tx = tgt.x, ty = tgt.y + tgt.h / 2;
        const mx = (sx + tx) / 2;
        d = `M${sx},${sy} C${mx},${sy} ${mx},${ty} ${tx},${ty}`;
        lx = mx; ly = (sy + ty) / 2 - 3;
      } else {
        // Back to an earlier column: under the states.
        const sx = src.x + src.w / 2, sy = src.y + src.h, tx = tgt.x + tgt.w / 2, ty = tgt.y + tgt.h;
        const by = Math.min(below, Math.max(sy, ty) + 14 + 5 * (k++ % 4));
        d = `M${sx},${sy} C${sx},${by} ${tx},${by} ${tx},${ty}`;
        lx = (sx + tx) / 2; ly = by - 3;
      }
      out.edges.push({ d, label, lx, ly, back });
    }
  });
}

function buildGraph() {
  const g = $('graph');
  g.textContent = '';
  // Nothing is drawn for any event until the next render.
  g.dataset.seq = '-1';
  App.nodes = new Map();
  let root = App.meta && App.meta.machine;
  if (!root) {
    // An old journal without its description: the states it entered, flat.
    const seen = [...new Set(App.events.filter((e) => e.event === 'state_entered').map((e) => e.state))];
    root = { path: '', initial: seen[0], outcomes: [], states: seen.map((p) => ({ name: p, path: p, transitions: {} })) };
    App.flatGraph = seen.length;
  } else App.flatGraph = -1;
  const box = machineBox(root, { name: (App.model && App.model.mission) || root.path, path: root.path });
  const out = { leaves: [], clusters: [], machines: [], edges: [] };
  place(box, 0, 0, out);
  for (const mb of out.machines) edgesOf(mb.box, out);
  const world = svg('g', { class: 'world' }, g);
  for (const c of out.clusters) {
    const path = c.s.path;
    const grp = svg('g', { class: 'cluster' + (c.kind === 'concurrent' ? ' concurrent' : ''), 'data-path': path }, world);
    svg('rect', { x: c.x, y: c.y, width: c.w, height: c.h, rx: 8 }, grp);
    const t = svg('text', { x: c.x + 10, y: c.y + 15, class: 'name' }, grp);
    const kind = c.s.label ? `  ▸ ${c.s.label}` : `  ‖ ${c.s.mode || ''}`;
    t.textContent = c.s.name + (c.kind === 'concurrent' ? kind : '');
    const stat = svg('text', { x: c.x + c.w - 10, y: c.y + 15, class: 'stat', 'text-anchor': 'end' }, grp);
    App.nodes.set(path, { g: grp, kind: c.kind, stat, sig: '' });
    if (c.kind === 'machine') {
      for (const [o, p] of c.exitPos) {
        const eg = svg('g', { class: 'exit', 'data-exit': path + '|' + o }, world);
        svg('rect', { x: p.x, y: p.y, width: p.w, height: p.h, rx: 10 }, eg);
        const et = svg('text', { x: p.x + p.w / 2, y: p.y + 14, 'text-anchor': 'middle' }, eg);
        et.textContent = o;
        App.nodes.set('exit:' + path + '|' + o, { g: eg, kind: 'exit', outcome: o, sig: '' });
      }
    }
  }
  for (const e of out.edges) {
    svg('path', { d: e.d, class: 'edge', 'marker-end': 'url(#arrow)' }, world);
    const t = svg('text', { x: e.lx, y: e.ly, class: 'edge-label', 'text-anchor': 'middle' }, world);
    t.textContent = e.label;
  }
  for (const l of out.leaves) {
    const grp = svg('g', { class: 'leaf state', 'data-path': l.s.path }, world);
    const title = svg('title', {}, grp);
    title.textContent = l.s.path + (l.s.timeout ? `  (timeout ${l.s.timeout} s)` : '') + (l.s.retry ? `  (retry ${l.s.retry} on ${(l.s.retry_on || []).join('|')})` : '')
      + (l.s.while ? `  (while ${l.s.while})` : '') + (l.s.loop ? `  (loop ${l.s.loop.for_each ? 'for ' + (l.s.loop.as || '_') + ' in ' + l.s.loop.for_each : ''}${l.s.loop.times ? ' ' + l.s.loop.times + ' times' : ''}${l.s.loop.until ? ' until ' + l.s.loop.until : ''})` : '');
    svg('rect', { x: l.x, y: l.y, width: l.w, height: l.h, rx: 6 }, grp);
    const n = svg('text', { x: l.x + 8, y: l.y + 15 }, grp);
    n.textContent = l.s.name;
    const sk = svg('text', { x: l.x + 8, y: l.y + 28, class: 'skill' }, grp);
    // What the state runs: its skill, or the kind of step it is.
    sk.textContent = l.s.skill || (l.s.set ? 'set ' + Object.keys(l.s.set).join(', ') : '') || (l.s.choice ? 'choice' : '');
    if (l.s.loop) sk.textContent += ' (loop)';
    else if (l.s.while) sk.textContent += ' (while)';
    const stat = svg('text', { x: l.x + 8, y: l.y + 42, class: 'stat' }, grp);
    App.nodes.set(l.s.path, { g: grp, kind: 'leaf', stat, sig: '' });
  }
  for (const c of out.clusters) App.nodes.get(c.s.path).g.classList.add('state');
  const defs = svg('defs', {}, g);
  const mk = svg('marker', { id: 'arrow', viewBox: '0 0 10 10', refX: 9, refY: 5, markerWidth: 7, markerHeight: 7, orient: 'auto-start-reverse' }, defs);
  svg('path', { d: 'M0,0 L10,5 L0,10 z', fill: '#9ca3af' }, mk);
  App.layout = { w: box.w, h: box.h };
  fitGraph();
}

function fitGraph() {
  if (!App.layout) return;
  const m = 10;
  App.view = { x: -m, y: -m, w: App.layout.w + 2 * m, h: App.layout.h + 2 * m };
  setView();
}
function setView() {
  const v = App.view;
  $('graph').setAttribute('viewBox', `${v.x} ${v.y} ${v.w} ${v.h}`);
}

function drawGraphState() {
  const m = App.model;
  if (!App.layout) return;
  if (App.flatGraph >= 0 && m.order.length !== App.flatGraph) buildGraph();
  const activeAnc = new Set();
  for (const a of m.active) {
    const parts = a.split('/');
    for (let i = 1; i < parts.length; i++) activeAnc.add(parts.slice(0, i).join('/'));
  }
  for (const [path, n] of App.nodes) {
    if (n.kind === 'exit') {
      const reached = m.exits.has(path.slice(5));
      const sig = String(reached);
      if (sig !== n.sig) {
        n.sig = sig;
        n.g.classList.toggle(BAD.has(n.outcome) || (m.finished && m.finished.success === false && !path.includes('/') && reached) ? 'reached-bad' : 'reached', reached);
      }
      continue;
    }
    const s = m.states.get(path);
    const on = m.active.has(path);
    const sig = `${on}|${activeAnc.has(path)}|${m.paused}|${s ? s.visits + ',' + s.retries + ',' + s.outcome : ''}`;
    if (sig === n.sig) continue;
    n.sig = sig;
    const cl = n.g.classList;
    if (n.kind === 'leaf') {
      cl.toggle('active', on);
      cl.toggle('paused', on && m.paused);
      cl.toggle('ended-ok', !on && !!s && !!s.outcome && !BAD.has(s.outcome) && !s.halted);
      cl.toggle('ended-bad', !on && !!s && !!s.outcome && (BAD.has(s.outcome)));
    } else {
      cl.toggle('on', on || activeAnc.has(path));
      cl.toggle('active', on);
    }
    if (s && s.visits) {
      const last = on ? 'running' : s.outcome ? (s.halted ? `halted (${s.outcome})` : s.outcome) : '';
      n.stat.textContent = `${last}${last ? ' · ' : ''}×${s.visits}${s.retries ? ` ↻${s.retries}` : ''}`;
      n.stat.setAttribute('class', 'stat ' + (on ? '' : s.outcome && BAD.has(s.outcome) ? 'bad' : 'ok'));
    } else n.stat.textContent = '';
  }
}

function graphInteractions() {
  const g = $('graph');
  let drag = null;
  g.addEventListener('wheel', (ev) => {
    if (!App.view) return;
    ev.preventDefault();
    const r = g.getBoundingClientRect();
    const f = ev.deltaY > 0 ? 1.15 : 1 / 1.15;
    const v = App.view;
    const px = v.x + ((ev.clientX - r.left) / r.width) * v.w;
    const py = v.y + ((ev.clientY - r.top) / r.height) * v.h;
    App.view = { x: px - (px - v.x) * f, y: py - (py - v.y) * f, w: v.w * f, h: v.h * f };
    setView();
  }, { passive: false });
  g.addEventListener('mousedown', (ev) => { drag = { x: ev.clientX, y: ev.clientY, v: { ...App.view } }; });
  window.addEventListener('mouseup', () => { drag = null; });
  window.addEventListener('mousemove', (ev) => {
    if (!drag || !App.view) return;
    const r = g.getBoundingClientRect();
    const s = Math.max(drag.v.w / r.width, drag.v.h / r.height);
    App.view = { ...drag.v, x: drag.v.x - (ev.clientX - drag.x) * s, y: drag.v.y - (ev.clientY - drag.y) * s };
    setView();
  });
  g.addEventListener('dblclick', fitGraph);
}

// --- timeline (Gantt)

/// The bars live in an inner SVG in data coordinates (x: seconds, one row
/// per state) whose viewBox follows the clock, so a frame moves no bar: it
/// adds the new ones, stretches the running ones and relabels the axis.
function drawTimeline() {
  const m = App.model;
  const el = $('timeline');
  // Measured by a ResizeObserver: reading clientWidth here would force a
  // layout of the whole page in every frame.
  const W = Math.max(300, App.timelineWidth || 600);
  const RH = 16, LW = 190, top = 16, TICKS = 6;
  let T = App.tl;
  if (!T || T.model !== m || T.W !== W) {
    el.textContent = '';
    const axis = svg('g', {}, el);
    const ticks = [];
    for (let i = 0; i <= TICKS; i++) {
      const x = LW + (i / TICKS) * (W - LW - 8);
      const line = svg('line', { x1: x, x2: x, y1: top - 4, y2: top, class: 'grid' }, axis);
      const lab = svg('text', { x, y: 10, class: 'axis', 'text-anchor': 'middle' }, axis);
      ticks.push({ line, lab });
    }
    const labels = svg('g', {}, el);
    const bars = svg('svg', { x: LW, y: top, width: W - LW - 8, height: 1, viewBox: '0 0 1 1', preserveAspectRatio: 'none' }, el);
    const cursor = svg('line', { class: 'cursor', y1: 0 }, bars);
    T = App.tl = { model: m, W, axis, ticks, labels, bars, cursor, rows: 0, shown: 0, open: [], rowOf: new Map() };
    el.onclick = (ev) => {
      const r = el.getBoundingClientRect();
      const px = ((ev.clientX - r.left) / r.width) * W;
      if (px > LW) seek(((px - LW) / (W - LW - 8)) * Math.max(lastTime(), 1e-3));
    };
  }
  const rows = m.order;
  for (; T.rows < rows.length; T.rows++) {
    const p = rows[T.rows];
    T.rowOf.set(p, T.rows);
    const depth = p.split('/').length - 2;
    const lab = svg('text', { x: 4 + 8 * Math.max(0, depth), y: top + T.rows * RH + 11, class: 'label' }, T.labels);
    lab.textContent = p.split('/').pop();
    svg('title', {}, lab).textContent = p;
  }
  const H = Math.max(60, top + rows.length * RH + 6);
  if (T.H !== H) {
    T.H = H;
    el.setAttribute('viewBox', `0 0 ${W} ${H}`);
    el.style.height = H + 'px';
    for (const t of T.ticks) t.line.setAttribute('y2', H);
  }
  const tmax = Math.max(lastTime(), 1e-3);
  const rowsH = Math.max(1, rows.length * RH);
  T.bars.setAttribute('height', rowsH);
  T.bars.setAttribute('viewBox', `0 0 ${tmax} ${rowsH}`);
  T.ticks.forEach((t, i) => {
    const v = (tmax * i) / TICKS;
    t.lab.textContent = v.toFixed(tmax < 10 ? 1 : 0) + ' s';
  });
  const now = shownTime();
  const cls = (b) => (b.end === null ? 'run' : b.halted ? 'halted' : BAD.has(b.outcome) ? 'bad' : 'ok');
  for (; T.shown < m.bars.length; T.shown++) {
    const b = m.bars[T.shown];
    b.el = svg('rect', { x: b.start, y: T.rowOf.get(b.path) * RH + 2, height: RH - 4, width: 0 }, T.bars);
    b.title = svg('title', {}, b.el);
    T.open.push(b);
  }
  T.open = T.open.filter((b) => {
    const end = b.end === null ? now : b.end;
    b.el.setAttribute('width', Math.max(0, end - b.start));
    b.el.setAttribute('class', 'bar ' + cls(b));
    b.title.textContent = `${b.path}: ${b.start.toFixed(2)}–${end.toFixed(2)} s ${b.outcome || 'running'}`;
    return b.end === null;
  });
  T.cursor.setAttribute('x1', now); T.cursor.setAttribute('x2', now); T.cursor.setAttribute('y2', rowsH);
}

// --- feedback plots, from each skill's declared schema

/// Appends the samples a chart's lines do not have yet. A line keeps every
/// `step`-th sample (doubling `step`, and thinning the line, whenever it
/// passes 700 points: the chart is a few hundred pixels wide, and painting
/// the whole run in every frame would slow the page as the run grows), plus
/// the newest sample as a provisional tip.
function growLines(sv, s, d) {
  const point = (i, l) => { const p = sv.createSVGPoint(); p.x = s.pts[i][0]; p.y = -s.pts[i][1][l]; return p; };
  const n = s.pts.length;
  if (d.tip) for (const line of d.lines) line.points.removeItem(line.points.numberOfItems - 1);
  if (d.lines.length && d.lines[0].points.numberOfItems > 700) {
    d.step *= 2;
    for (let l = 0; l < d.lines.length; l++) {
      d.lines[l].points.clear();
      for (let i = 0; i < d.n; i += d.step) d.lines[l].points.appendItem(point(i, l));
    }
  }
  const first = Math.ceil(d.n / d.step) * d.step;
  for (let i = first; i < n; i += d.step) for (let l = 0; l < d.lines.length; l++) d.lines[l].points.appendItem(point(i, l));
  d.n = n;
  d.tip = (n - 1) % d.step !== 0;
  if (d.tip) for (let l = 0; l < d.lines.length; l++) d.lines[l].points.appendItem(point(n - 1, l));
}

/// Each chart's lines are drawn in data coordinates (x: seconds, y: minus
/// the value) and only grow: a new sample appends one point, and the
/// chart's viewBox maps the data onto it. A frame costs the new points, not
/// the run's length.
function drawPlots() {
  const m = App.model;
  const box = $('plots');
  if (App.plotsModel !== m) {
    // A new model (another run, or a seek backwards): start the charts again.
    App.plotsModel = m;
    App.charts = new Map();
    box.textContent = '';
  }
  for (const s of m.series.values()) {
    const k = s.skill + '.' + s.field;
    let c = App.charts.get(k);
    if (!c) {
      const div = html('div', { class: 'chart', 'data-chart': k }, null, box);
      const head = html('div', { class: 'head' }, null, div);
      html('span', { title: s.doc || '' }, `${s.skill} · ${s.field}`, head);
      const v = html('span', { class: 'v' }, '', head);
      const sv = svg('svg', { viewBox: '0 0 1 1', preserveAspectRatio: 'none' }, div);
      const cursor = svg('line', { class: 'cursor' }, sv);
      c = { div, v, sv, cursor, series: new Map() };
      App.charts.set(k, c);
    }
    if (!c.series.has(s)) {
      const lines = [];
      const base = [...c.series.values()].reduce((a, x) => a + x.lines.length, 0);
      for (let l = 0; l < s.lines; l++) lines.push(svg('polyline', { stroke: COLORS[(base + l) % COLORS.length] }, c.sv));
      c.series.set(s, { lines, n: 0, step: 1, tip: false });
    }
  }
  const hint = box.querySelector('.hint');
  if (!App.charts.size) {
    if (!hint) html('p', { class: 'hint' }, 'No numeric feedback yet.', box);
    return;
  }
  if (hint) hint.remove();
  const tmax = Math.max(lastTime(), 1e-3);
  const now = shownTime();
  for (const c of App.charts.values()) {
    let lo = Infinity, hi = -Infinity, t0 = Infinity, count = 0;
    let last = '';
    for (const [s, d] of c.series) {
      lo = Math.min(lo, s.lo); hi = Math.max(hi, s.hi); t0 = Math.min(t0, s.pts[0][0]); count += s.pts.length;
      growLines(c.sv, s, d);
      last = s.pts[s.pts.length - 1][1].map(fmt).join(', ');
    }
    if (hi - lo < 1e-9) { hi += 0.5; lo -= 0.5; }
    const pad = (hi - lo) * 0.05;
    const span = Math.max(tmax - t0, 1e-3);
    c.sv.setAttribute('viewBox', `${t0} ${-(hi + pad)} ${span} ${hi - lo + 2 * pad}`);
    c.cursor.setAttribute('x1', now); c.cursor.setAttribute('x2', now);
    c.cursor.setAttribute('y1', -(hi + pad)); c.cursor.setAttribute('y2', -(lo - pad));
    c.v.textContent = `${last}  [${fmt(lo)}…${fmt(hi)}]`;
    c.div.dataset.points = String(count);
  }
}

// --- the robot's path on the world map

function drawMap() {
  const map = App.meta && App.meta.map;
  const el = $('map');
  el.hidden = $('map-title').hidden = !map;
  if (!map) return;
  const m = App.model;
  let M = App.mapView;
  if (!M || M.model !== m || M.map !== map) {
    const [x0, x1, y0, y1] = map.bounds;
    el.setAttribute('viewBox', `${x0} ${-y1} ${x1 - x0} ${y1 - y0}`);
    el.textContent = '';
    const w = svg('g', { transform: 'scale(1,-1)' }, el);
    for (const r of map.walls || []) {
      svg('rect', { x: -r.hx, y: -r.hy, width: 2 * r.hx, height: 2 * r.hy, class: 'wall', transform: `translate(${r.x},${r.y}) rotate(${(r.theta || 0) * 57.29578})` }, w);
    }
    for (const o of map.objects || []) {
      if (!o.pose) continue;
      const [hx, hy] = o.half;
      svg('rect', { x: -hx, y: -hy, width: 2 * hx, height: 2 * hy, class: 'object', transform: `translate(${o.pose[0]},${o.pose[1]}) rotate(${o.pose[2] * 57.29578})` }, w);
    }
    if (map.goal) svg('circle', { cx: map.goal[0], cy: map.goal[1], r: 0.08, class: 'goal' }, w);
    const route = svg('polyline', { class: 'route' }, w);
    const trail = svg('polyline', { class: 'trail' }, w);
    const robot = svg('circle', { r: 0.25, class: 'robot', visibility: 'hidden' }, w);
    const heading = svg('line', { stroke: '#1d4ed8', 'stroke-width': 0.04, visibility: 'hidden' }, w);
    M = App.mapView = { model: m, map, route, trail, robot, heading, n: 0, routeShown: null };
  }
  if (m.route !== M.routeShown) {
    M.routeShown = m.route;
    M.route.setAttribute('points', (m.route || []).map((p) => `${p[0]},${p[1]}`).join(' '));
  }
  for (; M.n < m.trail.length; M.n++) {
    const p = el.createSVGPoint();
    p.x = m.trail[M.n][0]; p.y = m.trail[M.n][1];
    M.trail.points.appendItem(p);
  }
  if (m.trail.length) {
    const p = m.trail[m.trail.length - 1];
    M.robot.setAttribute('cx', p[0]); M.robot.setAttribute('cy', p[1]);
    M.heading.setAttribute('x1', p[0]); M.heading.setAttribute('y1', p[1]);
    M.heading.setAttribute('x2', p[0] + 0.3 * Math.cos(p[2])); M.heading.setAttribute('y2', p[1] + 0.3 * Math.sin(p[2]));
    M.robot.setAttribute('visibility', 'visible'); M.heading.setAttribute('visibility', 'visible');
  }
  el.dataset.points = String(m.trail.length);
}

// --- blackboard and event log

function drawBlackboard() {
  const m = App.model;
  if (App.bbShown === m.bbVersion && App.bbModel === m) return;
  App.bbShown = m.bbVersion;
  App.bbModel = m;
  const tb = $('blackboard').tBodies[0];
  tb.textContent = '';
  for (const [k, v] of [...m.blackboard.entries()].sort()) {
    const tr = html('tr', {}, null, tb);
    html('td', {}, k, tr);
    const text = JSON.stringify(v);
    const td = html('td', { title: text.length > 160 ? text.slice(0, 4000) : '' }, text.length > 160 ? text.slice(0, 160) + '…' : text, tr);
    td.dataset.key = k;
  }
}

function line(e) {
  const parts = [`${(e.elapsed || 0).toFixed(2).padStart(8)} #${e.seq}`, e.event];
  if (e.state) parts.push(e.state);
  if (e.skill && e.event === 'state_entered') parts.push(`(${e.skill}${e.attempt ? ` attempt ${e.attempt}` : ''})`);
  if (e.outcome) parts.push('-> ' + e.outcome);
  if (e.next) parts.push('next ' + e.next);
  if (e.key) parts.push(`${e.key} = ${JSON.stringify(e.value)}`);
  if (e.data && e.event === 'skill_feedback') parts.push(JSON.stringify(e.data));
  if (e.level) parts.push(e.level);
  if (e.message) parts.push(e.message);
  if (e.from) parts.push('from ' + e.from + (e.claimed ? ' (claims: ' + e.claimed + ')' : ''));
  return parts.join(' ');
}

function logMatches(e, kind, text) {
  if (kind === 'state' && !e.event.startsWith('state_')) return null;
  if (kind === 'control' && !['command', 'robot', 'paused', 'resumed', 'mission_finished', 'mission_started', 'mission_resumed'].includes(e.event)) return null;
  if (kind && kind !== 'state' && kind !== 'control' && e.event !== kind) return null;
  const l = line(e);
  return text && !l.toLowerCase().includes(text) ? null : l;
}

function logRow(e, l) {
  const bad = (e.outcome && BAD.has(e.outcome)) || (e.event === 'robot' && e.level === 'error');
  const cls = e.event + (bad ? ' bad' : '') + (e.event === 'command' ? ' command' : '');
  return html('div', { class: cls }, l);
}

/// The newest 300 matching events, newest first; new events are added at
/// the top (no scrolling to manage, no full rebuild while following).
function drawLog() {
  const kind = $('log-kind').value;
  const text = $('log-filter').value.trim().toLowerCase();
  const box = $('log');
  const key = `${kind}|${text}|${App.run}`;
  const st = App.logState;
  if (st && st.key === key && st.model === App.model && App.applied >= st.upto) {
    if (App.applied === st.upto) return;
    const frag = document.createDocumentFragment();
    for (let i = App.applied - 1; i >= st.upto; i--) {
      const l = logMatches(App.events[i], kind, text);
      if (l !== null) frag.appendChild(logRow(App.events[i], l));
      if (frag.childNodes.length >= 300) break;
    }
    box.insertBefore(frag, box.firstChild);
    while (box.childNodes.length > 300) box.removeChild(box.lastChild);
    st.upto = App.applied;
    return;
  }
  App.logState = { key, model: App.model, upto: App.applied };
  box.textContent = '';
  const frag = document.createDocumentFragment();
  for (let i = App.applied - 1; i >= 0 && frag.childNodes.length < 300; i--) {
    const l = logMatches(App.events[i], kind, text);
    if (l !== null) frag.appendChild(logRow(App.events[i], l));
  }
  box.appendChild(frag);
}

// --- replay bar

function drawReplay() {
  const tmax = lastTime();
  const t = shownTime();
  const s = $('slider');
  if (document.activeElement !== s || App.follow) s.value = String(tmax > 0 ? Math.round((t / tmax) * 1000) : 1000);
  $('clock').textContent = `${t.toFixed(2)} s / ${tmax.toFixed(2)} s`;
  $('live').classList.toggle('on', App.follow);
  $('play').innerHTML = App.playing ? '&#10074;&#10074;' : '&#9654;';
}

function replayControls() {
  $('slider').addEventListener('input', () => { App.playing = false; seek((Number($('slider').value) / 1000) * lastTime()); });
  $('live').onclick = App.goLive;
  $('play').onclick = () => {
    if (App.playing) { App.playing = false; schedule(); return; }
    if (App.follow || App.cursor >= lastTime()) { App.follow = false; App.cursor = 0; }
    App.playing = true;
    let last = performance.now();
    const tick = (now) => {
      if (!App.playing) return;
      App.cursor += ((now - last) / 1000) * Number($('speed').value);
      last = now;
      if (App.cursor >= lastTime()) { App.cursor = lastTime(); App.playing = false; }
      schedule();
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  };
  $('log-kind').onchange = schedule;
  $('log-filter').oninput = schedule;
}

// --- controls

let pending = null;
function toast(text) {
  const t = $('toast');
  t.textContent = text;
  t.hidden = false;
  clearTimeout(toast.timer);
  toast.timer = setTimeout(() => { t.hidden = true; }, 4000);
}

async function send(command) {
  try {
    const r = await fetch(api(`/api/runs/${encodeURIComponent(App.run)}/control`), {
      method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify({ command }),
    });
    const body = await r.json().catch(() => ({}));
    toast(r.ok ? `${command}: sent` : `${command} refused: ${body.error || r.statusText}`);
  } catch (err) {
    toast(`${command} failed: ${err.message}`);
  }
}

function controlButtons() {
  for (const b of document.querySelectorAll('#controls button')) {
    b.onclick = () => {
      const c = b.dataset.command;
      if (b.dataset.confirm) {
        pending = c;
        $('confirm-text').textContent = b.dataset.confirm;
        $('confirm-yes').textContent = `Yes, ${c}`;
        $('confirm').hidden = false;
      } else send(c);
    };
  }
  $('confirm-yes').onclick = () => { $('confirm').hidden = true; if (pending) send(pending); pending = null; };
  $('confirm-no').onclick = () => { $('confirm').hidden = true; pending = null; };
}

async function main() {
  try { App.info = await getJSON('/api/info'); } catch (err) { $('conn').textContent = err.message; }
  graphInteractions();
  replayControls();
  controlButtons();
  App.model = newModel();
  // Quickly while the run asked for has not appeared, then once a second.
  const poll = async () => {
    await refreshRuns();
    const waiting = !App.run || !App.runInfo;
    setTimeout(poll, waiting ? 150 : 1000);
  };
  await poll();
  const tl = $('timeline');
  new ResizeObserver((entries) => { App.timelineWidth = entries[0].contentRect.width; schedule(); }).observe(tl);
}
main();
