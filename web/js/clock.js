// The server's clock as seen from this browser, so that a countdown ends when the recorder does
// whatever this machine's clock says. Each sample is one request: the local times it was sent and
// answered and the server time in the answer. The server read its clock somewhere in between, so
// the sample with the shortest round trip bounds the offset best; only recent samples count, so
// that a local clock stepped by NTP is followed.
const KEEP = 8;

export class ServerClock {
  constructor() {
    this.samples = [];  // [round trip, offset] in ms, newest last
  }

  sample(sentMs, receivedMs, serverMs) {
    const rtt = receivedMs - sentMs;
    if (!(rtt >= 0) || !Number.isFinite(serverMs)) return;
    this.samples.push([rtt, serverMs - (sentMs + rtt / 2)]);
    if (this.samples.length > KEEP) this.samples.shift();
  }

  get offsetMs() {  // server minus local; 0 before any sample
    let best = null;
    for (const s of this.samples) if (!best || s[0] < best[0]) best = s;
    return best ? best[1] : 0;
  }

  now(localMs = Date.now()) {
    return localMs + this.offsetMs;
  }

  secondsUntil(serverMs, localMs = Date.now()) {
    return (serverMs - this.now(localMs)) / 1000;
  }

  // Reads a resource that carries server_time_ms, taking a sample of it.
  async timed(read) {
    const sent = Date.now();
    const body = await read();
    this.sample(sent, Date.now(), body?.server_time_ms);
    return body;
  }
}

// When a recording event's or recorder state's trial ends, on the server's clock.
export const endsAtMs = (r) => r.started_at_ms + r.seconds * 1000;

// What a trial being recorded (its recording event, or the recorder's state) shows at server time
// `nowMs`: its get-ready countdown until its first frame is due, then the rest of its recording,
// then nothing. `until`: when the phase ends, on the server's clock.
export function trialPhase(r, nowMs) {
  if (nowMs < r.started_at_ms) return { phase: 'get ready', until: r.started_at_ms };
  const ends = endsAtMs(r);
  return nowMs < ends ? { phase: 'recording', until: ends } : { phase: 'ended', until: ends };
}
