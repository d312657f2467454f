// Small DOM helpers shared by the pages.
import { ApiError, blobUrl, clearError, showError } from './api.js';

// An element with attributes (`on`: listeners, `text`: its text; false/null/undefined: left
// out; true: present) and children.
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'on') Object.entries(v).forEach(([ev, f]) => e.addEventListener(ev, f));
    else if (k === 'text') e.textContent = v;
    else if (v !== false && v !== undefined && v !== null) e.setAttribute(k, v === true ? '' : v);
  }
  e.append(...children);
  return e;
}

export const errorBox = () => el('p', { class: 'error', role: 'alert', hidden: true });

// Runs an action, showing its error in `box`; returns its result or undefined.
export async function attempt(box, action) {
  clearError(box);
  try {
    return await action();
  } catch (e) {
    showError(box, e instanceof ApiError ? e : { title: 'Error', detail: e.message });
    return undefined;
  }
}

// A link that fetches `path` with the token and saves it as `name`, saying how much has come
// while it downloads (a session's wide CSV is tens of megabytes); a second click meanwhile waits.
export function download(label, path, name, box) {
  const a = el('a', { href: '#', download: name, text: label, class: 'download' });
  const progress = el('span', { class: 'muted progress-bytes' });  // seen, not read out at each step
  const said = el('span', { class: 'sr-only', 'aria-live': 'polite' });  // its start and end
  a.addEventListener('click', async (e) => {
    e.preventDefault();
    if (a.getAttribute('aria-disabled') === 'true') return;
    a.setAttribute('aria-disabled', 'true');
    said.textContent = `downloading ${label}`;
    progress.textContent = ' (downloading…)';
    let shownAt = 0;
    const href = await attempt(box, () => blobUrl(path, (bytes) => {
      if (Date.now() - shownAt < 500) return;
      shownAt = Date.now();
      progress.textContent = ` (${(bytes / 1e6).toFixed(1)} MB…)`;
    }));
    a.removeAttribute('aria-disabled');
    progress.textContent = '';
    said.textContent = href ? `${label} downloaded` : '';
    if (!href) return;
    const save = el('a', { href, download: name });
    save.click();
    setTimeout(() => URL.revokeObjectURL(href), 10000);
  });
  return el('span', {}, a, progress, said, ' ');
}

// A stored UTC time as this browser's local date and time.
export const localTime = (iso) => (iso ? new Date(iso).toLocaleString([], { dateStyle: 'medium', timeStyle: 'short' }) : '');
