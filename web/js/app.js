// The operator console: participants, sessions, the session runner with its live hand, and
// analysis jobs. A hash route per page; every API error is shown beside the control it came from.
import { all, api, ApiError, blobUrl, showError, token, authHeaders } from './api.js';
import { attempt, download, el, errorBox, localTime } from './dom.js';
import { HandView } from './hand3d.js';
import { protocolsPage } from './protocol-page.js';
import { sessionPage } from './session-page.js';
import { FINGERS, planTrial, trialName } from './names.js';
import { defaultText, frameAt, labelOf, valueOf, widgetOf } from './params.js';
import { readEvents } from './sse.js';
import { TrialChart } from './strip.js';

const main = document.getElementById('main');
let leave = () => {};  // what the current page stops when another one opens (streams, timers)
let routeId = 0;  // which navigation is current: a page still loading for an older one gives up
const current = () => { const id = routeId; return () => id === routeId; };

// ---- login ----
function showLogin(problem) {
  document.getElementById('nav').hidden = true;
  document.title = 'Log in — HandLab';
  const box = errorBox();
  const input = el('input', { id: 'token', type: 'password', autocomplete: 'off', required: true, minlength: 32 });
  const form = el('form', { id: 'login', class: 'card' },
    el('h2', { text: 'Log in' }),
    el('p', { text: 'Paste an access token (handlab token create --role experimenter --db …). It is kept in this tab only.' }),
    el('label', {}, 'Token ', input), el('button', { type: 'submit', class: 'primary', text: 'Log in' }), box);
  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    token.set(input.value.trim());
    const ok = await attempt(box, () => api('GET', '/api/v1/participants?limit=1'));
    if (ok) route();
    else token.clear();
  });
  main.replaceChildren(form);
  if (problem) showError(box, problem);
  input.focus();
}

// ---- participants ----
async function participantsPage() {
  const box = errorBox();
  const list = el('tbody');
  const code = el('input', { name: 'code', required: true, placeholder: 'P01' });
  const hand = el('select', { name: 'handedness' }, ...['right', 'left', 'ambidextrous'].map((h) => el('option', { text: h })));
  const refresh = async () => {
    const items = await attempt(box, () => all('/api/v1/participants'));
    if (!items) return;
    list.replaceChildren(...items.map((p) => el('tr', {},
      el('td', { text: p.code }), el('td', { text: p.handedness ?? '' }), el('td', { text: p.age_range ?? '' }),
      el('td', { text: [p.hand_length_cm, p.hand_breadth_cm].some((v) => v != null)
        ? `${p.hand_length_cm ?? '?'} × ${p.hand_breadth_cm ?? '?'}` : '' }),
      el('td', { text: p.notes }),
      el('td', {}, el('button', { type: 'button', text: 'Edit', 'aria-label': `edit ${p.code}`, on: { click: () => edit(p) } }), ' ',
        el('button', { type: 'button', text: 'New session', on: { click: () => { location.hash = `#/sessions/${p.id}`; } } })))));
  };
  // Edits a participant in place of the creation form's fields; PUT replaces the record.
  const edit = (p) => {
    const age = el('input', { name: 'age_range', value: p.age_range ?? '', placeholder: '20-29' });
    const notes = el('input', { name: 'notes', value: p.notes ?? '' });
    // The hand is drawn at its measured size (the nominal 19.2 × 8.0 cm where blank).
    const size = (name, max) => el('input', { name, type: 'number', step: 'any', min: 0, max, class: 'short', inputmode: 'decimal', value: p[name] ?? '' });
    const length = size('hand_length_cm', 40);
    const breadth = size('hand_breadth_cm', 20);
    const which = el('select', { name: 'handedness' }, ...['right', 'left', 'ambidextrous'].map((h) => el('option', { text: h, selected: h === p.handedness })));
    const editBox = errorBox();
    const form = el('form', { class: 'card edit' }, el('h3', { text: `Edit ${p.code}` }),
      el('label', {}, 'Handedness ', which), el('label', {}, 'Age range ', age),
      el('label', {}, 'Hand length (cm, wrist crease to middle fingertip) ', length),
      el('label', {}, 'Hand breadth (cm, across the knuckles) ', breadth), el('label', {}, 'Notes ', notes),
      el('button', { type: 'submit', class: 'primary', text: 'Save' }), editBox);
    form.addEventListener('submit', async (e) => {
      e.preventDefault();
      const cm = (input) => (input.value === '' ? null : Number(input.value));
      // PUT replaces the record: what the form does not show is sent back as it was.
      const record = { code: p.code, handedness: which.value, age_range: age.value || null, sex: p.sex ?? null,
        hand_length_cm: cm(length), hand_breadth_cm: cm(breadth), notes: notes.value };
      if (await attempt(editBox, () => api('PUT', `/api/v1/participants/${p.id}`, record))) {
        form.remove();
        refresh();
      }
    });
    main.querySelector('form.edit')?.remove();
    main.append(form);
    which.focus();
  };
  const form = el('form', { class: 'card' }, el('h2', { text: 'New participant' }),
    el('label', {}, 'Code ', code), el('label', {}, 'Handedness ', hand),
    el('button', { type: 'submit', class: 'primary', text: 'Create' }), box);
  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    if (await attempt(box, () => api('POST', '/api/v1/participants', { code: code.value, handedness: hand.value }))) {
      code.value = '';
      refresh();
    }
  });
  main.replaceChildren(el('h2', { text: 'Participants' }), form,
    el('table', {}, el('thead', {}, el('tr', {}, ...['Code', 'Hand', 'Age', 'Hand size (cm)', 'Notes', 'Actions'].map((t) => el('th', { text: t })))), list));
  await refresh();
}

// ---- sessions ----
// A new session picks its participant, protocol (each protocol's newest version first) and
// tracker; `participantId` comes from the participants page's "New session".
async function sessionsPage(participantId) {
  const box = errorBox();
  const mine = current();
  const [sessions, participants, protocols, trackers] = (await attempt(box, () => Promise.all([
    all('/api/v1/sessions'), all('/api/v1/participants'), all('/api/v1/protocols'),
    api('GET', '/api/v1/trackers').then((t) => t.items)]))) ?? [[], [], [], []];
  if (!mine()) return;
  const newest = [...protocols].sort((a, b) => a.name.localeCompare(b.name) || b.version - a.version);
  const protocol = el('select', { id: 'new-protocol' },
    ...newest.map((p) => el('option', { value: p.id, text: `${p.name} v${p.version}` })));
  const code = new Map(participants.map((p) => [p.id, p.code]));
  const protocolName = new Map(protocols.map((p) => [p.id, `${p.name} v${p.version}`]));
  const who = el('select', { id: 'new-participant' },
    ...participants.map((p) => el('option', { value: p.id, text: p.code, selected: p.id === participantId })));
  const tracker = el('select', { id: 'new-tracker' },
    ...trackers.map((t) => el('option', { value: t.name, text: `${t.name} (${t.config?.kind ?? 'simulated'}, ${t.state})`, selected: t.name === 'simulated' })));
  const form = el('form', { class: 'card new-session' }, el('h3', { text: 'New session' }),
    el('label', { for: 'new-participant' }, 'Participant '), who,
    el('label', { for: 'new-protocol' }, 'Protocol '), protocol,
    el('label', { for: 'new-tracker' }, 'Tracker '), tracker,
    el('button', { type: 'submit', class: 'primary', text: 'Create session' }), box);
  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    const s = await attempt(box, () => api('POST', '/api/v1/sessions',
      { participant_id: Number(who.value), protocol_id: Number(protocol.value), tracker: tracker.value }));
    if (s) location.hash = `#/session/${s.id}`;
  });
  main.replaceChildren(el('h2', { text: 'Sessions' }), form,
    el('table', {}, el('thead', {}, el('tr', {}, ...['Session', 'Participant', 'Protocol', 'Tracker', 'Created'].map((t) => el('th', { text: t })))),
      el('tbody', {}, ...sessions.map((s) => el('tr', {},
        el('td', {}, el('a', { href: `#/session/${s.id}`, text: `Session ${s.id}` })),
        el('td', { text: code.get(s.participant_id) ?? '' }), el('td', { text: protocolName.get(s.protocol_id) ?? '' }),
        el('td', { text: s.tracker || 'simulated' }),
        el('td', { text: localTime(s.created_at) }))))));
  if (participantId) who.focus();
}

// ---- replay ----
async function trialPage(id) {
  const box = errorBox();
  const mine = current();
  const motion = await attempt(box, () => api('GET', `/api/v1/trials/${id}/motion?filter_hz=5`));
  const plan = motion && await api('GET', `/api/v1/sessions/${motion.session_id}/plan`).catch(() => null);
  if (!mine()) return;
  if (!motion || motion.t.length === 0) {
    if (motion) showError(box, { title: 'Nothing to replay', detail: `${trialName(planTrial(plan, id) ?? motion)} has no frames` });
    main.replaceChildren(box);
    return;
  }
  const handBox = el('div', { class: 'hand', 'data-frames-drawn': '0' });
  const chartBox = el('div');
  const n = motion.t.length;
  const t0 = motion.t[0] ?? 0;
  motion.t = motion.t.map((t) => t - t0);  // seconds from the trial's first frame
  const scrub = el('input', { type: 'range', min: 0, max: Math.max(0, n - 1), value: 0, 'aria-label': 'frame' });
  const play = el('button', { type: 'button', class: 'big', 'aria-keyshortcuts': 'Space', text: 'Play' });
  const speed = el('select', { 'aria-label': 'speed' }, ...[0.25, 0.5, 1, 2].map((v) => el('option', { value: v, text: `${v}×`, selected: v === 1 })));
  // Another attempt of the session to draw beside this one, by the one numbering.
  const others = (plan?.trials ?? []).flatMap((t) => t.attempts
    .filter((a) => a.trial_id !== id && a.status !== 'recording')
    .map((a) => el('option', { value: a.trial_id, text: trialName({ ...t, attempt: a.attempt }) })));
  const other = el('select', { 'aria-label': 'beside another trial' }, el('option', { value: '', text: 'none' }), ...others);
  const time = el('span', { class: 'time' });
  const finger = el('select', { 'aria-label': 'finger' }, ...Object.keys(FINGERS).map((f) => el('option', { text: f })));
  const sources = [['measured', motion.measured], ['predicted', motion.predicted]].filter(([, m]) => m);
  let chart = null;
  const drawChart = () => {
    chart?.destroy();
    const m = sources[0]?.[1];
    if (m) chart = new TrialChart(chartBox, motion.t, m.dof_deg, Object.keys(m.dof_deg).filter((d) => d.startsWith(FINGERS[finger.value])));
  };
  finger.addEventListener('change', drawChart);
  const name = (trialId, m) => trialName(planTrial(plan, trialId) ?? m);
  main.replaceChildren(el('h2', { text: `${name(id, motion)} (${motion.status})` }),
    el('p', {}, el('a', { href: `#/session/${motion.session_id}`, text: `back to session ${motion.session_id}` })), box,
    el('div', { class: 'controls' }, play, speed, scrub, time), handBox,
    el('div', { class: 'controls' }, el('label', {}, 'Beside ', other), el('label', {}, 'Chart of the ', finger)), chartBox);
  const hand = new HandView(handBox);
  let compare = null;
  let frame = 0;
  const show = (f) => {
    frame = Math.max(0, Math.min(n - 1, f));
    scrub.value = frame;
    const t = motion.t[frame];
    time.textContent = `${t.toFixed(2)} s of ${motion.t[n - 1].toFixed(2)} s`;
    for (const [label, m] of sources) hand.setHand(label, m.points_cm[frame]);
    if (compare?.measured) hand.setHand(compare.label, compare.measured.points_cm[Math.min(frame, compare.t.length - 1)]);
    chart?.mark(t);
  };
  other.addEventListener('change', async () => {
    if (compare) hand.setHand(compare.label, null);
    compare = other.value ? await attempt(box, () => api('GET', `/api/v1/trials/${other.value}/motion?filter_hz=5`)) : null;
    if (compare) {
      compare.t = compare.t.map((t) => t - (compare.t[0] ?? 0));
      compare.label = name(Number(other.value), compare);
    }
    show(frame);
  });
  let timer = null;
  scrub.addEventListener('input', () => {
    if (timer) toggle();  // scrubbing pauses
    show(Number(scrub.value));
  });
  const toggle = () => {
    if (timer) { clearInterval(timer); timer = null; play.textContent = 'Play'; return; }
    if (frame >= n - 1) frame = 0;
    play.textContent = 'Pause';
    const started = performance.now();
    const from = motion.t[frame];
    timer = setInterval(() => {
      const t = from + (performance.now() - started) / 1000 * Number(speed.value);
      const f = frameAt(motion.t, t, frame);
      show(f);
      if (f >= n - 1) toggle();
    }, 40);
  };
  play.addEventListener('click', toggle);
  const keys = (e) => {
    if (e.key === ' ' && !e.target.closest('input, select, textarea, button')) { e.preventDefault(); toggle(); }
  };
  document.addEventListener('keydown', keys);
  leave = () => { clearInterval(timer); document.removeEventListener('keydown', keys); hand.dispose(); };
  drawChart();
  show(0);
}

// ---- results ----
// A job's parameters as a form made from its schema: each field labelled by its title, with its
// help and default; enums as selects, sets of values as boxes to tick, lists as comma-separated
// text, objects as their own fields, JSON only for what has no better control. Returns the
// fieldset and a function reading the parameters that differ from the defaults. An object that
// has no default (an optional step, like the training-curve sweep) is sent only when ticked.
let fieldIds = 0;
function paramsForm(schema, legend = 'Parameters') {
  const fields = Object.entries(schema.properties ?? {}).map(([name, p]) => {
    const id = `param-${++fieldIds}`;
    const help = [p.description, defaultText(p)].filter(Boolean).join('; ');
    const helpId = `${id}-help`;
    const described = help ? { 'aria-describedby': helpId } : {};
    const note = help ? el('span', { id: helpId, class: 'muted help', text: help }) : '';
    const widget = widgetOf(p);
    const row = (control, raw) => ({ name, p, raw, element: el('div', { class: 'param' }, el('label', { for: id, text: labelOf(name, p) }), control, note) });
    if (widget === 'object') {
      const [set, read] = paramsForm(p, labelOf(name, p));
      if (note) set.append(note);
      if (p.default !== undefined) return { name, p, raw: read, element: set };
      const include = el('input', { type: 'checkbox', 'aria-label': `include ${labelOf(name, p)}` });
      const sync = () => { for (const c of set.querySelectorAll('input, select, textarea')) if (c !== include) c.disabled = !include.checked; };
      include.addEventListener('change', sync);
      set.querySelector('legend').prepend(include, ' ');
      sync();
      return { name, p, value: () => (include.checked ? read() : undefined), element: set };
    }
    if (widget === 'choices') {
      const boxes = p.items.enum.map((v) => el('input', { type: 'checkbox', value: v, checked: (p.default ?? []).includes(v), 'aria-label': `${labelOf(name, p)}: ${v}` }));
      const set = el('fieldset', { class: 'choices', ...described }, el('legend', { text: labelOf(name, p) }),
        ...boxes.map((b) => el('label', {}, b, ` ${b.value}`)), note);
      return { name, p, raw: () => boxes.filter((b) => b.checked).map((b) => b.value), element: set };
    }
    if (widget === 'select') {
      const input = el('select', { id, ...described }, ...p.enum.map((v) => el('option', { value: JSON.stringify(v), text: String(v), selected: v === p.default })));
      return row(input, () => input.value);
    }
    if (widget === 'checkbox') {
      const input = el('input', { id, type: 'checkbox', checked: p.default === true, ...described });
      return row(input, () => input.checked);
    }
    if (widget === 'number') {
      const integer = (Array.isArray(p.type) ? p.type : [p.type]).includes('integer');
      const input = el('input', { id, type: 'number', step: integer ? 1 : 'any', min: p.minimum, max: p.maximum, value: p.default ?? '', ...described });
      const typed = () => {  // a number input reads '' for text that is not a number
        if (input.validity.badInput) throw new SyntaxError(`${labelOf(name, p)}: not a number`);
        return input.value;
      };
      if (!(Array.isArray(p.type) && p.type.includes('null'))) return row(input, () => ({ value: typed(), none: false }));
      const none = el('input', { type: 'checkbox', checked: p.default === null, 'aria-label': `${labelOf(name, p)}: none` });
      const sync = () => { input.disabled = none.checked; };
      none.addEventListener('change', sync);
      sync();
      return row(el('span', { class: 'nullable' }, input, el('label', { class: 'none' }, none, ' none')), () => ({ value: none.checked ? '' : typed(), none: none.checked }));
    }
    if (widget === 'text' || widget === 'list') {
      const input = el('input', { id, type: 'text', placeholder: widget === 'list' ? 'comma-separated' : '', value: widget === 'list' && p.default ? p.default.join(', ') : '', ...described });
      return row(input, () => input.value);
    }
    const input = el('textarea', { id, rows: 2, placeholder: p.default !== undefined ? JSON.stringify(p.default) : 'JSON', ...described });
    return row(input, () => input.value);
  });
  const read = () => Object.fromEntries(fields
    .map(({ name, p, raw, value }) => [name, value ? value() : valueOf(labelOf(name, p), p, raw())])
    .filter(([, v]) => v !== undefined));
  return [el('fieldset', { class: 'params' }, el('legend', { text: legend }), ...fields.map((f) => f.element)), read];
}

async function resultsPage() {
  const box = errorBox();
  const mine = current();
  const [types, sessions, jobs, participants] = (await attempt(box, () => Promise.all([
    api('GET', '/api/v1/job-types'), all('/api/v1/sessions'), api('GET', '/api/v1/jobs?limit=50'),
    all('/api/v1/participants')]))) ?? [{ items: [] }, [], { items: [] }, []];
  const code = new Map(participants.map((p) => [p.id, p.code]));
  if (!mine()) return;
  const type = el('select', { 'aria-label': 'job type' }, ...types.items.map((t) => el('option', { value: t.type, text: t.type, selected: t.type === 'pca' })));
  const picks = el('select', { multiple: true, size: 5, 'aria-label': 'sessions to analyse' },
    ...sessions.map((s) => el('option', { value: s.id, text: `${code.get(s.participant_id) ?? '?'} · session ${s.id}`, selected: true })));
  const formSlot = el('div');
  let read = () => ({});
  let requested = null;  // the type whose form is shown or on its way
  const loadForm = async () => {
    const wanted = type.value;
    if (wanted === requested) return;  // the same type chosen again: keep what was typed
    requested = wanted;
    const t = types.items.find((x) => x.type === wanted);
    const schema = t && await attempt(box, () => api('GET', `/api/v1/schemas/${t.params_schema}`));
    if (type.value !== wanted) return;  // another type was chosen meanwhile
    if (!schema) {
      requested = null;  // choosing it again tries again
      return;
    }
    let form;
    [form, read] = paramsForm(schema);
    formSlot.replaceChildren(form);
  };
  type.addEventListener('change', loadForm);
  const submit = el('button', { type: 'button', class: 'primary', text: 'Start job', on: { click: async () => {
    const params = await attempt(box, async () => read());
    if (!params) return;
    const job = await attempt(box, () => api('POST', '/api/v1/jobs', {
      type: type.value, params, sessions: [...picks.selectedOptions].map((o) => Number(o.value)) }));
    if (job) location.hash = `#/job/${job.id}`;
  } } });
  main.replaceChildren(el('h2', { text: 'Results' }),
    el('section', { class: 'card' }, el('h3', { text: 'New analysis' }),
      el('label', {}, 'Job ', type), el('label', {}, 'Sessions ', picks), formSlot, submit, box),
    el('h3', { text: 'Jobs' }),
    el('table', {}, el('tbody', {}, ...jobs.items.map((j) => el('tr', {},
      el('td', {}, el('a', { href: `#/job/${j.id}`, text: `Job ${j.id}` })), el('td', { text: j.type }),
      el('td', { text: j.status }), el('td', { text: localTime(j.created_at) }))))));
  await loadForm();
}

async function jobPage(id) {
  const url = `/api/v1/jobs/${id}`;
  const box = errorBox();
  const state = el('p', { class: 'job-status', 'aria-live': 'polite' });
  const bar = el('progress', { max: 1, value: 0 });
  const figures = el('div', { class: 'figures' });
  const downloads = el('p');
  const warnings = el('div', { class: 'warnings', role: 'status' });  // input thinner than the method assumes
  const cancel = el('button', { type: 'button', text: 'Cancel', on: { click: () => attempt(box, () => api('POST', `${url}/cancel`)) } });
  main.replaceChildren(el('h2', { text: `Job ${id}` }), el('p', {}, el('a', { href: '#/results', text: 'all jobs' })),
    state, bar, el('div', { class: 'controls' }, cancel), box, warnings, downloads, figures);
  const mine = current();
  const show = async () => {
    const job = await attempt(box, () => api('GET', url));
    if (!job || !mine()) return;
    state.textContent = `${job.type}: ${job.status}${job.message ? ` (${job.message})` : ''}${job.error ? `: ${job.error}` : ''}`;
    bar.value = job.progress;
    cancel.disabled = !['queued', 'running'].includes(job.status);
    if (job.status !== 'succeeded') return;
    const thin = job.result?.warnings ?? [];
    warnings.replaceChildren(...(thin.length ? [el('strong', { text: 'Read these numbers with care: the input is thinner than the method assumes.' }),
      el('ul', {}, ...thin.map((w) => el('li', { text: w })))] : []));
    downloads.replaceChildren('Download: ', download('result.json', url, `job-${id}.json`, box),
      ...job.tables.map((t) => download(`${t}.csv`, `${url}/tables/${t}.csv`, `${t}.csv`, box)),
      ...(job.documents ?? []).map((d) => download(d, `${url}/documents/${d}`, `job-${id}-${d}`, box)));
    figures.replaceChildren(...await Promise.all(job.figures.map(async (f) => {
      const img = el('img', { alt: `figure ${f}`, 'data-figure': f });
      attempt(box, () => blobUrl(`${url}/figures/${f}.svg`)).then((src) => { if (src) img.src = src; });
      return el('figure', {}, img, el('figcaption', {}, `${f} `,
        ...['svg', 'png', 'pdf', 'json'].map((ext) => download(ext.toUpperCase(), `${url}/figures/${f}.${ext}`, `job-${id}-${f}.${ext}`, box))));
    })));
  };
  const controller = new AbortController();
  leave = () => controller.abort();
  await show();
  readEvents(`${url}/events`, authHeaders(), ({ event, data }) => {
    state.textContent = `${data.status}${data.message ? ` (${data.message})` : ''}`;
    bar.value = data.progress;
    if (event === 'end') show();
  }, controller.signal).catch(() => {});
}

// ---- routing ----
async function route() {
  leave();
  leave = () => {};
  routeId += 1;
  if (!token.get()) return showLogin();
  document.getElementById('nav').hidden = false;
  const [, page, id] = location.hash.split('/');
  for (const a of document.querySelectorAll('nav a')) {
    if (a.getAttribute('href') === `#/${page || 'participants'}`) a.setAttribute('aria-current', 'page');
    else a.removeAttribute('aria-current');
  }
  const mine = current();
  try {
    if (page === 'session' && id) {
      const stop = await sessionPage(main, Number(id));
      if (mine()) leave = stop; else stop();
    } else if (page === 'sessions') await sessionsPage(id ? Number(id) : undefined);
    else if (page === 'results') await resultsPage();
    else if (page === 'protocols') {
      const stop = await protocolsPage(main, mine);
      if (mine()) leave = stop; else stop();
    }
    else if (page === 'trial' && id) await trialPage(Number(id));
    else if (page === 'job' && id) await jobPage(Number(id));
    else await participantsPage();
  } catch (e) {
    if (e instanceof ApiError && e.status === 401) { token.clear(); showLogin(); return; }
    throw e;
  }
  // The new page's name, in the title and for a screen reader: focus goes to its heading unless
  // the page put it somewhere already.
  if (!mine()) return;
  const heading = main.querySelector('h2');
  document.title = heading ? `${heading.textContent} — HandLab` : 'HandLab';
  if (heading && (document.activeElement === document.body || document.activeElement?.closest('nav'))) {
    heading.tabIndex = -1;
    heading.focus({ preventScroll: true });
  }
}

document.getElementById('logout').addEventListener('click', () => { token.clear(); location.hash = ''; route(); });
window.addEventListener('hashchange', route);
// A first run's login link (handlab serve prints it): its one-time code is exchanged for a token
// kept in this tab, and leaves the address bar and the history at once.
async function start() {
  const code = location.hash.match(/^#login=([A-Za-z0-9_]+)$/)?.[1];
  if (!code) return route();
  history.replaceState(null, '', location.pathname + location.search);
  try {
    token.set((await api('POST', '/api/v1/login', { code })).token);
  } catch (e) {
    return showLogin(e);
  }
  return route();
}
api('GET', '/api/v1/version').then((v) => {
  document.getElementById('status').textContent = `HandLab ${v.version} (${v.commit})`;
}).catch(() => {});
start();
