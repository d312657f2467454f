// Each station's live health, from the server's "health" event (about a second of frames):
// sound when every frame had a good sample of it, else how many were missing or damaged.

// Station names (SPEC §1), by station number - 1.
export const STATIONS = ['REF', 'T_MC', 'T_PP', 'T_DP', 'I_PP', 'I_MP', 'I_DP', 'M_PP', 'M_MP',
  'M_DP', 'R_PP', 'R_MP', 'R_DP', 'L_PP', 'L_MP', 'L_DP'];

// One line per station: { station, name, state: 'ok' | 'poor' | 'lost', text }. A station
// that was there in fewer than half the frames is lost; missing or damaged at all, poor.
export function stationHealth(h) {
  return h.stations.map((s) => {
    const bad = s.missing + s.damaged;
    const state = bad === 0 ? 'ok' : 2 * bad > h.frames ? 'lost' : 'poor';
    const problems = [s.missing ? `${s.missing} missing` : '', s.damaged ? `${s.damaged} damaged` : ''].filter(Boolean);
    const text = `${s.station} ${STATIONS[s.station - 1]}: ${s.rate_hz.toFixed(0)} Hz` +
      (problems.length ? `, ${problems.join(', ')}` : '');
    return { station: s.station, name: STATIONS[s.station - 1], state, text };
  });
}

// The whole in one line: the frame rate and drops, and the stations that are not sound.
export function healthSummary(h) {
  const poor = stationHealth(h).filter((s) => s.state !== 'ok');
  return `${h.rate_hz.toFixed(1)} Hz, ${h.dropped} dropped in the last ${h.seconds.toFixed(1)} s; ` +
    (poor.length === 0 ? 'all 16 stations sound' : `not sound: ${poor.map((s) => s.text).join('; ')}`);
}
