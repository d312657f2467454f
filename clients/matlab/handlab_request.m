function value = handlab_request(c, method, path, varargin)
%HANDLAB_REQUEST One request to a HandLab server; its JSON answer, decoded.
%   value = handlab_request(c, 'GET', '/api/v1/participants', 'query', {'limit', 10})
%   value = handlab_request(c, 'POST', '/api/v1/participants', 'json', struct('code', 'P03'))
%   value = handlab_request(c, 'POST', '/api/v1/imports', 'file', path, 'type', 'text/csv')
%
%   Options: 'query' (a cell array of names and values; empty values are left out), 'json'
%   (the body: JSON text, or a struct to encode), 'file' (the body, a file), 'type' (its Content-Type), 'headers' (a
%   cell array of names and values), 'raw' (true: return the answer's bytes, not decoded).
%   A refusal raises an error 'handlab:httpNNN' whose message is the server's problem
%   document: its status, title, detail and the place at fault (pointer, line, field).
  o = struct('query', {{}}, 'json', [], 'file', '', 'type', '', 'headers', {{}}, 'raw', false);
  for i = 1:2:numel(varargin)
    o.(varargin{i}) = varargin{i + 1};
  end
  o.file = char(o.file);
  path = char(path);
  url = [c.url path query_string(o.query)];
  headers = o.headers;
  if ~isempty(c.token)
    headers = [headers, {'Authorization', ['Bearer ' c.token]}];
  end
  if ~isempty(o.json)
    if ~ischar(o.json)  % a struct: its JSON (a one-element list stays a value: give text then)
      o.json = jsonencode(o.json);
    end
    o.type = 'application/json';
  end
  if strcmp(c.transport, 'curl')
    [status, body] = with_curl(c, method, url, headers, o);
  else
    [status, body] = with_web(c, method, url, headers, o);
  end
  if status >= 400
    raise_problem(method, path, status, body);
  end
  if o.raw
    value = body;
  elseif isempty(body)
    value = [];
  else
    value = jsondecode(native2unicode(body(:)', 'UTF-8'));
  end
end

function q = query_string(query)
  q = '';
  for i = 1:2:numel(query)
    v = query{i + 1};
    if isempty(v)
      continue
    end
    if isnumeric(v) || islogical(v)
      if islogical(v)
        v = mat2str(v);
      else
        v = num2str(v, 17);
      end
    end
    q = [q, '&', query{i}, '=', percent_encode(char(v))]; %#ok<AGROW>
  end
  if ~isempty(q)
    q(1) = '?';
  end
end

function s = percent_encode(s)
  bytes = unicode2native(s, 'UTF-8');
  keep = (bytes >= 'A' & bytes <= 'Z') | (bytes >= 'a' & bytes <= 'z') | ...
         (bytes >= '0' & bytes <= '9') | ismember(bytes, double('-._~'));
  parts = cell(1, numel(bytes));
  for i = 1:numel(bytes)
    if keep(i)
      parts{i} = char(bytes(i));
    else
      parts{i} = sprintf('%%%02X', bytes(i));
    end
  end
  s = [parts{:}];
end

function [status, body] = with_curl(c, method, url, headers, o)
  out = [tempname() '.out'];
  header_file = [tempname() '.headers'];  % not on the command line, where ps shows the token
  cleanup = {out, header_file};
  % c.timeout: to connect, and the longest time without a byte (an upload may take longer).
  args = {'curl', '-sS', '--connect-timeout', num2str(c.timeout), '--speed-limit', '1', ...
          '--speed-time', num2str(c.timeout), '-X', method, '-o', out, '-w', '%{http_code}', ...
          '-H', ['@' header_file]};
  if ~isempty(o.type)
    headers = [headers, {'Content-Type', o.type}];
  end
  f = fopen(header_file, 'w');  % empty, then only this user's, then the headers
  fclose(f);
  if ~ispc
    system(['chmod 600 ' shell_quote(header_file)]);
  end
  f = fopen(header_file, 'a');
  fprintf(f, '%s: %s\n', headers{:});
  fclose(f);
  if ~isempty(o.json)
    body_file = [tempname() '.json'];
    cleanup{end + 1} = body_file;
    f = fopen(body_file, 'w');
    fwrite(f, unicode2native(o.json, 'UTF-8'));
    fclose(f);
    args = [args, {'--data-binary', ['@' body_file]}];
  elseif ~isempty(o.file)
    args = [args, {'--data-binary', ['@' o.file]}];
  end
  args{end + 1} = url;
  quoted = cellfun(@shell_quote, args, 'UniformOutput', false);
  [failed, code] = system(strjoin(quoted, ' '));
  body = uint8([]);
  if exist(out, 'file')
    f = fopen(out, 'r');
    body = fread(f, Inf, '*uint8')';
    fclose(f);
  end
  for i = 1:numel(cleanup)
    if exist(cleanup{i}, 'file')
      delete(cleanup{i});
    end
  end
  status = str2double(strtrim(code));
  if failed || isnan(status) || status == 0
    error('handlab:connection', '%s %s: no answer (curl: %s)', method, url, strtrim(code));
  end
end

function q = shell_quote(s)
  if ispc
    q = ['"' strrep(s, '"', '\"') '"'];
  else
    q = ['''' strrep(s, '''', '''\''''') ''''];
  end
end

function [status, body] = with_web(c, method, url, headers, o)
  % MATLAB only: webread/webwrite raise on an error status without its body, so the problem's
  % detail is what MATLAB says of it.
  opts = weboptions('HeaderFields', reshape(headers, 2, [])', 'Timeout', c.timeout, ...
                    'RequestMethod', lower(method), 'ContentType', 'binary');
  try
    if ~isempty(o.json)
      opts.MediaType = 'application/json';
      body = webwrite(url, o.json, opts);
    elseif ~isempty(o.file)
      opts.MediaType = o.type;
      f = fopen(o.file, 'r');
      data = fread(f, Inf, '*uint8')';
      fclose(f);
      body = webwrite(url, data, opts);
    elseif any(strcmpi(method, {'POST', 'PUT', 'PATCH'}))
      body = webwrite(url, '', opts);
    else
      body = webread(url, opts);
    end
    status = 200;
    body = uint8(body(:)');
  catch e
    code = regexp(e.identifier, 'HTTP(\d+)', 'tokens', 'once');
    if isempty(code)
      rethrow(e);
    end
    status = str2double(code{1});
    body = uint8(jsonencode(struct('title', 'HTTP error', 'status', status, ...
                                   'detail', e.message)));
  end
end

function raise_problem(method, path, status, body)
  text = native2unicode(body(:)', 'UTF-8');
  try
    p = jsondecode(text);
  catch
    p = struct('title', '', 'detail', strtrim(text));
  end
  if ~isstruct(p) || ~isfield(p, 'detail')
    p = struct('title', '', 'detail', strtrim(text));
  end
  where = '';
  for k = {'pointer', 'line', 'field'}
    if isfield(p, k{1})
      v = p.(k{1});
      if isnumeric(v)
        v = num2str(v);
      end
      where = sprintf('%s (at %s %s)', where, k{1}, v);
    end
  end
  title = '';
  if isfield(p, 'title')
    title = p.title;
  end
  error(sprintf('handlab:http%d', status), '%s %s: %d %s: %s%s', method, path, status, ...
        title, p.detail, where);
end
