// The participant's cue screen (a second window, no controls): the movement's name, its target
// posture drawn by the same hand, the trial number and a countdown, all from the session's live
// events; between trials, what comes next. The session id comes after the '#'; the token from
// the console that opened it. The words come first: the 3D hand loads after them.
import { api, authHeaders, token } from './api.js';
import { endsAtMs, ServerClock } from './clock.js';
import { readEvents } from './sse.js';

const session = Number(location.hash.slice(1));
window.addEventListener('hashchange', () => location.reload());  // the console reused this window
const movement = document.getElementById('movement');
const trial = document.getElementById('trial');
const note = document.getElementById('target-note');
const countdown = document.getElementById('countdown');
const clock = new ServerClock();
let ticker = null;

// The hand, once three.js has loaded; the posture it should show meanwhile.
let hand = null;
let posture = null;
import('./hand3d.js').then(({ HandView }) => {
  hand = new HandView(document.getElementById('hand'));
  hand.setHand('target', posture);
}).catch(() => {});
const showPosture = (points) => {
  posture = points;
  hand?.setHand('target', points);
};

// Counts down to `endsMs` on the server's clock, in whole seconds.
function count(endsMs, label) {
  clearInterval(ticker);
  if (!Number.isFinite(endsMs)) return;
  const tick = () => {
    const left = clock.secondsUntil(endsMs);
    countdown.textContent = left > 0 ? `${label} ${Math.ceil(left)}` : '';
    if (left <= 0) clearInterval(ticker);
  };
  tick();
  ticker = setInterval(tick, 100);
}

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
  note.textContent = item.target_deg ? (item.target_note ?? '') : 'No target posture is defined for this movement.';
  if (!item.target_deg) {
    showPosture(null);
    return;
  }
  const { points_cm: points } = await api('POST', '/api/v1/hand-points', { posture_deg: item.target_deg });
  if (mine === shown) showPosture(points);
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
    count(endsAtMs(r), 'Hold:');  // at once: a trial event may end it while the posture loads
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
        } else if (event === 'cue') {
          showing(data.movement, data.repetition);
          count(data.starts_at_ms, 'Get ready:');
        } else if (event === 'trial' && data.status === 'recording') {
          showing(data.movement, data.repetition);
          count(endsAtMs(data), 'Hold:');
        } else if (event === 'trial') {  // it ended, whatever the countdown says
          clearInterval(ticker);
          countdown.textContent = data.status === 'done' ? 'Thank you' : '';
          showNext().catch(() => {});
        }
      });
    } catch {
      // the server went away: try again
    }
    await new Promise((r) => setTimeout(r, 1000));
  }
}
listen();
