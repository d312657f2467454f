% The MATLAB client against a running server (tests/clients/octave_client.py starts one and sets
% HANDLAB_URL, HANDLAB_TOKEN and HANDLAB_TEST_DATA). Expected values come from the test files
% and the reference pipeline's oracle (numpy, scipy, scikit-learn), never from HandLab.
%   octave-cli --norc clients/matlab/tests/run_tests.m
1;

function check(condition, varargin)
  if ~condition
    error('test:failed', varargin{:});
  end
end

function e = error_of(f)
  e = [];
  try
    f();
  catch e
  end
  check(~isempty(e), 'no error was raised');
end

function test_participants_of_a_new_server(c, ~)
  check(isempty(handlab_participants(c)), 'a new server has participants');
end

function test_import_pca_and_joints(c, data)
  small = fullfile(data, 'vectors', 'pipeline_small');
  ids = handlab_import(c, fullfile(small, 'recording.long.csv'));
  check(numel(ids) == 2, 'the import made %d sessions, not 2', numel(ids));
  p = handlab_participants(c);
  check(isequal(sort({p.code}), {'P01', 'P02'}), 'participants: %s', strjoin({p.code}, ' '));

  oracle = jsondecode(fileread(fullfile(small, 'oracle_steps.json')));
  r = handlab_job(c, 'pca', struct('groups', {{'combined'}}), 'sessions', ids);
  check(numel(r.results) == 2, '%d results', numel(r.results));
  for k = 1:2
    res = r.results(k);
    % jsondecode names the oracle's fields "0" and "1" (P01, P02) x0 and x1
    who = sprintf('x%d', str2double(res.participant(2:end)) - 1);
    want = oracle.pca_per_participant.(who).pca.explained_variance_ratio;
    check(numel(res.explained_variance_ratio) == 45, '%d components', ...
          numel(res.explained_variance_ratio));
    check(max(abs(res.explained_variance_ratio(:) - want(:))) < 1e-6, ...
          '%s: explained variance off by %g', res.participant, ...
          max(abs(res.explained_variance_ratio(:) - want(:))));
  end
  check(r.job_id >= 1, 'no job id');

  % Joint angles of P01 (the file's first 80 frames: P1 then O2): the oracle's filtered Euler
  % angles, frames x 15 joints x (roll, yaw, pitch); I_MCP is joint 4, flexion its pitch.
  j = handlab_joints(c, ids(1));
  check(numel(j.trials) == 2, '%d trials', numel(j.trials));
  euler = oracle.steps.euler_xzy_deg;
  for k = 1:2
    t = j.trials(k);
    first = 40 * strcmp(t.movement, 'O2');
    want = euler(first + (1:40), 4, 3);
    got = t.dof_deg.I_MCP_flexion;
    check(numel(got) == 40, '%d samples', numel(got));
    check(max(abs(got(:) - want(:))) < 1e-6, '%s I_MCP flexion off by %g', t.movement, ...
          max(abs(got(:) - want(:))));
  end
  unfiltered = handlab_joints(c, ids(1), []);
  check(unfiltered.filter_hz == 0 || isempty(unfiltered.filter_hz), 'filter_hz %g', ...
        unfiltered.filter_hz);
end

function test_refusals_carry_the_problems_detail(c, data)
  e = error_of(@() handlab_request(c, 'GET', '/api/v1/trials/999999'));
  check(strcmp(e.identifier, 'handlab:http404'), 'identifier %s', e.identifier);
  check(~isempty(strfind(e.message, 'no trial 999999')), 'message: %s', e.message);

  e = error_of(@() handlab_request(c, 'POST', '/api/v1/participants', 'json', ...
                                   '{"code": "no spaces"}'));
  check(strcmp(e.identifier, 'handlab:http422'), 'identifier %s', e.identifier);
  check(~isempty(strfind(e.message, '/code')), 'message: %s', e.message);

  lines = strsplit(fileread(fullfile(data, 'vectors', 'pipeline_small', 'recording.long.csv')), ...
                   "\n");
  fields = strsplit(lines{8}, ',');
  fields{8} = 'one';  % qx of the 8th line
  lines{8} = strjoin(fields, ',');
  bad = [tempname() '.csv'];
  f = fopen(bad, 'w');
  fprintf(f, '%s', strjoin(lines, "\n"));
  fclose(f);
  before = numel(handlab_list(c, '/api/v1/sessions'));
  e = error_of(@() handlab_import(c, bad));
  delete(bad);
  check(strcmp(e.identifier, 'handlab:http400'), 'identifier %s', e.identifier);
  check(~isempty(strfind(e.message, 'line 8')) && ~isempty(strfind(e.message, 'qx')), ...
        'message: %s', e.message);
  [~, base, ext] = fileparts(bad);
  check(~isempty(strfind(e.message, [base ext ':8:'])), 'the file is not named: %s', e.message);
  check(numel(handlab_list(c, '/api/v1/sessions')) == before, 'a bad file stored sessions');

  e = error_of(@() handlab_job(c, 'pca', struct('by', 'nobody'), 'participants', {'P01'}));
  check(strcmp(e.identifier, 'handlab:http422'), 'identifier %s', e.identifier);
  check(~isempty(strfind(e.message, '/params/by')), 'message: %s', e.message);

  e = error_of(@() handlab_job(c, 'pca', struct(), 'participants', {'P01'}, ...
                               'time_limit_s', 1e-6));
  check(strcmp(e.identifier, 'handlab:job'), 'identifier %s', e.identifier);
  check(~isempty(strfind(e.message, 'time limit')), 'message: %s', e.message);

  nobody = handlab_connect(c.url, 'not-a-token');
  e = error_of(@() handlab_participants(nobody));
  check(strcmp(e.identifier, 'handlab:http401'), 'identifier %s', e.identifier);
end

here = fileparts(mfilename('fullpath'));
addpath(fileparts(here));
c = handlab_connect(getenv('HANDLAB_URL'), getenv('HANDLAB_TOKEN'));
data = getenv('HANDLAB_TEST_DATA');
fprintf('transport: %s\n', c.transport);
tests = {@test_participants_of_a_new_server, @test_import_pca_and_joints, ...
         @test_refusals_carry_the_problems_detail};
failed = 0;
for i = 1:numel(tests)
  name = func2str(tests{i});
  try
    tests{i}(c, data);
    fprintf('ok   %s\n', name);
  catch e
    failed = failed + 1;
    fprintf('FAIL %s: %s\n', name, e.message);
    for s = e.stack'
      fprintf('       at %s line %d\n', s.name, s.line);
    end
  end
end
fprintf('%d of %d tests failed\n', failed, numel(tests));
if failed  % an error ends octave-cli with a non-zero status (exit() makes Octave 7 complain)
  error('test:failed', '%d tests failed', failed);
end
