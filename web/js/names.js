// One numbering wherever a person reads it; database ids stay in URLs. A trial is its movement
// (id and name), its repetition in the protocol and, when it has one, its attempt at it.
export function trialName({ movement, name, repetition, attempt }) {
  const parts = [name ? `${movement} ${name}` : movement, `rep ${repetition}`];
  if (attempt) parts.push(`attempt ${attempt}`);
  return parts.join(' · ');
}

// The attempt `trialId` of a session's plan, with its movement's name; null when not in it.
export function planTrial(plan, trialId) {
  for (const t of plan?.trials ?? []) {
    const a = t.attempts.find((x) => x.trial_id === trialId);
    if (a) return { movement: t.movement, name: t.name, repetition: t.repetition, attempt: a.attempt, status: a.status };
  }
  return null;
}

// The prefix of each finger's display DoF names (SPEC §1): T_CMC_flexion is the thumb's.
export const FINGERS = { thumb: 'T_', index: 'I_', middle: 'M_', ring: 'R_', little: 'L_' };
