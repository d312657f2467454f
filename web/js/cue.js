// The participant's cue screen (a second window, no controls): the movement's name, its target
// posture drawn by the same hand, the trial number and a countdown, all from the session's live
// events. The session id comes after the '#'; the token from the console that opened it.
import { api, authHeaders, token } from './api.js';
import { endsAtMs, ServerClock } from './clock.js';
import { HandView } from './hand3d.js';
import { readEvents } from './sse.js';

const session = Number(location.hash.slice(1));
window.addEventListener('hashchange', () => location.reload());  // the console reused this window
const movement = document.getElementById('movement');
const trial = document.getElementById('trial');
const countdown = document.getElementById('countdown');
const hand = new HandView(document.getElementById('hand'));
const clock = new ServerClock();
let ticker = null;

// Counts down to `endsMs` on the server's clock, in whole seconds.
function count(endsMs, label) {
  clearInterval(ticker);
  const tick = () => {
    const left = clock.secondsUntil(endsMs);
    countdown.textContent = left > 0 ? `${label} ${Math.ceil(left)}` : '';
    if (left <= 0) clearInterval(ticker);
  };
  tick();
  ticker = setInterval(tick, 100);
}

const readPlan = () => clock.timed(() => api('GET', `/api/v1/sessions/${session}/plan`));

// Shows a movement of the plan: its name, trial number and target posture.
async function show(id, repetition, plan) {
  plan ??= await readPlan();
  const item = plan.trials.find((t) => t.movement === id && t.repetition === repetition) ??
    plan.trials.find((t) => t.movement === id);
  if (!item) return;
  movement.textContent = item.name;
  trial.textContent = `${item.movement}, trial ${repetition} of ${plan.trials.filter((t) => t.movement === id).length}`;
  const { points_cm: points } = await api('POST', '/api/v1/hand-points', { posture_deg: item.target_deg });
  hand.setHand('target', points);
}

async function listen() {
  if (!token.get() || !session) {
    movement.textContent = 'Open this screen from the operator console.';
    return;
  }
  for (;;) {
    try {
      // Opened (or back) in the middle of a trial: the rest of its countdown.
      const plan = await readPlan();
      const r = plan.recorder;
      if (r?.recording && r.started_at_ms) {
        show(r.movement, r.repetition, plan);
        count(endsAtMs(r), 'Hold:');
      }
      await readEvents(`/api/v1/sessions/${session}/live`, authHeaders(), ({ event, data }) => {
        if (event === 'cue') {
          show(data.movement, data.repetition);
          count(data.starts_at_ms, 'Get ready:');
        } else if (event === 'trial' && data.status === 'recording') {
          show(data.movement, data.repetition);
          count(endsAtMs(data), 'Hold:');
        } else if (event === 'trial') {  // it ended, whatever the countdown says
          clearInterval(ticker);
          countdown.textContent = data.status === 'done' ? 'Thank you' : '';
        }
      });
    } catch {
      // the server went away: try again
    }
    await new Promise((r) => setTimeout(r, 1000));
  }
}
listen();
