function j = handlab_joints(c, session, filter_hz)
%HANDLAB_JOINTS Joint angles of a session's accepted trials.
%   j = handlab_joints(c, 3)          % low-pass filtered at 5 Hz (SPEC section 4)
%   j = handlab_joints(c, 3, [])      % unfiltered
%   j.trials(k).movement, .repetition, .t (s) and .dof_deg.I_MCP_flexion (degrees; NaN where
%   a sample is missing), one field per display DoF of SPEC section 1.
  if nargin < 3
    filter_hz = 5;
  end
  j = handlab_request(c, 'GET', sprintf('/api/v1/sessions/%d/joints', session), ...
                      'query', {'filter_hz', filter_hz});
end
