function ids = handlab_import(c, path, varargin)
%HANDLAB_IMPORT Imports a recording file; the ids of the sessions it made (a column).
%   ids = handlab_import(c, 'recording.long.csv')
%   ids = handlab_import(c, 'recording.wide.csv.gz', 'protocol', 'shenoy2022', 'rate', 100)
%   ids = handlab_import(c, 'session.xdf', 'participant', 'P01')
%   ids = handlab_import(c, 'one-trial.xdf', 'participant', 'P01', 'movement', 'P3')
%
%   A long or wide CSV (SPEC section 8), gzipped (.gz) or not, or an XDF file (.xdf). Atomic: a
%   file with one bad line imports nothing, and the error names the line and the field (the byte
%   and chunk of an XDF file). For XDF only: 'participant' (default: the tracker stream's
%   desc/subject/id), 'movement' and 'repetition' (the whole file is one trial; default: its
%   trial markers), 'stream' and 'channel_order' (labels or station-major).
  path = char(path);
  if ~exist(path, 'file')
    error('handlab:file', 'no file %s', path);
  end
  headers = {};
  type = 'text/csv';
  if numel(path) > 3 && strcmpi(path(end-2:end), '.gz')
    headers = {'Content-Encoding', 'gzip'};
  elseif numel(path) > 4 && strcmpi(path(end-3:end), '.xdf')
    type = 'application/x-xdf';
  end
  [~, base, ext] = fileparts(path);  % the file's name, for the server's messages
  answer = handlab_request(c, 'POST', '/api/v1/imports', 'query', [{'name', [base ext]}, varargin], ...
                           'file', path, 'type', type, 'headers', headers);
  ids = answer.session_ids(:);
end
