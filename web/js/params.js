// Job parameter forms from JSON Schema: which widget a parameter gets, its label and help, and
// what its raw state means (undefined: leave it out, so the server fills in the default).

const typeOf = (p) => (Array.isArray(p.type) ? p.type.find((t) => t !== 'null') : p.type);
const nullable = (p) => Array.isArray(p.type) && p.type.includes('null');

// 'select' (an enum), 'checkbox', 'number', 'text' (a string), 'choices' (a set of an enum's
// values), 'list' (numbers or strings, comma-separated), 'object' (its own fields) or 'json'
// (anything else: typed as JSON).
export function widgetOf(p) {
  const type = typeOf(p);
  if (p.enum) return 'select';
  if (type === 'boolean') return 'checkbox';
  if (type === 'number' || type === 'integer') return 'number';
  if (type === 'string') return 'text';
  if (type === 'array' && p.items?.enum) return 'choices';
  if (type === 'array' && ['number', 'integer', 'string'].includes(typeOf(p.items ?? {}))) return 'list';
  if (type === 'object' && p.properties) return 'object';
  return 'json';
}

// A parameter's label: its schema's title, else its name.
export const labelOf = (name, p) => p.title ?? name;

// What a parameter's default is, as help beside it ("" when it has none).
export function defaultText(p) {
  if (p.default === undefined) return '';
  if (p.default === null) return 'default: none';
  if (Array.isArray(p.default)) return `default: ${p.default.join(', ')}`;
  return `default: ${typeof p.default === 'object' ? JSON.stringify(p.default) : p.default}`;
}

// raw: a select's option value (JSON text), a checkbox's checked, a number's {value, none}
// (none: the box for null is ticked) or its text, the ticked values of choices, an input's or
// a textarea's text; an object's raw is what its fields read (left out when nothing is set).
// A value equal to the default is left out, so the server fills it in. Throws SyntaxError (with
// the parameter's name) for what does not parse.
export function valueOf(name, p, raw) {
  switch (widgetOf(p)) {
    case 'select': {
      const v = JSON.parse(raw);
      return v === p.default ? undefined : v;
    }
    case 'checkbox':
      return raw === (p.default === true) ? undefined : raw;
    case 'number': {
      const { value, none } = typeof raw === 'object' ? raw : { value: raw, none: false };
      if (none && nullable(p)) return p.default === null ? undefined : null;
      if (value === '') return undefined;
      const v = Number(value);
      if (!Number.isFinite(v)) throw new SyntaxError(`${name}: '${value}' is not a number`);
      return v === p.default ? undefined : v;
    }
    case 'text':
      return raw.trim() ? raw.trim() : undefined;
    case 'choices': {
      const same = Array.isArray(p.default) && p.default.length === raw.length && p.default.every((v) => raw.includes(v));
      return same ? undefined : p.items.enum.filter((v) => raw.includes(v));  // in the schema's order
    }
    case 'list': {
      if (!raw.trim()) return undefined;
      const numeric = typeOf(p.items) !== 'string';
      const v = raw.split(',').map((x) => x.trim()).filter((x) => x !== '').map((x) => {
        if (!numeric) return x;
        const n = Number(x);
        if (!Number.isFinite(n)) throw new SyntaxError(`${name}: '${x}' is not a number`);
        return n;
      });
      return JSON.stringify(v) === JSON.stringify(p.default) ? undefined : v;
    }
    case 'object':
      return Object.keys(raw).length ? raw : undefined;
    default:
      if (!raw.trim()) return undefined;
      try {
        return JSON.parse(raw);
      } catch (e) {
        throw new SyntaxError(`${name}: ${e.message}`);
      }
  }
}

// The last frame at or before time t (times ascending), searching on from frame `from`.
export function frameAt(times, t, from = 0) {
  let f = Math.max(0, Math.min(from, times.length - 1));
  while (f > 0 && times[f] > t) --f;
  while (f < times.length - 1 && times[f + 1] <= t) ++f;
  return f;
}
