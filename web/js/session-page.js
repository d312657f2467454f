// The session runner: boresight, the plan's trials with their get-ready countdown, an explicit
// verdict on each (Accept, or Repeat after a confirmation), a run of the whole plan, and the live
// hand. Every button is enabled only when it applies; each error shows beside its control.
import { api, authHeaders } from './api.js';
import { attempt, download, el, errorBox, localTime } from './dom.js';
import { ServerClock, trialPhase } from './clock.js';
import { HandView } from './hand3d.js';
import { healthSummary, stationHealth } from './health.js';
import { FINGERS, planTrial, trialName } from './names.js';
import { readEvents } from './sse.js';
import { StripChart } from './strip.js';

const ACTIVE_RUN = ['running', 'review', 'paused'];

const duration = (s) => {
  const m = Math.floor(s / 60);
  return `${Math.floor(m / 60)}:${String(m % 60).padStart(2, '0')}:${String(Math.floor(s % 60)).padStart(2, '0')}`;
};

// The plan's attempts, newest first, each with its item (movement, name, repetition).
const attemptsOf = (plan) => (plan?.trials ?? [])
  .flatMap((t) => t.attempts.map((a) => ({ ...a, movement: t.movement, name: t.name, repetition: t.repetition })))
  .sort((a, b) => b.trial_id - a.trial_id);

// What a trial's quality was: frames, rate, drops, damaged records, stations that went missing.
function qualityOf(t) {
  const expected = t.frame_count;
  const missing = (t.station_counts ?? []).map((n, i) => [i + 1, n]).filter(([, n]) => n < expected);
  return `${t.frame_count} frames at ${Number(t.measured_rate_hz ?? 0).toFixed(1)} Hz, ` +
    `${t.dropped_frames} dropped, ${t.damaged_records} damaged, ` +
    (missing.length === 0 ? 'all 16 stations'
      : `station ${missing.map(([s, n]) => `${s} in ${n} of ${expected} frames`).join(', station ')}`);
}

export async function sessionPage(main, id) {
  const base = `/api/v1/sessions/${id}`;
  // Each error beside the controls it came from; a refresh must not wipe an action's error.
  const boresightBox = errorBox();
  const trialBox = errorBox();
  const runBox = errorBox();
  const exportBox = errorBox();
  const refreshBox = errorBox();  // the page's own reads
  const heading = el('h2', { text: `Session ${id}` });
  const summary = el('p', { class: 'session-summary' });
  const trackerLine = el('p', { class: 'tracker' });
  const trackerNews = el('p', { class: 'sr-only', 'aria-live': 'polite' });
  const boresightLine = el('p');
  const stageLines = [el('p', { class: 'stage muted' }), el('p', { class: 'stage muted' })];
  const countdown = el('div', { class: 'countdown', role: 'timer' });  // a timer is not read out at every tick
  const status = el('p', { class: 'quality', 'aria-live': 'polite' });
  const progress = el('p', { class: 'progress' });
  const runLine = el('p', { class: 'run-state' });
  const planList = el('ol', { class: 'plan', tabindex: 0, 'aria-label': 'the trials of the plan' });
  const frameLine = el('p', { class: 'muted frames', text: 'no live frames yet' });
  const healthLine = el('p', { class: 'health', text: 'Sensor health: waiting for a second of frames' });
  const stationList = el('ol', { class: 'stations', 'aria-label': 'each station\'s health in the last second' });
  const gapLine = el('p', { class: 'target-gap' });  // how far the hand is from the target
  const handBox = el('div', { class: 'hand', 'data-frames-drawn': '0' });
  const chartBox = el('div', { class: 'chart' });
  const finger = el('select', { 'aria-label': 'finger for the strip chart' }, ...Object.keys(FINGERS).map((f) => el('option', { text: f })));
  const clock = new ServerClock();
  let plan = null;
  let run = { state: 'none' };
  let session = null;
  let summarised = 0;  // the trial in review whose quality the status line shows

  // ---- the countdown: a trial's get-ready time and recording, or the run's rest ----
  let ticker = null;
  let counting = null;  // what the countdown is for
  const countFor = (key, text) => {
    if (counting === key) return;
    clearInterval(ticker);
    counting = key;
    const tick = () => { countdown.textContent = text(clock.now()); };
    tick();
    ticker = setInterval(tick, 100);
  };
  const countTrial = (r) => countFor(`trial ${r.trial_id}`, (now) => {
    const { phase, until } = trialPhase(r, now);
    const left = (until - now) / 1000;
    if (phase === 'get ready') return `Get ready: ${r.movement} in ${Math.ceil(left)} s`;
    return phase === 'recording' ? `Recording ${r.movement}: ${left.toFixed(1)} s` : '';
  });
  const countRest = (cue) => countFor(`cue ${cue.starts_at_ms}`, (now) => {
    const left = (cue.rest_ends_at_ms - now) / 1000;
    return left > 0 ? `Rest: next ${cue.movement} in ${Math.ceil(left)} s` : '';
  });
  const stopCount = () => {
    clearInterval(ticker);
    counting = null;
    countdown.textContent = '';
  };

  // ---- controls ----
  const act = (box, action) => attempt(box, action).then(refresh);
  const button = (text, key, action, cls = '', box = trialBox) => el('button', {
    type: 'button', class: `big ${cls}`, 'aria-keyshortcuts': key, text: `${text} `,
    on: { click: () => act(box, action) },
  }, el('kbd', { text: key }));
  const verdict = (trialId, what) => api('POST', `/api/v1/trials/${trialId}/${what}`);
  // The trial a verdict is for: the newest waiting for review.
  const inReview = () => attemptsOf(plan).find((a) => a.status === 'review');
  const last = () => attemptsOf(plan)[0];
  const start = button('Start next', 'N', () => api('POST', `${base}/trials/next`), 'primary');
  const stop = button('Stop', 'S', () => api('POST', `${base}/trials/stop`));
  const accept = button('Accept', 'A', () => verdict(inReview().trial_id, 'accept'));
  // An event mark in the trial being recorded: its label, at the server's now (BIDS events).
  const markLabel = el('input', { type: 'text', id: `mark-${id}`, value: 'mark', maxlength: 200, class: 'mark-label' });
  let recordingTrial = null;  // the trial being recorded, as the live stream or the plan says
  const mark = button('Mark', 'M', () => api('POST', `/api/v1/trials/${recordingTrial}/events`,
    { label: markLabel.value.trim() || 'mark' }));
  const marks = el('ul', { class: 'marks', 'aria-live': 'polite', 'aria-label': 'event marks of the trial' });
  // Repeat asks first: it rejects an attempt. In a run, the run records it again.
  const confirmBox = el('div', { class: 'confirm', hidden: true, role: 'group', 'aria-label': 'confirm the repeat' });
  const repeat = el('button', {
    type: 'button', class: 'big', 'aria-keyshortcuts': 'R', text: 'Repeat… ',
    on: { click: () => askRepeat() },
  }, el('kbd', { text: 'R' }));
  const askRepeat = () => {
    const t = last();
    if (!t) return;
    const yes = el('button', { type: 'button', class: 'primary', text: 'Yes, repeat',
      on: { click: () => {
        repeat.focus();
        confirmBox.hidden = true;
        act(trialBox, () => (ACTIVE_RUN.includes(run.state) ? verdict(t.trial_id, 'reject') : api('POST', `${base}/trials/repeat`)));
      } } });
    const no = el('button', { type: 'button', text: 'Cancel', on: { click: () => { confirmBox.hidden = true; repeat.focus(); } } });
    confirmBox.replaceChildren(el('p', { text: `Repeat ${trialName(t)}? It is rejected and recorded again as a new attempt.` }), yes, no);
    confirmBox.hidden = false;
    yes.focus();
  };

  const rest = el('input', { type: 'number', min: 0, max: 600, step: 0.5, value: 3, id: `rest-${id}`, class: 'rest' });
  const runPlan = button('Run the plan', 'P', () => api('POST', `${base}/run`, { rest_s: Number(rest.value) }), '', runBox);
  const pause = button('Pause', 'U', () => api('POST', `${base}/run/pause`), '', runBox);
  const resume = button('Resume', 'E', () => api('POST', `${base}/run/resume`), '', runBox);
  const abortRun = el('button', { type: 'button', class: 'big', text: 'Abort run',  // no key: it rejects a trial
    on: { click: () => act(runBox, () => api('POST', `${base}/run/abort`)) } });

  const capture = (stage) => el('button', {
    type: 'button', class: 'big', text: `Capture stage ${stage}`,
    on: { click: () => attempt(boresightBox, () => api('POST', `${base}/boresights/capture`, { stage })).then((b) => {
      if (b) {  // when, and how still each station of the stage was against the limit
        const moved = b.moved_deg.map((m, i) => [i + 1, m]).filter(([, m]) => m !== null);
        const worst = moved.reduce((w, s) => (s[1] > w[1] ? s : w), [0, -1]);
        stageLines[stage - 1].textContent = `Stage ${stage} captured at ${new Date(b.captured_at).toLocaleTimeString()}: ` +
          `${moved.length} stations held within ${worst[1].toFixed(2)}° (station ${worst[0]} moved most; limit ${b.max_motion_deg}°)` +
          (b.skipped_frames ? `, ${b.skipped_frames} of ${b.frames} frames left out` : '') + '.';
      }
      return refresh();
    }) },
  });

  // ---- the plan ----
  const noteEditor = (a) => {
    const input = el('input', { type: 'text', maxlength: 2000, value: a.note ?? '', 'aria-label': `note on ${trialName(a)}` });
    const save = el('button', { type: 'submit', text: 'Save note' });
    const box = errorBox();
    const form = el('form', { class: 'note' }, input, save, box);
    form.addEventListener('submit', async (e) => {
      e.preventDefault();
      if (!(await attempt(box, () => api('PATCH', `/api/v1/trials/${a.trial_id}`, { note: input.value })))) return;
      planList.focus();  // written: the plan may be drawn again, with the note
      await refresh();
    });
    return form;
  };
  let shownPlan = '';
  let shownCurrent = null;
  const drawPlan = () => {
    const key = JSON.stringify(plan.trials);
    // Not while a note is being written there; not when nothing changed.
    const writing = planList.contains(document.activeElement) && document.activeElement.closest('form.note, details[open]');
    if (key === shownPlan || writing) return;
    shownPlan = key;
    const recording = plan.recorder?.recording ? plan.recorder.trial_id : null;
    const isCurrent = (t) => t.attempts.some((a) => a.trial_id === recording || a.status === 'review') ||
      (!recording && !inReview() && plan.next && t.movement === plan.next.movement && t.repetition === plan.next.repetition);
    let current = null;
    planList.replaceChildren(...plan.trials.map((t) => {
      const newest = t.attempts[t.attempts.length - 1];
      const row = el('li', { class: `status-${t.status.replace(' ', '-')}` },
        el('span', { class: 'what', text: `${trialName(t)}: ${t.status}${t.attempts.length > 1 ? ` (${t.attempts.length} attempts)` : ''}` }),
        ...t.attempts.filter((a) => a.status !== 'recording').flatMap((a) => [' ',
          el('a', { href: `#/trial/${a.trial_id}`, text: `replay attempt ${a.attempt}`, 'aria-label': `replay attempt ${a.attempt} of ${t.movement} trial ${t.repetition}` })]),
        newest && newest.status !== 'recording' && newest.status !== 'interrupted'
          ? el('span', { class: 'row-actions' },
            ['review', 'rejected'].includes(newest.status) ? el('button', { type: 'button', text: 'Accept', 'aria-label': `accept ${trialName({ ...t, ...newest })}`,
              on: { click: () => act(trialBox, () => verdict(newest.trial_id, 'accept')) } }) : '',
            ['review', 'done'].includes(newest.status) ? el('button', { type: 'button', text: 'Reject', 'aria-label': `reject ${trialName({ ...t, ...newest })}`,
              on: { click: () => act(trialBox, () => verdict(newest.trial_id, 'reject')) } }) : '',
            el('details', {}, el('summary', { text: newest.note ? `Note: ${newest.note}` : 'Note' }), noteEditor({ ...t, ...newest })))
          : '');
      if (!current && isCurrent(t)) {
        current = row;
        row.classList.add('current');
        row.setAttribute('aria-current', 'step');
      }
      return row;
    }));
    const currentKey = current?.textContent;
    if (current && currentKey !== shownCurrent) {  // kept in view inside the list, the page stays put
      planList.scrollTop = current.offsetTop - planList.offsetTop - planList.clientHeight / 3;
    }
    shownCurrent = currentKey;
  };

  // ---- state from the server ----
  let reads = 0;  // refreshes overlap (events, the poll, actions): only the newest is shown
  async function refresh() {
    const mine = ++reads;
    const read = await attempt(refreshBox, () => Promise.all([
      clock.timed(() => api('GET', `${base}/plan`)), api('GET', `${base}/run`)]));
    if (!read || mine !== reads) return;
    [plan, run] = read;
    const recording = Boolean(plan.recorder?.recording);
    const running = ACTIVE_RUN.includes(run.state);
    const review = inReview();
    boresightLine.textContent = plan.boresight_ready
      ? 'Boresight: both stages captured.'
      : 'Boresight: hold the hand flat on the jig and still, capture stage 1 (REF and fingers), then stage 2 (thumb).';
    const total = plan.done + plan.review + plan.to_do;
    progress.textContent = `${plan.done} done, ${plan.review} to review, ${plan.to_do} to do, ${plan.repeats} repeats`;
    if (session) {
      const elapsed = (clock.now() - Date.parse(session.created_at)) / 1000;
      summary.textContent = `${session.protocol} · tracker ${session.tracker || 'simulated'} · started ${localTime(session.created_at)} · ` +
        `${plan.done} of ${total} done · ${duration(Math.max(0, elapsed))} elapsed`;
    }
    start.disabled = !plan.boresight_ready || recording || !plan.next || running || Boolean(review);
    stop.disabled = !recording;
    if (recording) recordingTrial = plan.recorder.trial_id;
    mark.disabled = !recording;
    accept.disabled = !review;
    const t = last();
    repeat.disabled = recording || !t || !['review', 'done'].includes(t.status) || (running && run.state !== 'review');
    if (repeat.disabled) confirmBox.hidden = true;
    runPlan.disabled = !plan.boresight_ready || recording || running || !plan.next || Boolean(review);
    pause.disabled = !['running', 'review'].includes(run.state);
    resume.disabled = run.state !== 'paused';
    abortRun.disabled = !running;
    runLine.textContent = running
      ? `Run: ${run.state === 'review' ? 'waiting for your verdict' : run.state}, trial ${Math.min(run.index + 1, run.total)} of ${run.total}`
      : run.state === 'failed' ? `Run failed: ${run.error}` : run.state === 'none' ? '' : `Run ${run.state}.`;
    const r = plan.recorder;  // also when this page opened in the middle of a trial
    if (recording && r.started_at_ms) {
      countTrial(r);
      showTarget(r);
    } else {
      if (counting?.startsWith('trial')) stopCount();
      if (target) hideTarget();
    }
    if (review && !recording && review.trial_id !== summarised) {  // what the verdict is on
      summarised = review.trial_id;
      const trial = await api('GET', `/api/v1/trials/${review.trial_id}`).catch(() => null);
      if (trial) status.textContent = `${trialName(review)} recorded: ${qualityOf(trial)}. Accept or repeat?`;
    }
    drawPlan();
    const tr = await attempt(refreshBox, () => api('GET', `/api/v1/trackers/${plan.tracker}`));
    if (tr) {
      const st = tr.status;
      const stations = st.active_station_numbers.length;
      trackerLine.replaceChildren(`Tracker ${tr.name}: `, el('span', { class: `state state-${tr.state}`, text: tr.state }),
        ` ${st.rate_hz.toFixed(0)} Hz · ${stations} stations · ${st.dropped_frames} dropped · ${st.damaged_records} damaged · ${st.resync_events} resyncs`,
        tr.error ? el('span', { class: 'tracker-error', text: ` (${tr.error})` }) : '');
      // Said once per change, not at every poll.
      const said = `Tracker ${tr.name} ${tr.state}${tr.error ? `: ${tr.error}` : ''}`;
      if (trackerNews.textContent !== said) trackerNews.textContent = said;
    }
  }

  main.replaceChildren(heading, summary,
    el('div', { class: 'grid' },
      el('section', {},
        el('div', { class: 'sticky-controls' },
          countdown, status,
          el('div', { class: 'controls trial-controls' }, start, stop, accept, repeat), confirmBox, trialBox,
          el('div', { class: 'controls mark-controls' },
            el('label', { for: `mark-${id}` }, 'Event label ', markLabel), mark), marks),
        trackerLine, trackerNews, refreshBox, el('h3', { text: 'Boresight' }), boresightLine,
        el('div', { class: 'controls' }, capture(1), capture(2)), boresightBox, ...stageLines,
        el('h3', { text: 'Trials' }), progress,
        el('div', { class: 'controls run-controls' },
          el('label', { for: `rest-${id}` }, 'Rest between trials (s) ', rest), runPlan, pause, resume, abortRun),
        runLine, runBox,
        el('p', {}, el('button', { type: 'button', text: 'Open the participant cue screen',
          on: { click: () => window.open(`cue.html#${id}`, 'handlab-cue') } })),
        el('p', { class: 'downloads' }, 'Export the accepted trials: ',
          ...[['long', 'long CSV', 'csv'], ['wide', 'wide CSV', 'csv'], ['bids', 'Motion-BIDS', 'tar']].map(([format, label, ext]) =>
            download(label, `/api/v1/exports?session=${id}&format=${format}`, `session-${id}-${format}.${ext}`, exportBox))),
        exportBox, planList),
      el('section', { 'aria-label': 'live view' }, handBox, gapLine, frameLine, healthLine, stationList,
        el('label', {}, 'Strip chart of the ', finger), chartBox)));

  // Who, what and when: read once.
  (async () => {
    const s = await api('GET', base);
    const [who, protocol] = await Promise.all([
      api('GET', `/api/v1/participants/${s.participant_id}`), api('GET', `/api/v1/protocols/${s.protocol_id}`)]);
    session = { ...s, protocol: `${protocol.name} v${protocol.version}` };
    heading.textContent = `${who.code} · session ${id}`;
    document.title = `${who.code} · session ${id} — HandLab`;
    refresh();
  })().catch(() => {});

  const hand = new HandView(handBox);
  hand.setEmpty('Waiting for the tracker\'s live frames…');
  // While a trial records: its target posture as a ghost over the measured hand, and the joints
  // furthest from it.
  let target = null;  // { trialId, deg }
  let gapShownAt = 0;
  const showTarget = async (r) => {
    if (target?.trialId === r.trial_id) return;
    const item = plan?.trials.find((t) => t.movement === r.movement && t.repetition === r.repetition);
    target = { trialId: r.trial_id, deg: item?.target_deg ?? null };
    if (!target.deg) {
      hand.setHand('target', null);
      gapLine.textContent = 'No target posture is defined for this movement.';
      return;
    }
    const answer = await api('POST', '/api/v1/hand-points', { posture_deg: target.deg, ...plan?.hand }).catch(() => null);
    if (answer && target?.trialId === r.trial_id) hand.setHand('target', answer.points_cm, { over: 'measured' });
  };
  const hideTarget = () => {
    target = null;
    hand.setHand('target', null);
    gapLine.textContent = '';
  };
  const showGap = (dofs) => {
    if (!target?.deg || Date.now() - gapShownAt < 250) return;
    gapShownAt = Date.now();
    const gaps = Object.entries(target.deg).filter(([d]) => Number.isFinite(dofs[d]))
      .map(([d, v]) => [d, dofs[d] - v]).sort((a, b) => Math.abs(b[1]) - Math.abs(a[1])).slice(0, 3);
    gapLine.textContent = gaps.length === 0 ? '' : 'Furthest from the target: ' +
      gaps.map(([d, g]) => `${d} ${g > 0 ? '+' : ''}${g.toFixed(0)}°`).join(', ');
  };
  const chart = new StripChart(chartBox);
  const dofsOf = (name) => Object.keys(lastDofs ?? {}).filter((d) => d.startsWith(FINGERS[name]));
  let lastDofs = null;
  finger.addEventListener('change', () => chart.reset(dofsOf(finger.value)));
  const keys = (e) => {
    if (e.target.closest('input, select, textarea, summary') || e.ctrlKey || e.metaKey || e.altKey || e.repeat) return;
    if (!handBox.isConnected) return;  // this page is no longer shown
    const b = { n: start, s: stop, a: accept, r: repeat, m: mark, p: runPlan, u: pause, e: resume }[e.key.toLowerCase()];
    if (b && !b.disabled) { e.preventDefault(); b.click(); }
  };
  document.addEventListener('keydown', keys);

  let frames = 0;
  const controller = new AbortController();
  const onEvent = ({ event, data }) => {
    if (event === 'frame') {
      frames += 1;
      const lag = data.predicted_delay_ms == null ? ''
        : ` · predicted hand ${Math.round(data.predicted_delay_ms)} ms behind (its inputs are low-passed as in training)`;
      frameLine.textContent = `live: frame ${data.frame} at ${data.t.toFixed(2)} s (${frames} received)${lag}`;
      handBox.dataset.liveFrames = String(frames);
      hand.setHand('measured', data.points_cm);
      hand.setHand('predicted', data.predicted_points_cm ?? null);
      hand.setEmpty(data.points_cm || data.predicted_points_cm ? null
        : 'The hand is drawn once both boresight stages are captured: its angles are measured from them.');
      const dofs = data.dof_deg ?? data.predicted_dof_deg;
      if (dofs) showGap(dofs);
      if (dofs) {
        if (!lastDofs) chart.reset(Object.keys(dofs).filter((d) => d.startsWith(FINGERS[finger.value])));
        lastDofs = dofs;
        chart.push(data.t, dofs);
      }
    } else if (event === 'health') {
      healthLine.textContent = `Sensor health: ${healthSummary(data)}`;
      stationList.replaceChildren(...stationHealth(data).map((st) =>
        el('li', { class: `station-${st.state}`, title: st.text, text: st.state === 'ok' ? st.name : `${st.name} ${st.state}` })));
    } else if (event === 'trial') {
      const name = trialName({ ...data, name: plan?.trials.find((t) => t.movement === data.movement)?.name });
      if (data.status === 'recording') {
        status.textContent = '';
        recordingTrial = data.trial_id;
        mark.disabled = false;
        marks.replaceChildren();
        countTrial(data);
        showTarget(data);
      } else if (data.frames !== undefined) {  // the recorder's end of a trial says how it went
        stopCount();
        hideTarget();
        status.textContent = `${name} ${data.status}: ${data.frames} frames at ` +
          `${Number(data.measured_rate_hz).toFixed(1)} Hz, ${data.dropped_frames} dropped.`;
      } else {  // a verdict (or a note), said once
        const was = planTrial(plan, data.trial_id);
        if (was && was.status !== data.status && ['done', 'rejected'].includes(data.status))
          status.textContent = `${trialName(was)} ${data.status === 'done' ? 'accepted' : 'rejected'}.`;
      }
      refresh();
    } else if (event === 'event') {
      if (data.trial_id === recordingTrial)
        marks.append(el('li', { text: `${data.label} at ${data.trial_time_s.toFixed(2)} s` }));
    } else if (event === 'cue') {
      if (data.rest_ends_at_ms > clock.now()) countRest(data);
    } else if (['boresight', 'run', 'tracker'].includes(event)) {
      refresh();
    }
  };
  (async () => {  // the live stream, reconnecting while the page is open
    while (!controller.signal.aborted) {
      try {
        await readEvents(`${base}/live`, authHeaders(), onEvent, controller.signal);
      } catch (e) {
        if (controller.signal.aborted) return;
        frameLine.textContent = `live stream lost (${e.message}); reconnecting…`;
      }
      await new Promise((r) => setTimeout(r, 1000));
    }
  })();
  const poll = setInterval(refresh, 3000);
  await refresh();
  return () => {
    controller.abort();
    clearInterval(poll);
    clearInterval(ticker);
    document.removeEventListener('keydown', keys);
    hand.dispose();
    chart.dispose();
  };
}
