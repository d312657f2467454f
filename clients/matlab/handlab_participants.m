function p = handlab_participants(c)
%HANDLAB_PARTICIPANTS Every participant: a struct array (id, code, handedness, age_range, sex,
%   hand_length_cm, hand_breadth_cm, notes, created_at, updated_at); empty when there are none.
  p = handlab_list(c, '/api/v1/participants');
end
