// The asmc workbench: streams the camera to `asmc serve` over a WebSocket
// and explains what the server answers (docs/protocol.md). Plain JS, no
// framework, no build step; every text from the server goes into the page
// through textContent only.
'use strict';

(function () {
  const $ = (id) => document.getElementById(id);

  const MAX_IN_FLIGHT = 2;        // frames sent and not answered yet
  const LOG_CAP = 60;             // event log entries kept
  const CONFIRMATION_MS = 8000;   // how long "Fixed — …" stays
  const STALL_MS = 15000;         // no answer for this long: reconnect
  const SESSION_RE = /^[A-Za-z0-9._-]{1,64}$/;
  const params = new URLSearchParams(location.search);
  const TARGET_FPS = clamp(Number(params.get('fps')) || 15, 1, 60);

  const store = {
    get(k) { try { return window.sessionStorage.getItem(k); } catch (e) { return null; } },
    set(k, v) { try { window.sessionStorage.setItem(k, v); } catch (e) { /* private mode */ } },
    del(k) { try { window.sessionStorage.removeItem(k); } catch (e) { /* private mode */ } },
  };

  const st = {
    session: null,
    token: null,
    health: null,
    graph: null,
    classes: [],          // by class index
    byId: new Map(),      // state id -> class
    depth: new Map(),     // class index -> steps done (fallback when tables lack `done`)
    total: 0,             // steps of the assembly
    confirmed: null,      // state id
    lost: false,
    ws: null,
    wsOpenedAt: 0,
    backoff: 0,
    reconnectTimer: null,
    retryTimer: null,
    inFlight: 0,
    encoding: false,
    lastSend: 0,
    lastAnswer: 0,
    answers: [],          // times of frame replies, for the rate
    dropped: 0,
    resetPending: false,
    resetTimer: null,
    confirmTimer: null,
    stream: null,
    deviceId: null,
    audio: null,
    lastLog: null,
  };

  function clamp(x, lo, hi) { return Math.min(hi, Math.max(lo, x)); }

  // ---------------------------------------------------------------- start

  document.addEventListener('DOMContentLoaded', boot);

  function boot() {
    st.session = pickSession();
    $('session-id').textContent = st.session;
    st.token = store.get('asmc.token');
    $('sound').checked = store.get('asmc.sound') === '1';

    $('reset').addEventListener('click', startOver);
    $('sound').addEventListener('change', onSoundToggle);
    $('token-form').addEventListener('submit', onTokenSubmit);
    $('camera-select').addEventListener('change', () => {
      const id = $('camera-select').value;
      if (id) startCamera(id);
    });
    $('camera-retry').addEventListener('click', () => startCamera(st.deviceId));
    document.addEventListener('visibilitychange', () => {
      if (!document.hidden && !st.ws && st.graph && !st.reconnectTimer) openSocket();
    });
    if (navigator.mediaDevices && navigator.mediaDevices.addEventListener) {
      navigator.mediaDevices.addEventListener('devicechange', () => { listCameras(); });
    }

    // Browsers start sound only after a tap: unlock it with the first one.
    document.addEventListener('pointerdown', () => { if ($('sound').checked) ensureAudio(); }, { once: true });

    setInterval(pump, 20);
    setInterval(showRate, 500);
    startCamera(null);
    connectServer();
  }

  function pickSession() {
    const asked = params.get('session');
    if (asked !== null) {
      if (SESSION_RE.test(asked)) return asked;
      log('info', 'The page’s ?session= is not a valid id (1-64 letters, digits, - _ .): using a tab id instead.');
    }
    let s = store.get('asmc.session');
    if (!s || !SESSION_RE.test(s)) {
      const b = new Uint8Array(6);
      crypto.getRandomValues(b);
      s = 'web-' + Array.from(b, (x) => x.toString(16).padStart(2, '0')).join('');
      store.set('asmc.session', s);
    }
    return s;
  }

  // ------------------------------------------------------------ server

  function api(path, init) {
    const opts = Object.assign({ cache: 'no-store' }, init || {});
    const headers = new Headers(opts.headers || {});
    if (st.token) headers.set('Authorization', 'Bearer ' + st.token);
    opts.headers = headers;
    return fetch(path, opts);
  }

  function retryLater(fn, why) {
    const delay = nextBackoff();
    setConnection('offline', why + ' — retrying in ' + Math.ceil(delay / 1000) + ' s');
    clearTimeout(st.retryTimer);
    st.retryTimer = setTimeout(fn, delay);
  }

  function nextBackoff() {
    const base = Math.min(10000, 500 * Math.pow(2, st.backoff));
    st.backoff = Math.min(st.backoff + 1, 6);
    return Math.round(base * (0.75 + Math.random() * 0.5));
  }

  async function connectServer() {
    setConnection('connecting', 'Connecting…');
    let health;
    try {
      const res = await fetch('/health', { cache: 'no-store' });
      if (!res.ok) throw new Error('HTTP ' + res.status);
      health = await res.json();
    } catch (e) {
      retryLater(connectServer, 'Server unreachable');
      return;
    }
    st.health = health;
    $('assembly').textContent = health.assembly ? '· ' + health.assembly : '';
    $('server-info').textContent = 'asmc ' + (health.asmc || '') + (health.protocol ? ' · protocol ' + health.protocol : '');
    if (health.auth && !st.token) {
      askToken(null);
      return;
    }
    loadGraph();
  }

  async function loadGraph() {
    let res;
    try {
      res = await api('/graph');
    } catch (e) {
      retryLater(loadGraph, 'Server unreachable');
      return;
    }
    if (res.status === 401) {
      const had = !!st.token;
      forgetToken();
      askToken(had ? 'Wrong token — check it and try again.' : null);
      return;
    }
    if (!res.ok) {
      retryLater(loadGraph, 'The server could not send the assembly (HTTP ' + res.status + ')');
      return;
    }
    let graph;
    try { graph = await res.json(); } catch (e) {
      retryLater(loadGraph, 'The server sent unreadable tables');
      return;
    }
    setGraph(graph);
    openSocket();
  }

  // ------------------------------------------------------------- token

  function askToken(error) {
    setConnection('offline', 'Needs the access token');
    const form = $('token-form');
    form.hidden = false;
    const err = $('token-error');
    err.hidden = !error;
    err.textContent = error || '';
    $('token-submit').disabled = false;
    $('token-input').value = '';
    $('token-input').focus();
  }

  function forgetToken() {
    st.token = null;
    store.del('asmc.token');
  }

  async function onTokenSubmit(ev) {
    ev.preventDefault();
    const token = $('token-input').value.trim();
    const err = $('token-error');
    if (!token) {
      err.hidden = false;
      err.textContent = 'Enter the token.';
      return;
    }
    $('token-submit').disabled = true;
    st.token = token;
    let res;
    try {
      res = await api('/graph');
    } catch (e) {
      st.token = null;
      $('token-submit').disabled = false;
      err.hidden = false;
      err.textContent = 'The server cannot be reached. Try again.';
      return;
    }
    if (res.status === 401) {
      st.token = null;
      $('token-submit').disabled = false;
      err.hidden = false;
      err.textContent = 'Wrong token — check it and try again.';
      $('token-input').select();
      return;
    }
    if (!res.ok) {
      st.token = null;
      $('token-submit').disabled = false;
      err.hidden = false;
      err.textContent = 'The server answered HTTP ' + res.status + '. Try again.';
      return;
    }
    store.set('asmc.token', token);
    $('token-form').hidden = true;
    $('token-input').value = '';
    setGraph(await res.json());
    openSocket();
  }

  function b64url(text) {
    const bytes = new TextEncoder().encode(text);
    let bin = '';
    for (let i = 0; i < bytes.length; i++) bin += String.fromCharCode(bytes[i]);
    return btoa(bin).replace(/\+/g, '-').replace(/\//g, '_').replace(/=+$/, '');
  }

  // ------------------------------------------------------------- tables

  function setGraph(g) {
    st.graph = g;
    st.classes = [];
    st.byId = new Map();
    for (const c of Array.isArray(g.classes) ? g.classes : []) {
      st.classes[c.index] = c;
      st.byId.set(c.state, c);
    }
    // Steps done per correct state when the tables do not carry `done`:
    // the shortest walk from the start (every order of a branch is as long).
    st.depth = new Map();
    const start = typeof g.start === 'number' ? g.start : 0;
    const queue = [start];
    st.depth.set(start, 0);
    while (queue.length) {
      const i = queue.shift();
      const c = st.classes[i];
      for (const n of (c && Array.isArray(c.next)) ? c.next : []) {
        if (!st.depth.has(n)) { st.depth.set(n, st.depth.get(i) + 1); queue.push(n); }
      }
    }
    let deepest = 0;
    st.depth.forEach((d) => { deepest = Math.max(deepest, d); });
    st.total = typeof g.steps_total === 'number' ? g.steps_total : deepest;
    const s = st.classes[start];
    st.confirmed = s ? s.state : null;
    $('assembly').textContent = g.assembly ? '· ' + g.assembly : $('assembly').textContent;
    render();
  }

  function cls(id) { return st.byId.get(id) || null; }
  function clsAt(i) { return typeof i === 'number' ? st.classes[i] || null : null; }

  function nameOf(c) {
    if (!c) return '?';
    // `red_on_base` -> `red on base`, `wrong_location(red)` -> `wrong location (red)`
    return String(c.name || c.state || '?').replace(/_/g, ' ').replace(/(\S)\(/g, '$1 (');
  }

  function doneOf(c) {
    if (!c) return 0;
    if (typeof c.done === 'number') return c.done;
    if (c.kind === 'error') return st.depth.get(c.return_to) || 0;
    return st.depth.get(c.index) || 0;
  }

  function nextSteps(c) {
    if (!c || c.kind === 'error') return [];
    if (Array.isArray(c.steps)) {
      return c.steps.map((s) => ({ title: s.title || s.step || nameOf(clsAt(s.to)), to: s.to }));
    }
    return (Array.isArray(c.next) ? c.next : []).map((i) => ({ title: 'Reach “' + nameOf(clsAt(i)) + '”', to: i }));
  }

  function stepTitle(from, to) {
    if (from && Array.isArray(from.steps) && to) {
      const s = from.steps.find((x) => x.to === to.index);
      if (s) return s.title || s.step;
    }
    return null;
  }

  // The titles of the steps on a shortest walk from `from` to `to`, but the
  // last (the one the camera saw done): what a skip went past unseen.
  function skippedSteps(from, to) {
    if (!from || !to || !Array.isArray(from.steps)) return [];
    const prev = new Map([[from.index, null]]);
    const queue = [from.index];
    while (queue.length && !prev.has(to.index)) {
      const i = queue.shift();
      const c = st.classes[i];
      for (const s of (c && Array.isArray(c.steps)) ? c.steps : []) {
        if (!prev.has(s.to)) { prev.set(s.to, { at: i, title: s.title || s.step }); queue.push(s.to); }
      }
    }
    if (!prev.has(to.index)) return [];
    const titles = [];
    for (let p = prev.get(to.index); p; p = prev.get(p.at)) titles.unshift(p.title);
    return titles.slice(0, -1);
  }

  // ------------------------------------------------------------- render

  function render() {
    const c = cls(st.confirmed);
    $('state-name').textContent = c ? nameOf(c) + ' (' + c.state + ')' : '—';
    const done = doneOf(c);
    $('progress').textContent = st.total ? done + ' / ' + st.total + ' steps done' : 'Steps: –';
    const bar = $('progress-bar');
    bar.max = Math.max(1, st.total);
    bar.value = Math.min(done, bar.max);

    const box = $('next-step');
    box.textContent = '';
    if (!c) {
      box.append(el('p', 'next-lead', 'Loading the assembly…'));
    } else if (c.kind === 'error') {
      box.append(el('p', 'next-lead', 'First fix the mistake above.'));
      const then = clsAt(c.then);
      if (then) box.append(el('p', 'next-title', 'Then it should look like “' + nameOf(then) + '”.'));
    } else {
      const steps = nextSteps(c);
      if (steps.length === 0) {
        box.append(el('p', 'next-lead', 'All done'));
        box.append(el('p', 'next-title', 'The assembly is complete.'));
      } else if (steps.length === 1) {
        box.append(el('p', 'next-lead', 'Next:'));
        box.append(stepItem(steps[0], 'p'));
      } else {
        box.append(el('p', 'next-lead', 'Next — any of (in either order):'));
        const ul = el('ul', 'next-list');
        for (const s of steps) ul.append(stepItem(s, 'li'));
        box.append(ul);
      }
    }
    if (c && c.kind !== 'error') hideAlert();
  }

  function stepItem(step, tag) {
    const item = el(tag, 'next-title');
    const target = clsAt(step.to);
    if (target && target.picture) {
      const img = el('img', 'thumb');
      img.alt = '';
      img.hidden = true;
      setPicture(img, null, target.picture);
      item.append(img);
    }
    item.append(el('span', '', step.title));
    return item;
  }

  function el(tag, className, text) {
    const e = document.createElement(tag);
    if (className) e.className = className;
    if (text !== undefined) e.textContent = text;
    return e;
  }

  // ------------------------------------------------------------- pictures

  const pictures = new Map();

  function pictureUrl(path) {
    if (!path || (st.health && st.health.pictures === false)) return Promise.resolve(null);
    if (pictures.has(path)) return pictures.get(path);
    const url = '/' + String(path).replace(/^\/+/, '').split('/').map(encodeURIComponent).join('/');
    const p = api(url).then((res) => {
      if (!res.ok) { pictures.delete(path); return null; }
      return res.blob().then((b) => URL.createObjectURL(b));
    }).catch(() => { pictures.delete(path); return null; });
    pictures.set(path, p);
    return p;
  }

  // Shows `path` in `img` (and its figure) once loaded; hides both without one.
  function setPicture(img, figure, path, alt) {
    img.dataset.want = path || '';
    if (alt !== undefined) img.alt = alt;
    if (!path) {
      img.hidden = true;
      if (figure) figure.hidden = true;
      return;
    }
    pictureUrl(path).then((url) => {
      if (img.dataset.want !== path) return;
      img.hidden = !url;
      if (figure) figure.hidden = !url;
      if (url) img.src = url;
    });
  }

  // ------------------------------------------------------------- events

  function onReply(m) {
    const prev = st.confirmed;
    if (m.detected) {
      const d = cls(m.detected.state) || clsAt(m.detected.class);
      $('detected').textContent = m.detected.far
        ? 'Camera sees: something unlike “' + nameOf(d) + '” or any state it knows'
        : 'Camera sees: ' + nameOf(d) + ' (' + Math.round((m.detected.conf || 0) * 100) + '%)';
      if (st.lost && m.event !== 'unknown') {
        st.lost = false;
        if ($('note').dataset.kind === 'unknown') setNote(null);
      }
    } else {
      $('detected').textContent = 'Camera sees: nothing it knows';
    }
    if (typeof m.confirmed === 'string') st.confirmed = m.confirmed;
    if (m.event) {
      onEvent(m);
      render();
    } else if (st.confirmed !== prev) {
      // A new connection to a session that moved on (or a restarted server).
      const c = cls(st.confirmed);
      if (c && c.kind === 'error') showAlert(c, null, null);
      render();
    }
  }

  function onEvent(m) {
    const from = cls(m.from);
    const to = cls(m.to);
    // "Fixed" stays while the work goes on, not past a skip, a step back or a lost view.
    if (m.event !== 'progress') $('confirmation').hidden = true;
    switch (m.event) {
      case 'progress': {
        const t = stepTitle(from, to);
        setNote(null);
        log('progress', 'Step done: ' + (t || nameOf(to)));
        break;
      }
      case 'skip': {
        const between = skippedSteps(from, to);
        setNote('skip', 'You skipped ahead: from “' + nameOf(from) + '” to “' + nameOf(to) + '”. ' +
          (between.length
            ? 'Check that ' + between.map((t) => '“' + t + '”').join(', ') + (between.length > 1 ? ' were' : ' was') + ' done right.'
            : 'Check that the steps in between were done right.'));
        log('skip', 'Skipped ahead to ' + nameOf(to));
        break;
      }
      case 'back':
        setNote('back', 'Went back to “' + nameOf(to) + '” (from “' + nameOf(from) + '”).');
        log('back', 'Went back to ' + nameOf(to));
        break;
      case 'error': {
        const e = cls(m.state) || to;
        setNote(null);
        showAlert(e, m.message, m.repair);
        beep();
        log('error', 'Mistake: ' + (m.message || nameOf(e)));
        break;
      }
      case 'partly_repaired': {
        // A chained error undone back to the error it was made on: the
        // alert now shows the mistake that is left.
        const e = cls(m.state) || to;
        setNote(null);
        showAlert(e, m.message, m.repair);
        log('repaired', 'Partly fixed: one mistake left, ' + (m.message || nameOf(e)));
        break;
      }
      case 'repaired': {
        hideAlert();
        setNote(null);
        showConfirmation('Fixed — the assembly is right again (“' + nameOf(to) + '”). Carry on.');
        log('repaired', 'Fixed: ' + nameOf(from) + ' → ' + nameOf(to));
        break;
      }
      case 'unmodelled': {
        const near = (m.looks_like || []).map((n) => '“' + nameOf(cls(n.state)) + '”');
        setNote('unmodelled', 'This looks like no state I know' +
          (near.length ? ' (nearest: ' + near.join(', ') + ')' : '') +
          '. Compare the assembly with the instructions and undo the last change if it differs.');
        beep();
        log('unmodelled', 'Not a known state (still at ' + nameOf(from) + ')');
        break;
      }
      case 'unknown':
        st.lost = true;
        setNote('unknown', 'The assembly is out of view — point the camera at it.');
        log('unknown', 'Out of view (still at ' + nameOf(from) + ')');
        break;
      default:
        log('info', 'Event ' + m.event + (to ? ': ' + nameOf(to) : ''));
    }
  }

  function showAlert(errClass, message, repair) {
    const cause = (errClass && errClass.cause) || {};
    $('alert-message').textContent = message || cause.message || ('The assembly is in the error state “' + nameOf(errClass) + '”.');
    const list = $('repair-list');
    list.textContent = '';
    const steps = Array.isArray(repair) ? repair : (errClass && Array.isArray(errClass.repair) ? errClass.repair : []);
    for (const r of steps) list.append(el('li', '', r));
    if (steps.length === 0) list.append(el('li', '', 'Undo the last step.'));
    const then = errClass ? clsAt(errClass.then) : null;
    $('then-name').textContent = then ? nameOf(then) : '';
    setPicture($('picture-now'), $('figure-now'), errClass && errClass.picture,
      'Now: ' + nameOf(errClass) + ' (the wrong part in red, a green ghost where it belongs)');
    setPicture($('picture-then'), $('figure-then'), then && then.picture,
      then ? 'Should be: ' + nameOf(then) : '');
    $('confirmation').hidden = true;
    $('alert').hidden = false;
  }

  function hideAlert() {
    $('alert').hidden = true;
  }

  function showConfirmation(text) {
    $('confirmation-text').textContent = text;
    $('confirmation').hidden = false;
    clearTimeout(st.confirmTimer);
    st.confirmTimer = setTimeout(() => { $('confirmation').hidden = true; }, CONFIRMATION_MS);
  }

  function setNote(kind, text) {
    const note = $('note');
    note.dataset.kind = kind || '';
    note.hidden = !kind;
    $('note-text').textContent = text || '';
  }

  // ------------------------------------------------------------- log

  const LOG_WORDS = {
    progress: 'Step', skip: 'Skip', back: 'Back', error: 'Mistake', repaired: 'Fixed',
    unknown: 'View', unmodelled: 'Unknown state', info: 'Info', warn: 'Problem', conn: 'Link',
  };

  function log(kind, text) {
    const list = $('log');
    if (!list) return;
    if (st.lastLog && st.lastLog.text === text && st.lastLog.kind === kind && list.firstChild === st.lastLog.li) {
      st.lastLog.count++;
      st.lastLog.li.querySelector('.log-count').textContent = ' ×' + st.lastLog.count;
      return;
    }
    const li = el('li', 'log-' + kind);
    li.dataset.event = kind;
    const now = new Date();
    const t = el('time', 'log-time', now.toLocaleTimeString([], { hour: '2-digit', minute: '2-digit', second: '2-digit' }));
    t.dateTime = now.toISOString();
    const body = el('span', 'log-text', text);
    body.append(el('span', 'log-count', ''));
    li.append(t, el('span', 'log-kind', LOG_WORDS[kind] || kind), body);
    list.prepend(li);
    while (list.children.length > LOG_CAP) list.lastChild.remove();
    st.lastLog = { text, kind, li, count: 1 };
  }

  // ------------------------------------------------------------- sound

  function onSoundToggle() {
    const on = $('sound').checked;
    store.set('asmc.sound', on ? '1' : '0');
    if (on) { ensureAudio(); beep(); }
  }

  function ensureAudio() {
    const AC = window.AudioContext || window.webkitAudioContext;
    if (!AC) return null;
    if (!st.audio) {
      try { st.audio = new AC(); } catch (e) { return null; }
    }
    if (st.audio.state === 'suspended') st.audio.resume().catch(() => {});
    return st.audio;
  }

  function beep() {
    if (!$('sound').checked) return;
    const ac = ensureAudio();
    if (!ac) return;
    const t0 = ac.currentTime + 0.01;
    [0, 0.18].forEach((dt, i) => {
      const osc = ac.createOscillator();
      const gain = ac.createGain();
      osc.type = 'square';
      osc.frequency.value = i ? 660 : 880;
      gain.gain.setValueAtTime(0.0001, t0 + dt);
      gain.gain.exponentialRampToValueAtTime(0.2, t0 + dt + 0.01);
      gain.gain.exponentialRampToValueAtTime(0.0001, t0 + dt + 0.14);
      osc.connect(gain).connect(ac.destination);
      osc.start(t0 + dt);
      osc.stop(t0 + dt + 0.15);
    });
  }

  // ------------------------------------------------------------- socket

  function setConnection(state, text) {
    const c = $('connection');
    c.dataset.state = state;
    $('connection-text').textContent = text;
  }

  function openSocket() {
    clearTimeout(st.reconnectTimer);
    st.reconnectTimer = null;
    if (st.ws) return;
    const url = new URL('/ws', location.href);
    url.protocol = location.protocol === 'https:' ? 'wss:' : 'ws:';
    url.search = '?session=' + encodeURIComponent(st.session);
    url.hash = '';
    const protocols = [];
    // A server without subprotocols (protocol 1) would fail a socket that offers one.
    if (st.health && st.health.protocol >= 2) protocols.push('asmc.v2');
    if (st.token) protocols.push('asmc.bearer.' + b64url(st.token));
    let ws;
    try {
      ws = protocols.length ? new WebSocket(url.href, protocols) : new WebSocket(url.href);
    } catch (e) {
      scheduleReconnect('Cannot open the connection');
      return;
    }
    st.ws = ws;
    st.inFlight = 0;
    st.resetPending = false;
    let opened = false;
    setConnection('connecting', 'Connecting…');
    ws.addEventListener('open', () => {
      if (st.ws !== ws) return;
      opened = true;
      st.wsOpenedAt = performance.now();
      st.lastAnswer = performance.now();
      setConnection('open', 'Connected');
      log('conn', 'Connected (session ' + st.session + ')');
      pump();
    });
    ws.addEventListener('message', (ev) => {
      if (st.ws !== ws || typeof ev.data !== 'string') return;
      let m;
      try { m = JSON.parse(ev.data); } catch (e) { return; }
      onMessage(m);
    });
    ws.addEventListener('close', (ev) => {
      if (st.ws !== ws) return;
      st.ws = null;
      st.inFlight = 0;
      st.encoding = false;
      st.resetPending = false;
      if (opened) {
        log('conn', 'Disconnected' + (ev.reason ? ': ' + ev.reason : ' (code ' + ev.code + ')'));
        if (performance.now() - st.wsOpenedAt > 5000) st.backoff = 0;
      }
      if (!opened && st.token !== null && st.health && st.health.auth) {
        checkTokenThenReconnect();
      } else {
        scheduleReconnect('Disconnected');
      }
    });
  }

  // A socket refused before it opened may be a token that is no longer right.
  async function checkTokenThenReconnect() {
    try {
      const res = await api('/graph');
      if (res.status === 401) {
        forgetToken();
        askToken('Wrong token — check it and try again.');
        return;
      }
    } catch (e) { /* unreachable: retry below */ }
    scheduleReconnect('Cannot connect');
  }

  function scheduleReconnect(why) {
    if (st.reconnectTimer) return;
    const delay = nextBackoff();
    setConnection('offline', why + ' — retrying in ' + Math.ceil(delay / 1000) + ' s');
    st.reconnectTimer = setTimeout(async () => {
      st.reconnectTimer = null;
      if (document.hidden) return; // resumed by visibilitychange
      try {
        const res = await fetch('/health', { cache: 'no-store' });
        if (!res.ok) throw new Error('HTTP ' + res.status);
        st.health = await res.json();
      } catch (e) {
        scheduleReconnect('Server unreachable');
        return;
      }
      if (st.health.auth && !st.token) { askToken(null); return; }
      openSocket();
    }, delay);
  }

  function onMessage(m) {
    if (!m || typeof m !== 'object') return;
    if (m.reset) { applyReset(m.reset); return; }
    if (m.dropped) {
      answered(false);
      st.dropped = typeof m.dropped.total === 'number' ? m.dropped.total : st.dropped + 1;
      return;
    }
    if ('confirmed' in m) {
      answered(true);
      if (typeof m.dropped_total === 'number') st.dropped = m.dropped_total;
      onReply(m);
      return;
    }
    if (typeof m.error === 'string') {
      answered(false);
      log('warn', 'The server refused a frame: ' + m.error);
    }
  }

  function answered(reply) {
    st.inFlight = Math.max(0, st.inFlight - 1);
    st.lastAnswer = performance.now();
    if (reply) st.answers.push(st.lastAnswer);
    pump();
  }

  function showRate() {
    const now = performance.now();
    while (st.answers.length && now - st.answers[0] > 2000) st.answers.shift();
    const fps = st.answers.length / 2;
    $('fps').textContent = '· ' + fps.toFixed(1) + ' fps' + (st.dropped ? ' · ' + st.dropped + ' dropped' : '');
    // A socket that stopped answering is replaced.
    if (st.ws && st.ws.readyState === WebSocket.OPEN && st.inFlight > 0 && now - st.lastAnswer > STALL_MS) {
      log('warn', 'The server stopped answering; reconnecting');
      st.ws.close();
    }
  }

  // ------------------------------------------------------------- reset

  function startOver() {
    const ws = st.ws;
    if (ws && ws.readyState === WebSocket.OPEN) {
      st.resetPending = true;
      ws.send(JSON.stringify({ type: 'reset' }));
      clearTimeout(st.resetTimer);
      st.resetTimer = setTimeout(() => { st.resetPending = false; }, 5000);
      return;
    }
    api('/reset', { method: 'POST', headers: { 'X-Asmc-Session': st.session } })
      .then((res) => (res.ok ? res.json() : Promise.reject(new Error('HTTP ' + res.status))))
      .then(applyReset)
      .catch((e) => log('warn', 'Could not start over: ' + e.message));
  }

  function applyReset(r) {
    clearTimeout(st.resetTimer);
    st.resetPending = false;
    st.inFlight = 0;
    const start = clsAt(st.graph && st.graph.start);
    st.confirmed = (r && typeof r.confirmed === 'string') ? r.confirmed : (start ? start.state : null);
    st.lost = false;
    hideAlert();
    $('confirmation').hidden = true;
    setNote(null);
    render();
    log('info', 'Started over at ' + nameOf(cls(st.confirmed)));
    pump();
  }

  // ------------------------------------------------------------- camera

  function cameraStatus(text, canRetry) {
    const s = $('camera-status');
    s.textContent = text || '';
    s.hidden = !text;
    $('camera-retry').hidden = !canRetry;
  }

  function stopCamera() {
    if (st.stream) st.stream.getTracks().forEach((t) => t.stop());
    st.stream = null;
  }

  async function startCamera(deviceId) {
    const md = navigator.mediaDevices;
    if (!window.isSecureContext || !md || !md.getUserMedia) {
      cameraStatus('The camera needs a secure page: open this over https:// or on localhost.', false);
      return;
    }
    cameraStatus('Starting the camera…', false);
    stopCamera();
    const size = { width: { ideal: 1280 }, height: { ideal: 720 } };
    const video = deviceId
      ? Object.assign({ deviceId: { exact: deviceId } }, size)
      : Object.assign({ facingMode: { ideal: 'environment' } }, size);
    let stream;
    try {
      stream = await md.getUserMedia({ video, audio: false });
    } catch (e) {
      if (deviceId && (e.name === 'OverconstrainedError' || e.name === 'NotFoundError')) {
        startCamera(null);
        return;
      }
      const why = {
        NotAllowedError: 'Camera access was refused. Allow the camera for this page, then press “Start camera”.',
        NotFoundError: 'No camera found. Connect one, then press “Start camera”.',
        NotReadableError: 'The camera is in use by another app. Close it, then press “Start camera”.',
      }[e.name] || ('The camera did not start (' + (e.name || e) + ').');
      cameraStatus(why, true);
      log('warn', why);
      return;
    }
    st.stream = stream;
    const preview = $('preview');
    preview.muted = true;
    preview.playsInline = true;
    preview.srcObject = stream;
    try { await preview.play(); } catch (e) { /* autoplay of a muted stream is allowed; ignore */ }
    const track = stream.getVideoTracks()[0];
    if (track) {
      const settings = track.getSettings ? track.getSettings() : {};
      st.deviceId = settings.deviceId || deviceId || null;
      track.addEventListener('ended', () => {
        if (st.stream === stream) cameraStatus('The camera stopped.', true);
      });
    }
    cameraStatus('', false);
    listCameras();
  }

  async function listCameras() {
    const md = navigator.mediaDevices;
    if (!md || !md.enumerateDevices) return;
    let devices;
    try { devices = (await md.enumerateDevices()).filter((d) => d.kind === 'videoinput'); } catch (e) { return; }
    const rear = /back|rear|environment|world/i;
    devices.sort((a, b) => (rear.test(b.label) ? 1 : 0) - (rear.test(a.label) ? 1 : 0));
    const select = $('camera-select');
    select.textContent = '';
    devices.forEach((d, i) => {
      const o = el('option', '', d.label || 'Camera ' + (i + 1));
      o.value = d.deviceId;
      if (d.deviceId && d.deviceId === st.deviceId) o.selected = true;
      select.append(o);
    });
    if (!devices.length) select.append(el('option', '', '(no camera)'));
    select.disabled = devices.length < 2;
  }

  // ------------------------------------------------------------- frames

  function inputSize() {
    const h = st.health && st.health.input;
    const g = st.graph && st.graph.input;
    const s = (h && h.width && h.height) ? h : ((g && g.width && g.height) ? g : { width: 640, height: 640 });
    return s;
  }

  function pump() {
    const ws = st.ws;
    if (!ws || ws.readyState !== WebSocket.OPEN || st.resetPending || st.encoding) return;
    if (st.inFlight >= MAX_IN_FLIGHT || document.hidden || !st.graph) return;
    const video = $('preview');
    if (!st.stream || video.readyState < 2 || !video.videoWidth || !video.videoHeight) return;
    const now = performance.now();
    const period = 1000 / TARGET_FPS;
    if (now - st.lastSend < period) return;
    const input = inputSize();
    const scale = Math.min(1, input.width / video.videoWidth, input.height / video.videoHeight);
    const w = Math.max(1, Math.round(video.videoWidth * scale));
    const h = Math.max(1, Math.round(video.videoHeight * scale));
    const canvas = $('frame-canvas');
    if (canvas.width !== w) canvas.width = w;
    if (canvas.height !== h) canvas.height = h;
    const ctx = canvas.getContext('2d');
    ctx.drawImage(video, 0, 0, w, h);
    st.encoding = true;
    // Paced on the schedule, not on the timer's tick, so the rate is the target's.
    st.lastSend = Math.max(st.lastSend + period, now - period);
    canvas.toBlob((blob) => {
      st.encoding = false;
      if (!blob || st.ws !== ws || ws.readyState !== WebSocket.OPEN || st.resetPending) return;
      ws.send(blob);
      st.inFlight++;
    }, 'image/jpeg', 0.85);
  }
})();
