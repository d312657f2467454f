function result = handlab_job(c, type, params, varargin)
%HANDLAB_JOB Runs an analysis job on the server, waits for it, and returns its result struct.
%   r = handlab_job(c, 'pca', struct('groups', {{'combined'}}), 'sessions', [3 4])
%   r = handlab_job(c, 'joint-ranking', struct(), 'participants', {'P01', 'P02'})
%
%   type: pca, joint-angles, validation, joint-ranking, autoencoder, sensor-reduction
%   (GET /api/v1/job-types). params: a struct of the type's parameters (schemas/jobs/).
%   Options: 'sessions' (ids), 'participants' (a cell array of codes), 'time_limit_s',
%   'progress' (true: print the job's progress), 'poll_s' (0.5). A job that fails or is
%   cancelled raises 'handlab:job' with the server's reason; r.job_id is the job's id.
  o = struct('sessions', [], 'participants', {{}}, 'time_limit_s', [], 'progress', false, ...
             'poll_s', 0.5);
  for i = 1:2:numel(varargin)
    o.(varargin{i}) = varargin{i + 1};
  end
  if nargin < 3 || isempty(params)
    params = struct();
  end
  body = sprintf('{"type": %s, "params": %s', jsonencode(type), jsonencode(params));
  if ~isempty(o.sessions)  % always JSON arrays, also of one element
    body = [body ', "sessions": ' jsonencode(num2cell(o.sessions(:)'))];
  end
  if ~isempty(o.participants)
    body = [body ', "participants": ' jsonencode(cellstr(o.participants))];
  end
  if ~isempty(o.time_limit_s)
    body = [body ', "time_limit_s": ' num2str(o.time_limit_s, 17)];
  end
  job = handlab_request(c, 'POST', '/api/v1/jobs', 'json', [body '}']);
  path = sprintf('/api/v1/jobs/%d', job.id);
  last = '';
  while any(strcmp(job.status, {'queued', 'running'}))
    pause(o.poll_s);
    job = handlab_request(c, 'GET', path);
    said = sprintf('job %d: %3.0f%% %s', job.id, 100 * job.progress, job.message);
    if o.progress && ~strcmp(said, last)
      fprintf('%s\n', said);
      last = said;
    end
  end
  if ~strcmp(job.status, 'succeeded')
    error('handlab:job', 'job %d (%s) %s: %s', job.id, type, job.status, char(job.error));
  end
  result = job.result;
  result.job_id = job.id;
end
