// The protocols page: the stored protocols, and an editor that saves a new version, as a form
// built from protocol.schema.json (movements in a table, each one's target posture drawn as it
// is typed) or as JSON. Every problem the form or the server finds is shown beside its field.
import { all, api, ApiError, blobUrl, clearError, showError } from './api.js';
import { attempt, el, errorBox } from './dom.js';
import { HandView } from './hand3d.js';
import { documentOf, FieldError, fieldsOf, formOf, labelOf, locate } from './protocol.js';

const FINGERS = [['T', 'Thumb'], ['I', 'Index'], ['M', 'Middle'], ['R', 'Ring'], ['L', 'Little']];
const attr = (name, value) => `[${name}="${CSS.escape(String(value))}"]`;

// An input for a schema field showing `value` (text); `write` gets what is typed.
function fieldInput(field, value, write, attrs) {
  const on = { input: (e) => write(e.target.value), change: (e) => write(e.target.value) };
  attrs = { ...attrs, on, 'aria-required': field.required ? 'true' : false };
  if (field.widget === 'select')
    return el('select', attrs, ...(field.required ? [] : [el('option', { value: '', text: '' })]),
      ...field.spec.enum.map((v) => el('option', { value: v, text: v, selected: v === value })));
  if (field.widget === 'checkbox')  // left out when unticked: the schema's default, false
    return el('input', { ...attrs, type: 'checkbox', checked: value === 'true',
      on: { change: (e) => write(e.target.checked ? 'true' : '') } });
  if (field.widget === 'number')
    return el('input', { ...attrs, type: 'number', step: field.spec.type === 'integer' ? 1 : 'any', value, inputmode: 'decimal' });
  if ((field.spec.maxLength ?? 0) > 1000) return el('textarea', { ...attrs, rows: 3 }, value);
  return el('input', { ...attrs, type: 'text', value, maxlength: field.spec.maxLength ?? false });
}

// The editor of one protocol document. onSaved(protocol) after a version is stored.
function editor(schema, onSaved) {
  const fields = fieldsOf(schema);
  let state = formOf(fields, { movements: [] });
  let mode = 'form';
  let targetRow = null;  // the movement whose target posture is open
  let hand = null;
  let drawing = null;    // the pending redraw of the target posture
  let disposed = false;
  let problems = [];     // the last refusal's causes, [{pointer, detail}], shown beside their fields
  const heading = el('h3', { id: 'protocol-editor' });
  const saveBox = errorBox();
  const saved = el('p', { class: 'ok', 'aria-live': 'polite' });
  const json = el('textarea', { rows: 20, 'aria-label': 'protocol document (JSON)', spellcheck: 'false', hidden: true });
  const top = el('fieldset', { class: 'fields' });
  const rows = el('tbody');
  const target = el('section', { class: 'target', hidden: true, 'aria-label': 'target posture' });
  const add = el('button', { type: 'button', text: 'Add movement', on: { click: () => {
    state.movements.push({ ...Object.fromEntries(fields.movement.map((f) => [f.key, ''])), kind: 'posture', target_deg: {} });
    restructured();
    rows.lastElementChild.querySelector('input').focus();
  } } });
  const form = el('div', {}, top,
    el('fieldset', {}, el('legend', { text: 'Movements' }),
      el('div', { class: 'scroll' }, el('table', { class: 'movements' },
        el('thead', {}, el('tr', {}, el('th', { text: '#' }), ...fields.movement.map((f) =>
          el('th', { text: labelOf(f.key), title: f.spec.description ?? '' })), el('th', { text: 'Actions' }))), rows)),
      el('div', { class: 'controls' }, add), target));
  const rowOf = (i) => rows.querySelector(`tr${attr('data-row', i)}`);

  // ---- problems beside their fields ----
  // The control a pointer names: a protocol field, a movement's field, an angle of the open
  // target posture, or (for an angle of another movement) that movement's Target button.
  const controlFor = (pointer) => {
    const at = locate(pointer);
    if (at.row === undefined) return at.key ? top.querySelector(attr('data-key', at.key)) : null;
    const row = rowOf(at.row);
    if (at.angle && targetRow === at.row) return target.querySelector(attr('data-angle', at.angle));
    if (at.key === 'target_deg') return row?.querySelector('button[data-target]');
    return (at.key && row?.querySelector(attr('data-key', at.key))) || row?.querySelector('input, select');
  };
  const showMarks = () => {
    for (const note of form.querySelectorAll('.field-error')) note.remove();
    for (const input of form.querySelectorAll('[aria-invalid]')) {
      input.removeAttribute('aria-invalid');
      input.removeAttribute('aria-describedby');
    }
    problems.forEach(({ pointer, detail }, n) => {
      const input = controlFor(pointer);
      if (!input) return;
      const note = el('span', { class: 'field-error', id: `protocol-problem-${n}`, text: detail });
      const before = input.getAttribute('aria-describedby');
      input.setAttribute('aria-invalid', 'true');
      input.setAttribute('aria-describedby', before ? `${before} ${note.id}` : note.id);
      let last = input;  // after the input's earlier notes
      while (last.nextElementSibling?.classList.contains('field-error')) last = last.nextElementSibling;
      last.after(note);
    });
  };
  const forget = () => {  // the form changed shape: the row numbers of the causes mean nothing now
    problems = [];
    clearError(saveBox);
  };
  const focusProblem = (pointer) => {
    const at = locate(pointer);
    if (at.angle && targetRow !== at.row && state.movements[at.row]) openTarget(at.row);
    controlFor(pointer)?.focus();
  };
  // A refused document: each cause beside its field, and a summary whose items go to them.
  const refused = (e, causes) => {
    problems = mode === 'form' ? causes : [];
    const angle = problems.map((c) => locate(c.pointer)).find((a) => a.angle && state.movements[a.row]);
    if (angle && targetRow !== angle.row) openTarget(angle.row);
    showMarks();
    showError(saveBox, e);
    const shown = problems.filter((c) => controlFor(c.pointer));
    if (!shown.length) return;  // nowhere in the form: the detail says it all
    saveBox.replaceChildren(el('strong', { text: e.title }),
      ` ${problems.length === 1 ? 'One problem' : `${problems.length} problems`}, each shown beside its field:`,
      el('ul', {}, ...problems.map((c) => el('li', {}, controlFor(c.pointer)
        ? el('a', { href: '#', text: `${c.pointer}: ${c.detail}`, on: { click: (ev) => { ev.preventDefault(); focusProblem(c.pointer); } } })
        : `${c.pointer}: ${c.detail}`))));
    focusProblem(shown[0].pointer);
  };

  // ---- the form ----
  function renderTop() {
    top.replaceChildren(el('legend', { text: 'Protocol' }), ...fields.protocol.map((f) =>
      el('label', {}, el('span', {}, labelOf(f.key), f.required ? el('span', { class: 'required', title: 'required', text: ' *' }) : ''),
        fieldInput(f, state.values[f.key], (v) => { state.values[f.key] = v; }, { 'data-key': f.key, name: f.key, title: f.spec.description ?? false }))));
  }

  const targetLabel = (m) => {
    const angles = Object.keys(m.target_deg).length;
    return angles ? `Target (${angles})` : 'Target';
  };
  // Redraws the movements; `focus(row element)` then says where focus goes.
  function renderRows(focus) {
    rows.replaceChildren(...state.movements.map((m, i) => {
      const who = m.id || `movement ${i + 1}`;
      const move = (by, label) => el('button', { type: 'button', text: label, 'data-move': by, 'aria-label': `move ${who} ${by < 0 ? 'up' : 'down'}`,
        disabled: i + by < 0 || i + by >= state.movements.length, on: { click: () => {
          [state.movements[i], state.movements[i + by]] = [state.movements[i + by], state.movements[i]];
          if (targetRow === i) targetRow = i + by;
          else if (targetRow === i + by) targetRow = i;
          restructured((row) => {  // the same button, or its twin once at an end
            const same = rowOf(i + by)?.querySelector(attr('data-move', by));
            return same && !same.disabled ? same : rowOf(i + by)?.querySelector(attr('data-move', -by));
          });
        } } });
      return el('tr', { 'data-row': i }, el('th', { scope: 'row', text: i + 1 }),
        ...fields.movement.map((f) => el('td', {}, fieldInput(f, m[f.key], (v) => { m[f.key] = v; },
          { 'data-key': f.key, 'aria-label': `${labelOf(f.key)} of movement ${i + 1}`, class: f.widget === 'number' ? 'short' : false }))),
        el('td', { class: 'row-actions' },
          el('button', { type: 'button', text: targetLabel(m), 'data-target': '', 'aria-label': `target posture of ${who}`,
            'aria-expanded': targetRow === i ? 'true' : 'false', on: { click: () => (targetRow === i ? closeTarget() : openTarget(i)) } }),
          move(-1, '↑'), move(1, '↓'),
          el('button', { type: 'button', text: 'Remove', 'data-remove': '', 'aria-label': `remove ${who}`, on: { click: () => {
            state.movements.splice(i, 1);
            if (targetRow === i) closeTarget(false);
            else if (targetRow > i) targetRow -= 1;
            restructured(() => (rowOf(i) ?? rowOf(i - 1))?.querySelector('[data-remove]') ?? add);
          } } })));
    }));
    showMarks();
    focus?.()?.focus();
  }
  const restructured = (focus) => {
    forget();
    renderRows(focus);
  };

  // The target posture of movement i: its angles by finger, and the hand they make.
  const draw = () => {
    clearTimeout(drawing);
    drawing = setTimeout(async () => {
      const m = state.movements[targetRow];
      if (!m || !hand) return;
      const posture = Object.fromEntries(Object.entries(m.target_deg).filter(([, v]) => v !== '' && Number.isFinite(Number(v)))
        .map(([k, v]) => [k, Number(v)]));
      const drawn = await api('POST', '/api/v1/hand-points', { posture_deg: posture }).catch(() => null);
      if (drawn && hand && state.movements[targetRow] === m) hand.setHand('target', drawn.points_cm);
    }, 150);
  };
  function openTarget(i) {
    targetRow = i;
    const m = state.movements[i];
    const who = m.id || `movement ${i + 1}`;
    const angle = (name) => el('label', {}, name.slice(2).replaceAll('_', ' '),
      el('input', { type: 'number', step: 'any', class: 'short', 'data-angle': name, value: m.target_deg[name] ?? '',
        'aria-label': `${name} of ${who} (degrees)`, on: { input: (e) => {
          if (e.target.value === '') delete m.target_deg[name];
          else m.target_deg[name] = e.target.value;
          const button = rowOf(state.movements.indexOf(m))?.querySelector('[data-target]');  // rows may have moved
          if (button) button.textContent = targetLabel(m);
          draw();
        } } }));
    const handBox = el('div', { class: 'hand small' });
    target.hidden = false;
    target.replaceChildren(el('h4', { text: `Target posture of ${who}${m.name ? ` (${m.name})` : ''}, in degrees; blank is 0` }),
      el('div', { class: 'posture' },
        el('div', { class: 'angles' }, ...FINGERS.map(([p, finger]) => el('fieldset', {}, el('legend', { text: finger }),
          ...fields.angles.filter((a) => a.startsWith(`${p}_`)).map(angle)))),
        handBox),
      el('button', { type: 'button', text: 'Close the target posture', on: { click: () => closeTarget() } }));
    hand?.dispose();
    hand = new HandView(handBox);
    draw();
    renderRows(() => target.querySelector('input'));
  }
  function closeTarget(refocus = true) {
    const was = targetRow;
    targetRow = null;
    target.hidden = true;
    clearTimeout(drawing);
    hand?.dispose();
    hand = null;
    target.replaceChildren();
    renderRows(refocus ? () => rowOf(was)?.querySelector('[data-target]') : undefined);
  }

  // ---- form or JSON ----
  // The browser's verdict on number inputs it could not read (their value is then '').
  const unreadable = () => {
    const input = [...form.querySelectorAll('input[type=number]')].find((i) => i.validity.badInput);
    if (!input) return;
    const row = input.closest('tr[data-row]')?.dataset.row;
    const pointer = input.dataset.angle ? `/movements/${targetRow}/target_deg/${input.dataset.angle}`
      : row !== undefined ? `/movements/${row}/${input.dataset.key}` : `/${input.dataset.key}`;
    throw new FieldError(pointer, 'is not a number');
  };
  const current = () => {
    if (mode === 'json') return JSON.parse(json.value);
    unreadable();
    return documentOf(fields, state.values, state.movements);
  };
  // The document shown, or undefined with the reason shown.
  const read = () => {
    forget();
    showMarks();
    try {
      return current();
    } catch (e) {
      if (e instanceof FieldError) refused({ title: 'Check the form', detail: `${e.pointer} ${e.message}` }, [{ pointer: e.pointer, detail: e.message }]);
      else showError(saveBox, { title: 'Not JSON', detail: e.message });
      return undefined;
    }
  };
  function load(doc) {  // throws FieldError, changing nothing, for what the form cannot show
    const next = formOf(fields, doc);
    if (targetRow !== null) closeTarget(false);
    state = next;
    json.value = JSON.stringify(doc, null, 2);
    renderTop();
    renderRows();
  }
  const tabs = ['form', 'json'].map((m) => el('button', { type: 'button', text: m === 'form' ? 'Form' : 'JSON', 'aria-pressed': m === mode ? 'true' : 'false',
    on: { click: () => {
      if (m === mode) return;
      const doc = read();
      if (doc === undefined) return;
      try {
        load(doc);
      } catch (e) {  // JSON the form cannot show: it stays JSON
        showError(saveBox, { title: 'The form cannot show this document', detail: `${e.pointer} ${e.message}; change it here, or save it for the server's check` });
        return;
      }
      mode = m;
      tabs.forEach((t, i) => t.setAttribute('aria-pressed', ['form', 'json'][i] === m ? 'true' : 'false'));
      form.hidden = m !== 'form';
      json.hidden = m !== 'json';
    } } }));

  const save = el('button', { type: 'button', class: 'primary', text: 'Save as a new version', on: { click: async () => {
    saved.textContent = '';
    const doc = read();
    if (doc === undefined) return;
    save.disabled = true;  // one version per click, and the form as the answer will find it
    try {
      const p = await api('POST', '/api/v1/protocols', doc);
      if (disposed) return;
      await onSaved(p);  // opens the stored version, which clears the form's messages
      if (!disposed) saved.textContent = `Saved ${p.name} v${p.version}.`;
    } catch (e) {
      if (disposed) return;
      if (e instanceof ApiError) refused(e, e.errors);
      else showError(saveBox, { title: 'Error', detail: e.message });
    } finally {
      save.disabled = false;
    }
  } } });

  const element = el('section', { class: 'card wide', 'aria-labelledby': 'protocol-editor' },
    heading, el('p', { class: 'muted', text: 'Change a protocol and save it: a new name starts at v1, an existing one gets its next version. Stored versions never change.' }),
    el('div', { class: 'controls', role: 'group', 'aria-label': 'edit as' }, ...tabs), form, json,
    el('div', { class: 'controls' }, save), saveBox, saved);
  return {
    element,
    open(title, doc) {  // a stored document, which the form can always show
      heading.textContent = title;
      forget();
      saved.textContent = '';
      load(doc);
    },
    focusName: () => top.querySelector(attr('data-key', 'name'))?.focus(),
    dispose: () => {
      disposed = true;
      clearTimeout(drawing);
      hand?.dispose();
      hand = null;
    },
  };
}

// The pictures of a stored version's movements, shown on the cue screen beside the hand: each
// one shown, replaced from a PNG or JPEG file, or removed. Later versions take them over.
function picturesPanel(p, close) {
  const box = errorBox();
  const urls = [];  // blob URLs, freed when the panel goes
  const row = (m) => {
    const url = `/api/v1/protocols/${p.id}/movements/${encodeURIComponent(m.id)}/picture`;
    const who = `${m.id} ${m.name}`;
    const img = el('img', { class: 'thumb', alt: `the picture of ${who}`, hidden: true });
    const none = el('span', { class: 'muted', text: 'no picture' });
    const remove = el('button', { type: 'button', text: 'Remove', 'aria-label': `remove the picture of ${who}`, hidden: true });
    const shown = (has) => {
      img.hidden = remove.hidden = !has;
      none.hidden = has;
    };
    const show = async () => {
      const blob = await attempt(box, () => blobUrl(url));
      if (!blob) return;
      urls.push(blob);
      img.src = blob;
      shown(true);
    };
    const file = el('input', { type: 'file', accept: 'image/png,image/jpeg', 'aria-label': `a picture for ${who} (PNG or JPEG, at most 2 MB)`,
      on: { change: async (e) => {
        const f = e.target.files[0];
        e.target.value = '';
        const named = (e) => Object.assign(e, { where: who });  // which movement's file it was
        if (f && await attempt(box, () => api('PUT', url, f).catch((e) => { throw named(e); }))) await show();
      } } });
    remove.addEventListener('click', async () => {
      if (await attempt(box, () => api('DELETE', url)) !== undefined) shown(false);
    });
    shown(false);
    if (p.pictures?.includes(m.id)) show();
    return el('tr', {}, el('td', { text: who }), el('td', {}, img, none), el('td', {}, file, remove));
  };
  const element = el('section', { class: 'card wide', 'aria-labelledby': 'pictures-heading' },
    el('h3', { id: 'pictures-heading', text: `Pictures of ${p.name} v${p.version}` }),
    el('p', { class: 'muted', text: 'Each movement may have a picture (PNG or JPEG, at most 2 MB), shown to the participant beside the 3D hand. A new version of this protocol keeps the pictures of the movements it has.' }),
    box,
    el('table', {}, el('thead', {}, el('tr', {}, ...['Movement', 'Picture', 'Change'].map((t) => el('th', { text: t })))),
      el('tbody', {}, ...p.document.movements.map(row))),
    el('button', { type: 'button', text: 'Close the pictures', on: { click: () => close() } }));
  return { element, dispose: () => urls.forEach((u) => URL.revokeObjectURL(u)) };
}

export async function protocolsPage(main, mine) {
  const box = errorBox();
  const schemaBox = errorBox();
  const [protocols, schema] = await Promise.all([
    attempt(box, () => all('/api/v1/protocols')),
    attempt(schemaBox, () => api('GET', '/api/v1/schemas/protocol.schema.json'))]);
  if (!mine()) return () => {};
  const list = el('tbody');
  const edit = schema && editor(schema, async (p) => {
    const items = await attempt(box, () => all('/api/v1/protocols'));
    if (!mine()) return;
    if (items) renderList(items);
    edit.open(`Editing ${p.name} v${p.version}`, p.document);
  });
  const renderList = (items) => list.replaceChildren(...items.map((p) => el('tr', {},
    el('td', { text: `${p.name} v${p.version}` }), el('td', { text: p.document.title ?? '' }),
    el('td', { text: `${p.document.movements.length} movements × ${p.document.trials_per_movement} trials of ${p.document.trial_duration_s} s` }),
    el('td', {}, el('button', { type: 'button', text: 'Open', 'aria-label': `open ${p.name} v${p.version}`, disabled: !edit, on: { click: () => {
      edit.open(`Editing ${p.name} v${p.version}`, p.document);
      edit.element.scrollIntoView();
      edit.focusName();
    } } }),
    el('button', { type: 'button', text: 'Pictures', 'aria-label': `pictures of ${p.name} v${p.version}`, on: { click: () => openPictures(p.id) } })))));
  // One version's pictures at a time, read afresh (the list's copy may be older).
  let pictures = null;
  const pictureSlot = el('div');
  const closePictures = () => {
    pictures?.dispose();
    pictures = null;
    pictureSlot.replaceChildren();
  };
  const openPictures = async (id) => {
    const p = await attempt(box, () => api('GET', `/api/v1/protocols/${id}`));
    if (!p || !mine()) return;
    closePictures();
    pictures = picturesPanel(p, closePictures);
    pictureSlot.append(pictures.element);
    pictures.element.scrollIntoView();
    pictures.element.querySelector('input[type=file]')?.focus();
  };
  renderList(protocols ?? []);
  const fallback = protocols?.find((p) => p.name === 'shenoy2022') ?? protocols?.[0];
  const blank = { name: '', rate_hz: 100, trials_per_movement: 3, trial_duration_s: 5, movements: [] };
  main.replaceChildren(el('h2', { text: 'Protocols' }), box,
    el('table', {}, el('thead', {}, el('tr', {}, ...['Protocol', 'Title', 'Plan', 'Actions'].map((t) => el('th', { text: t })))), list),
    el('div', { class: 'controls' }, el('button', { type: 'button', text: 'New protocol from the default', disabled: !edit, on: { click: () => {
      edit.open(fallback ? `New protocol, from ${fallback.name} v${fallback.version}` : 'New protocol',
        fallback ? { ...fallback.document, name: '', title: '' } : blank);
      edit.focusName();
    } } })),
    pictureSlot, schemaBox, edit?.element ?? '');
  if (edit) edit.open(fallback ? `Editing ${fallback.name} v${fallback.version}` : 'New protocol', fallback?.document ?? blank);
  return () => {
    edit?.dispose();
    closePictures();
  };
}
