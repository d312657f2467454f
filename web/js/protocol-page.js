// The protocols page: the stored protocols, and an editor that saves a new version, as a form
// built from protocol.schema.json (movements in a table, each one's target posture drawn as it
// is typed) or as JSON. Every problem the form or the server finds is shown beside its field.
import { all, api, ApiError, clearError, showError } from './api.js';
import { attempt, el, errorBox } from './dom.js';
import { HandView } from './hand3d.js';
import { documentOf, FieldError, fieldsOf, formOf, labelOf, locate } from './protocol.js';

const FINGERS = [['T', 'Thumb'], ['I', 'Index'], ['M', 'Middle'], ['R', 'Ring'], ['L', 'Little']];

// An input for a schema field showing `value` (text); `write` gets what is typed.
function fieldInput(field, value, write, attrs) {
  const on = { input: (e) => write(e.target.value), change: (e) => write(e.target.value) };
  if (field.widget === 'select')
    return el('select', { ...attrs, on }, ...(field.required ? [] : [el('option', { value: '', text: '' })]),
      ...field.spec.enum.map((v) => el('option', { value: v, text: v, selected: v === value })));
  if (field.widget === 'number')
    return el('input', { ...attrs, on, type: 'number', step: field.spec.type === 'integer' ? 1 : 'any', value, inputmode: 'decimal' });
  if ((field.spec.maxLength ?? 0) > 1000) return el('textarea', { ...attrs, on, rows: 3 }, value);
  return el('input', { ...attrs, on, type: 'text', value, maxlength: field.spec.maxLength ?? false });
}

// The editor of one protocol document. onSaved(protocol) after a version is stored.
function editor(schema, onSaved) {
  const fields = fieldsOf(schema);
  let state = formOf(fields, { movements: [] });
  let mode = 'form';
  let targetRow = null;  // the movement whose target posture is open
  let hand = null;
  const heading = el('h3');
  const saveBox = errorBox();
  const saved = el('p', { class: 'ok', 'aria-live': 'polite' });
  const json = el('textarea', { rows: 20, 'aria-label': 'protocol document (JSON)', spellcheck: 'false', hidden: true });
  const top = el('fieldset', { class: 'fields' });
  const rows = el('tbody');
  const target = el('section', { class: 'target', hidden: true, 'aria-label': 'target posture' });
  const form = el('div', {}, top,
    el('fieldset', {}, el('legend', { text: 'Movements' }),
      el('div', { class: 'scroll' }, el('table', { class: 'movements' },
        el('thead', {}, el('tr', {}, el('th', { text: '#' }), ...fields.movement.map((f) =>
          el('th', { text: labelOf(f.key), title: f.spec.description ?? '' })), el('th', { text: 'Actions' }))), rows)),
      el('div', { class: 'controls' }, el('button', { type: 'button', text: 'Add movement', on: { click: () => {
        state.movements.push({ ...Object.fromEntries(fields.movement.map((f) => [f.key, ''])), kind: 'posture', target_deg: {} });
        renderRows();
        rows.lastElementChild.querySelector('input').focus();
      } } })), target));

  // ---- problems beside their fields ----
  let marks = [];
  const clearMarks = () => {
    for (const { input, note } of marks) {
      input.removeAttribute('aria-invalid');
      input.removeAttribute('aria-describedby');
      note.remove();
    }
    marks = [];
  };
  // Marks the field a pointer names; returns it, or null when the form has no such field.
  const mark = (pointer, message) => {
    const at = locate(pointer);
    let input = null;
    if (at.row !== undefined) {
      const row = rows.querySelector(`tr[data-row="${at.row}"]`);
      if (at.angle) {
        openTarget(at.row);
        input = target.querySelector(`[data-angle="${at.angle}"]`);
      } else {
        input = row?.querySelector(`[data-key="${at.key}"]`) ?? row?.querySelector('input, select');
      }
    } else if (at.key) {
      input = top.querySelector(`[data-key="${at.key}"]`);
    }
    if (!input) return null;
    const note = el('span', { class: 'field-error', id: `problem-${marks.length + 1}`, text: message });
    input.setAttribute('aria-invalid', 'true');
    input.setAttribute('aria-describedby', note.id);
    input.after(note);
    marks.push({ input, note });
    return input;
  };
  // A refused document: each cause beside its field, and a summary whose items go to them.
  const showProblems = (e) => {
    clearMarks();
    showError(saveBox, e);
    if (mode !== 'form') return;
    const causes = e instanceof ApiError ? e.errors : [{ pointer: e.where, detail: e.detail }];
    const items = causes.map((c) => [c, mark(c.pointer, c.detail)]);
    if (!items.some(([, input]) => input)) return;  // nowhere in the form: the detail says it all
    saveBox.replaceChildren(el('strong', { text: e.title }),
      ` ${items.length === 1 ? 'One problem' : `${items.length} problems`}, each shown beside its field:`,
      el('ul', {}, ...items.map(([c, input]) => el('li', {}, input
        ? el('a', { href: '#', text: `${c.pointer}: ${c.detail}`, on: { click: (ev) => { ev.preventDefault(); input.focus(); } } })
        : `${c.pointer}: ${c.detail}`))));
    items.find(([, input]) => input)[1].focus();
  };

  // ---- the form ----
  function renderTop() {
    top.replaceChildren(el('legend', { text: 'Protocol' }), ...fields.protocol.map((f) =>
      el('label', {}, el('span', {}, labelOf(f.key), f.required ? el('span', { class: 'required', title: 'required', text: ' *' }) : ''),
        fieldInput(f, state.values[f.key], (v) => { state.values[f.key] = v; }, { 'data-key': f.key, name: f.key, title: f.spec.description ?? false }))));
  }

  function renderRows() {
    rows.replaceChildren(...state.movements.map((m, i) => {
      const who = m.id || `movement ${i + 1}`;
      const angles = Object.values(m.target_deg).filter((v) => v !== '').length;
      const move = (by, label) => el('button', { type: 'button', text: label, 'aria-label': `move ${who} ${by < 0 ? 'up' : 'down'}`,
        disabled: i + by < 0 || i + by >= state.movements.length, on: { click: () => {
          [state.movements[i], state.movements[i + by]] = [state.movements[i + by], state.movements[i]];
          if (targetRow === i) targetRow = i + by;
          renderRows();
          rows.querySelector(`tr[data-row="${i + by}"] button[aria-label^="move"]`)?.focus();
        } } });
      return el('tr', { 'data-row': i }, el('th', { scope: 'row', text: i + 1 }),
        ...fields.movement.map((f) => el('td', {}, fieldInput(f, m[f.key], (v) => { m[f.key] = v; },
          { 'data-key': f.key, 'aria-label': `${labelOf(f.key)} of movement ${i + 1}`, class: f.widget === 'number' ? 'short' : false }))),
        el('td', { class: 'row-actions' },
          el('button', { type: 'button', text: angles ? `Target (${angles})` : 'Target', 'aria-label': `target posture of ${who}`,
            'aria-expanded': targetRow === i ? 'true' : 'false', on: { click: () => (targetRow === i ? closeTarget() : openTarget(i)) } }),
          move(-1, '↑'), move(1, '↓'),
          el('button', { type: 'button', text: 'Remove', 'aria-label': `remove ${who}`, on: { click: () => {
            state.movements.splice(i, 1);
            if (targetRow === i) closeTarget();
            else if (targetRow > i) targetRow -= 1;
            renderRows();
          } } })));
    }));
  }

  // The target posture of movement i: its angles by finger, and the hand they make.
  let drawing = null;
  const draw = () => {
    clearTimeout(drawing);
    drawing = setTimeout(async () => {
      const m = state.movements[targetRow];
      if (!m || !hand) return;
      const posture = Object.fromEntries(Object.entries(m.target_deg).filter(([, v]) => v !== '' && Number.isFinite(Number(v)))
        .map(([k, v]) => [k, Number(v)]));
      const drawn = await api('POST', '/api/v1/hand-points', { posture_deg: posture }).catch(() => null);
      if (drawn && state.movements[targetRow] === m) hand.setHand('target', drawn.points_cm);
    }, 150);
  };
  function openTarget(i) {
    targetRow = i;
    const m = state.movements[i];
    const angle = (name) => el('label', {}, name.slice(2).replaceAll('_', ' '),
      el('input', { type: 'number', step: 'any', class: 'short', 'data-angle': name, value: m.target_deg[name] ?? '',
        'aria-label': `${name} of ${m.id || `movement ${i + 1}`} (degrees)`,
        on: { input: (e) => { if (e.target.value === '') delete m.target_deg[name]; else m.target_deg[name] = e.target.value; draw(); } } }));
    const handBox = el('div', { class: 'hand small' });
    target.hidden = false;
    target.replaceChildren(el('h4', { text: `Target posture of ${m.id || `movement ${i + 1}`}${m.name ? ` (${m.name})` : ''}, in degrees; blank is 0` }),
      el('div', { class: 'posture' },
        el('div', { class: 'angles' }, ...FINGERS.map(([p, finger]) => el('fieldset', {}, el('legend', { text: finger }),
          ...fields.angles.filter((a) => a.startsWith(`${p}_`)).map(angle)))),
        handBox),
      el('button', { type: 'button', text: 'Close the target posture', on: { click: closeTarget } }));
    hand?.dispose();
    hand = new HandView(handBox);
    draw();
    renderRows();
  }
  function closeTarget() {
    const was = targetRow;
    targetRow = null;
    target.hidden = true;
    hand?.dispose();
    hand = null;
    target.replaceChildren();
    renderRows();
    rows.querySelector(`tr[data-row="${was}"] button[aria-label^="target"]`)?.focus();
  }

  // ---- form or JSON ----
  const current = () => (mode === 'json' ? JSON.parse(json.value) : documentOf(fields, state.values, state.movements));
  const read = () => {
    clearMarks();
    clearError(saveBox);
    try {
      return current();
    } catch (e) {
      if (e instanceof FieldError) showProblems({ title: 'Check the form', detail: e.message, where: e.pointer });
      else showError(saveBox, { title: 'Not JSON', detail: e.message });
      return undefined;
    }
  };
  const tabs = ['form', 'json'].map((m) => el('button', { type: 'button', text: m === 'form' ? 'Form' : 'JSON', 'aria-pressed': m === mode ? 'true' : 'false',
    on: { click: () => {
      if (m === mode) return;
      const doc = read();
      if (doc === undefined) return;
      setMode(m, doc);
    } } }));
  function setMode(m, doc) {
    mode = m;
    tabs.forEach((t, i) => t.setAttribute('aria-pressed', ['form', 'json'][i] === m ? 'true' : 'false'));
    form.hidden = m !== 'form';
    json.hidden = m !== 'json';
    load(doc);
  }
  function load(doc) {
    if (targetRow !== null) closeTarget();
    state = formOf(fields, doc);
    json.value = JSON.stringify(doc, null, 2);
    renderTop();
    renderRows();
  }

  const save = el('button', { type: 'button', class: 'primary', text: 'Save as a new version', on: { click: async () => {
    saved.textContent = '';
    const doc = read();
    if (doc === undefined) return;
    try {
      const p = await api('POST', '/api/v1/protocols', doc);
      saved.textContent = `Saved ${p.name} v${p.version}.`;
      onSaved(p);
    } catch (e) {
      if (e instanceof ApiError) showProblems(e);
      else showError(saveBox, { title: 'Error', detail: e.message });
    }
  } } });

  const element = el('section', { class: 'card wide', 'aria-labelledby': 'protocol-editor' },
    heading, el('p', { class: 'muted', text: 'Change a protocol and save it: a new name starts at v1, an existing one gets its next version. Stored versions never change.' }),
    el('div', { class: 'controls', role: 'group', 'aria-label': 'edit as' }, ...tabs), form, json,
    el('div', { class: 'controls' }, save), saveBox, saved);
  heading.id = 'protocol-editor';
  return {
    element,
    open(title, doc) {
      heading.textContent = title;
      clearMarks();
      clearError(saveBox);
      saved.textContent = '';
      load(doc);
    },
    focusName: () => top.querySelector('[data-key="name"]')?.focus(),
    dispose: () => hand?.dispose(),
  };
}

export async function protocolsPage(main, mine) {
  const box = errorBox();
  const [protocols, schema] = (await attempt(box, () => Promise.all([
    all('/api/v1/protocols'), api('GET', '/api/v1/schemas/protocol.schema.json')]))) ?? [[], null];
  if (!mine()) return () => {};
  const list = el('tbody');
  const edit = schema && editor(schema, async (p) => {
    const items = await attempt(box, () => all('/api/v1/protocols'));
    if (items) renderList(items);
    edit.open(`Editing ${p.name} v${p.version}`, p.document);
  });
  const renderList = (items) => list.replaceChildren(...items.map((p) => el('tr', {},
    el('td', { text: `${p.name} v${p.version}` }), el('td', { text: p.document.title ?? '' }),
    el('td', { text: `${p.document.movements.length} movements × ${p.document.trials_per_movement} trials of ${p.document.trial_duration_s} s` }),
    el('td', {}, el('button', { type: 'button', text: 'Open', 'aria-label': `open ${p.name} v${p.version}`, on: { click: () => {
      edit.open(`Editing ${p.name} v${p.version}`, p.document);
      edit.element.scrollIntoView();
    } } })))));
  renderList(protocols);
  const fallback = protocols.find((p) => p.name === 'shenoy2022') ?? protocols[0];
  main.replaceChildren(el('h2', { text: 'Protocols' }), box,
    el('table', {}, el('thead', {}, el('tr', {}, ...['Protocol', 'Title', 'Plan', 'Actions'].map((t) => el('th', { text: t })))), list),
    el('div', { class: 'controls' }, el('button', { type: 'button', text: 'New protocol from the default', disabled: !edit || !fallback, on: { click: () => {
      edit.open(`New protocol, from ${fallback.name} v${fallback.version}`, { ...fallback.document, name: '', title: '' });
      edit.focusName();
    } } })),
    edit?.element ?? '');
  if (edit && fallback) edit.open(`Editing ${fallback.name} v${fallback.version}`, fallback.document);
  return () => edit?.dispose();
}
