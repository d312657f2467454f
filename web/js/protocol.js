// The protocol form, from protocol.schema.json: which fields it has, what their text means, and
// which field a problem's JSON pointer names. No DOM here, so it is unit-tested under Node.
import { widgetOf } from './params.js';

// The schema's fields: the protocol's own (but its movements), a movement's (but its target
// posture), and the target posture's joint angles.
export function fieldsOf(schema) {
  const list = (object, skip) => Object.entries(object.properties)
    .filter(([key]) => key !== skip)
    .map(([key, spec]) => ({ key, spec, required: (object.required ?? []).includes(key), widget: widgetOf(spec) }));
  const movement = schema.definitions.movement;
  return {
    protocol: list(schema, 'movements'),
    movement: list(movement, 'target_deg'),
    angles: Object.keys(movement.properties.target_deg.properties),
  };
}

export const labelOf = (key) => key.replace(/_deg$/, ' (°)').replace(/_hz$/, ' (Hz)').replace(/_s$/, ' (s)').replaceAll('_', ' ');

// A problem with what was typed, found before asking the server; `pointer` as the server's.
export class FieldError extends Error {
  constructor(pointer, message) {
    super(message);
    this.pointer = pointer;
  }
}

// What a field's text means: undefined leaves it out of the document. A required text is sent
// even when empty, so that the server names the field; a number that does not parse is refused
// here (`bad`: the browser's own verdict on a number input).
export function valueOfField(field, raw, pointer, bad = false) {
  const text = String(raw ?? '').trim();
  if (field.widget === 'number') {
    if (bad || (text !== '' && !Number.isFinite(Number(text)))) throw new FieldError(pointer, 'is not a number');
    if (text === '') {
      if (field.required) throw new FieldError(pointer, 'is required');
      return undefined;
    }
    return Number(text);
  }
  if (text === '' && !field.required) return undefined;
  return text;
}

// A protocol document from the form's state: `values` maps the protocol's keys to raw text,
// each row of `movements` maps a movement's keys to raw text and holds `target_deg` (name →
// raw text). Throws FieldError for the first field that cannot be read.
export function documentOf(fields, values, movements) {
  const doc = {};
  const put = (into, field, raw, pointer) => {
    const v = valueOfField(field, raw, pointer);
    if (v !== undefined) into[field.key] = v;
  };
  for (const f of fields.protocol) put(doc, f, values[f.key], `/${f.key}`);
  doc.movements = movements.map((row, i) => {
    const m = {};
    for (const f of fields.movement) put(m, f, row[f.key], `/movements/${i}/${f.key}`);
    const target = {};
    for (const name of fields.angles)
      put(target, { key: name, widget: 'number', required: false }, row.target_deg?.[name], `/movements/${i}/target_deg/${name}`);
    if (Object.keys(target).length) m.target_deg = target;
    return m;
  });
  return doc;
}

// The form's state from a document: every value as the text its input shows.
export function formOf(fields, doc) {
  const text = (v) => (v === undefined || v === null ? '' : String(v));
  const values = Object.fromEntries(fields.protocol.map((f) => [f.key, text(doc[f.key])]));
  const movements = (doc.movements ?? []).map((m) => ({
    ...Object.fromEntries(fields.movement.map((f) => [f.key, text(m[f.key])])),
    target_deg: Object.fromEntries(Object.entries(m.target_deg ?? {}).map(([k, v]) => [k, text(v)])),
  }));
  return { values, movements };
}

// Where a JSON pointer (RFC 6901) points in the form: a protocol field, a movement (its row and
// maybe a field, maybe an angle of its target), or the whole document.
export function locate(pointer) {
  const parts = String(pointer ?? '').split('/').slice(1).map((p) => p.replaceAll('~1', '/').replaceAll('~0', '~'));
  if (parts[0] === 'movements' && parts.length > 1 && /^\d+$/.test(parts[1]))
    return { row: Number(parts[1]), key: parts[2], angle: parts[2] === 'target_deg' ? parts[3] : undefined };
  return { key: parts[0] || undefined };
}
