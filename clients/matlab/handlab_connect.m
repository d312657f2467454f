function c = handlab_connect(url, token)
%HANDLAB_CONNECT A connection to a HandLab server, for the other handlab_* functions.
%   c = handlab_connect('http://127.0.0.1:8080', token)
%   c = handlab_connect(url)            % only what needs no token (the version)
%
%   Requests go through curl (system) when it is on the PATH, as they must under GNU Octave,
%   whose webwrite can send no JSON body nor read an error's body; else, under MATLAB, through
%   webread/webwrite. c.transport ('curl' or 'web') may be changed. c.timeout is in seconds.
  if nargin < 2
    token = '';
  end
  c = struct('url', regexprep(char(url), '/+$', ''), 'token', char(token), ...
             'timeout', 60, 'transport', 'web');
  [status, ~] = system('curl --version');
  if status == 0
    c.transport = 'curl';
  elseif exist('OCTAVE_VERSION', 'builtin')
    error('handlab:curl', 'handlab under GNU Octave needs curl on the PATH (apt install curl)');
  end
end
