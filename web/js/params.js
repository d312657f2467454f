// Job parameter forms from JSON Schema: which widget a parameter gets, and what its raw state
// means (undefined: leave it out, so the server fills in the SPEC default).

// 'select' (an enum), 'checkbox', 'number', 'text' (a string) or 'json' (anything else).
export function widgetOf(p) {
  const type = Array.isArray(p.type) ? p.type.find((t) => t !== 'null') : p.type;
  if (p.enum) return 'select';
  if (type === 'boolean') return 'checkbox';
  if (type === 'number' || type === 'integer') return 'number';
  if (type === 'string') return 'text';
  return 'json';
}

// raw: a select's option value (JSON text), a checkbox's checked, an input's or a textarea's
// text. Throws SyntaxError (with the parameter's name) for JSON that does not parse.
export function valueOf(name, p, raw) {
  switch (widgetOf(p)) {
    case 'select': {
      const v = JSON.parse(raw);
      return v === p.default ? undefined : v;
    }
    case 'checkbox':
      return raw === (p.default === true) ? undefined : raw;
    case 'number':
      return raw === '' || Number(raw) === p.default ? undefined : Number(raw);
    case 'text':
      return raw.trim() ? raw.trim() : undefined;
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
