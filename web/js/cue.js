// The participant's cue screen (a second window; nothing to press but Full screen): the movement's
// name, its target posture drawn by the same hand, the trial number and a countdown — the
// get-ready time, then the hold — all from the session's live events; between trials, a rest
// and what comes next. The session id comes after the '#'; the token from the console that
// opened it. The words come first: the 3D hand loads after them.
import { api, authHeaders, blobUrl, token } from './api.js';
import { ServerClock, trialPhase } from './clock.js';
import { readEvents } from './sse.js';

const session = Number(location.hash.slice(1));
window.addEventListener('hashchange', () => location.reload());  // the console reused this window
const movement = document.getElementById('movement');
const trial = document.getElementById('trial');
const note = document.getElementById('target-note');
const countdown = document.getElementById('countdown');
const picture = document.getElementById('picture');
const clock = new ServerClock();
let ticker = null;

// The hand, once three.js has loaded; the posture it should show meanwhile.
let hand = null;
let posture = null;
import('./hand3d.js').then(({ HandView }) => {
  hand = new HandView(document.getElementById('hand'), { dark: true });
  hand.setHand('target', posture);
}).catch(() => {});
const showPosture = (points) => {
  posture = points;
  hand?.setHand('target', points);
};
// A movement's own picture (its protocol's, a PNG or JPEG), or none.
let pictureUrl = null;
const showPicture = (url, name) => {
  if (pictureUrl) URL.revokeObjectURL(pictureUrl);
  pictureUrl = url;
  picture.hidden = !url;
  picture.alt = url ? `a picture of ${name}` : '';
  if (url) picture.src = url;
  else picture.removeAttribute('src');
};

// Counts down in whole seconds on the server's clock: `phase(now)` gives the label and when it
// ends, or null when there is nothing left to count.
function count(phase) {
  clearInterval(ticker);
  const tick = () => {
    const p = phase(clock.now());
    const left = p ? (p.until - clock.now()) / 1000 : 0;
    countdown.textContent = left > 0 ? `${p.label} ${Math.ceil(left)}` : '';
    if (left <= 0 && !p?.more) clearInterval(ticker);
  };
  tick();
  ticker = setInterval(tick, 100);
}
const LABELS = { 'get ready': 'Get ready:', recording: 'Hold:' };
// A trial being recorded: its get-ready countdown, then the hold.
const countTrial = (r) => count((now) => {
  const { phase, until } = trialPhase(r, now);
  return phase === 'ended' ? null : { label: LABELS[phase], until, more: phase === 'get ready' };
});
const countTo = (untilMs, label) => count(() => (Number.isFinite(untilMs) ? { label, until: untilMs } : null));

const readPlan = () => clock.timed(() => api('GET', `/api/v1/sessions/${session}/plan`));
const trialsOf = (plan, id) => plan.trials.filter((t) => t.movement === id).length;

// Shows a movement of the plan: its name, trial number and target posture (or that it has
// none: never an invented one). `next`: between trials, as what comes next. A later call wins.
let shown = 0;
async function show(id, repetition, plan, next = false) {
  const mine = ++shown;
  plan ??= await readPlan();
  const item = plan.trials.find((t) => t.movement === id && t.repetition === repetition) ??
    plan.trials.find((t) => t.movement === id);
  if (!item || mine !== shown) return;
  const place = `trial ${repetition} of ${trialsOf(plan, id)}`;
  movement.textContent = next ? 'Rest' : item.name;
  trial.textContent = next ? `Next: ${item.movement} ${item.name}, ${place}` : `${item.movement}, ${place}`;
  note.textContent = item.target_deg ? (item.target_note ?? '')
    : item.picture ? 'No 3D target is defined for this movement: see its picture.'
      : 'No target posture is defined for this movement.';
  // Each on its own: a hand that cannot be drawn still shows the picture, and neither is the
  // previous movement's.
  const [drawn, url] = await Promise.all([
    item.target_deg ? api('POST', '/api/v1/hand-points', { posture_deg: item.target_deg, ...plan.hand }).catch(() => null) : null,
    item.picture ? blobUrl(item.picture).catch(() => null) : null]);
  if (mine !== shown) {
    if (url) URL.revokeObjectURL(url);
    return;
  }
  showPosture(drawn?.points_cm ?? null);
  showPicture(url, item.name);
}
const showing = (...args) => show(...args).catch(() => {});  // the next event tries again

// Between trials: the plan's next trial, or that the session's plan is done.
async function showNext() {
  const mine = ++shown;
  const plan = await readPlan();
  if (mine !== shown) return;
  if (plan.next) {
    await show(plan.next.movement, plan.next.repetition, plan, true);
  } else {
    movement.textContent = 'All trials are done';
    trial.textContent = note.textContent = '';
    showPosture(null);
    showPicture(null);
  }
}

// Opened (or back) in the middle of a trial: its movement and the rest of its countdown;
// between trials, what comes next. Read once the stream is open, so that nothing falls between.
let events = 0;  // cue and trial events so far: a later one knows better than the plan read
async function catchUp() {
  const before = events;
  const plan = await readPlan();
  if (events !== before) return;
  const r = plan.recorder;
  if (r?.recording && r.started_at_ms) {
    countTrial(r);  // at once: a trial event may end it while the posture loads
    await show(r.movement, r.repetition, plan);
  } else {
    await showNext();
  }
}

async function listen() {
  if (!token.get() || !session) {
    movement.textContent = 'Open this screen from the operator console.';
    return;
  }
  for (;;) {
    try {
      await readEvents(`/api/v1/sessions/${session}/live`, authHeaders(), ({ event, data }) => {
        if (event === 'cue' || event === 'trial') events += 1;
        if (event === 'hello') {
          catchUp().catch(() => {});
        } else if (event === 'cue') {  // the run's next trial: a rest first, between trials
          const resting = data.rest_ends_at_ms > clock.now();
          showing(data.movement, data.repetition, undefined, resting);
          if (resting) countTo(data.rest_ends_at_ms, 'Rest:');
          else countTo(data.starts_at_ms, 'Get ready:');
        } else if (event === 'trial' && data.status === 'recording') {
          showing(data.movement, data.repetition);
          countTrial(data);
        } else if (event === 'trial' && data.frames !== undefined) {  // it ended, whatever the countdown says
          clearInterval(ticker);
          countdown.textContent = ['review', 'done'].includes(data.status) ? 'Thank you' : '';
          showNext().catch(() => {});
        } else if (event === 'trial' && data.status === 'rejected') {  // recorded again: it comes next
          showNext().catch(() => {});
        }  // an acceptance or a note: nothing the participant needs to see
      });
    } catch {
      // the server went away: try again
    }
    await new Promise((r) => setTimeout(r, 1000));
  }
}
listen();

// Full screen from the button or F; the button hides itself there.
const full = document.getElementById('full-screen');
const toggleFull = () => (document.fullscreenElement ? document.exitFullscreen() : document.documentElement.requestFullscreen()).catch(() => {});
full.addEventListener('click', toggleFull);
document.addEventListener('keydown', (e) => {
  if (e.key.toLowerCase() === 'f' && !e.ctrlKey && !e.metaKey && !e.altKey && !e.repeat) toggleFull();
});
document.addEventListener('fullscreenchange', () => { full.hidden = Boolean(document.fullscreenElement); });
