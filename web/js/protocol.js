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
// even when empty, so that the server names the field. A checkbox's text is 'true', 'false' or
// '' (left out: the schema's default).
export function valueOfField(field, raw, pointer) {
  const text = String(raw ?? '').trim();
  if (field.widget === 'checkbox') return text === 'true' ? true : text === 'false' ? false : undefined;
  if (field.widget === 'number') {
    if (text !== '' && !Number.isFinite(Number(text))) throw new FieldError(pointer, 'is not a number');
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

// The form's state from a document: every value as the text its input shows. Throws FieldError
// for what the form cannot show as it is (a field it does not have, a value of another type), so
// that nothing is changed or lost on the way.
export function formOf(fields, doc) {
  const isObject = (v) => typeof v === 'object' && v !== null && !Array.isArray(v);
  const read = (list, object, at) => {
    if (!isObject(object)) throw new FieldError(at || '/', 'is not an object');
    const known = new Map(list.map((f) => [f.key, f]));
    const out = {};
    for (const [key, v] of Object.entries(object)) {
      const f = known.get(key);
      if (!f) throw new FieldError(`${at}/${key}`, 'is not a field of the form');
      const fits = f.widget === 'number' ? typeof v === 'number'
        : f.widget === 'checkbox' ? typeof v === 'boolean'
          : f.widget === 'select' ? f.spec.enum.includes(v) : typeof v === 'string';
      if (!fits) throw new FieldError(`${at}/${key}`, `cannot be shown in the form: ${JSON.stringify(v)}`);
    }
    for (const f of list) out[f.key] = object[f.key] === undefined ? '' : String(object[f.key]);
    return out;
  };
  const angles = fields.angles.map((key) => ({ key, widget: 'number' }));
  if (!isObject(doc)) throw new FieldError('/', 'is not an object');
  const { movements: list = [], ...rest } = doc;
  const values = read(fields.protocol, rest, '');
  if (!Array.isArray(list)) throw new FieldError('/movements', 'is not a list');
  const movements = list.map((m, i) => {
    if (!isObject(m)) throw new FieldError(`/movements/${i}`, 'is not an object');
    const { target_deg: target = {}, ...own } = m;
    const angleText = read(angles, target, `/movements/${i}/target_deg`);
    return { ...read(fields.movement, own, `/movements/${i}`),
      target_deg: Object.fromEntries(Object.entries(angleText).filter(([, v]) => v !== '')) };
  });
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
