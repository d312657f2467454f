// The REST API from the browser: the token lives in this tab's sessionStorage (copied to the
// cue window it opens), is sent as a bearer header, and never goes into a URL.
const KEY = 'handlab.token';

export const token = {
  get: () => sessionStorage.getItem(KEY),
  set: (t) => sessionStorage.setItem(KEY, t),
  clear: () => sessionStorage.removeItem(KEY),
};

export function authHeaders() {
  const t = token.get();
  return t ? { Authorization: `Bearer ${t}` } : {};
}

// An error the API answered with (application/problem+json): title, detail and, for bad input,
// the JSON pointer or field it names.
export class ApiError extends Error {
  constructor(status, problem) {
    super(problem.detail || problem.title || `HTTP ${status}`);
    this.status = status;
    this.title = problem.title || `HTTP ${status}`;
    this.detail = problem.detail || '';
    this.where = problem.pointer || problem.field || '';
    this.errors = problem.errors ?? [];  // a bad body's causes: [{pointer, detail}]
  }
}

// JSON in (or a file, sent as its own type), JSON out (null for 204); throws ApiError.
export async function api(method, path, body) {
  const headers = authHeaders();
  const init = { method, headers };
  if (body instanceof Blob) {
    headers['Content-Type'] = body.type;
    init.body = body;
  } else if (body !== undefined) {
    headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const response = await fetch(path, init);
  if (response.status === 204) return null;
  const text = await response.text();
  let data = null;
  try {
    data = text ? JSON.parse(text) : null;
  } catch {
    data = { title: `HTTP ${response.status}`, detail: text };
  }
  if (!response.ok) throw new ApiError(response.status, data || {});
  return data;
}

// A binary resource (a figure, a download) as a blob URL, fetched with the token; `progress`,
// if given, hears the bytes received so far as they come.
export async function blobUrl(path, progress) {
  const response = await fetch(path, { headers: authHeaders() });
  if (!response.ok) throw new ApiError(response.status, await response.json().catch(() => ({})));
  if (!progress || !response.body) return URL.createObjectURL(await response.blob());
  const parts = [];
  let bytes = 0;
  for (const reader = response.body.getReader(); ;) {
    const { done, value } = await reader.read();
    if (done) break;
    parts.push(value);
    bytes += value.length;
    progress(bytes);
  }
  return URL.createObjectURL(new Blob(parts, { type: response.headers.get('Content-Type') ?? '' }));
}

// Shows an error's title and detail in `where` (an element beside the control that caused it).
export function showError(where, error) {
  where.hidden = false;
  where.replaceChildren();
  const title = document.createElement('strong');
  title.textContent = error.title || 'Error';
  where.append(title, ` ${error.detail || error.message}${error.where ? ` (at ${error.where})` : ''}`);
}

// Every page of a list.
export async function all(path) {
  const items = [];
  for (let after = 0; ;) {
    const page = await api('GET', `${path}${path.includes('?') ? '&' : '?'}after=${after}&limit=500`);
    items.push(...page.items);
    if (page.next_after == null) return items;
    after = page.next_after;
  }
}

export function clearError(where) {
  where.hidden = true;
  where.replaceChildren();
}
