// Server-Sent Events read through fetch, so the stream carries the Authorization header
// (EventSource cannot send one, and a token must never go into a URL).

// Splits a growing text buffer into complete events. Returns [events, rest]: each event is
// {event, data} with data parsed as JSON (or left as text); comments (": …") are skipped.
export function parseEvents(buffer) {
  const events = [];
  let start = 0;
  for (let end; (end = buffer.indexOf('\n\n', start)) !== -1; start = end + 2) {
    let event = 'message';
    const data = [];
    for (const line of buffer.slice(start, end).split('\n')) {
      if (line.startsWith(':')) continue;
      const colon = line.indexOf(':');
      const field = colon === -1 ? line : line.slice(0, colon);
      const value = colon === -1 ? '' : line.slice(colon + 1).replace(/^ /, '');
      if (field === 'event') event = value;
      else if (field === 'data') data.push(value);
    }
    if (data.length === 0) continue;
    const text = data.join('\n');
    let parsed = text;
    try {
      parsed = JSON.parse(text);
    } catch {
      // not JSON: kept as text
    }
    events.push({ event, data: parsed });
  }
  return [events, buffer.slice(start)];
}

// Reads `url` as an event stream until `signal` aborts; onEvent({event, data}) for each.
// Resolves when the stream ends; rejects with the HTTP error of a refused request.
export async function readEvents(url, headers, onEvent, signal) {
  const response = await fetch(url, { headers, signal });
  if (!response.ok) throw new Error(`${url}: HTTP ${response.status}`);
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = '';
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    let events;
    [events, buffer] = parseEvents(buffer + value);
    events.forEach(onEvent);
  }
}
