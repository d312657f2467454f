function items = handlab_list(c, path, varargin)
%HANDLAB_LIST Every item of a list route, page after page: a struct array, or a cell array
%   where the items differ in their fields. Extra arguments are query names and values:
%   trials = handlab_list(c, '/api/v1/trials', 'session', 3, 'status', 'done')
  items = [];
  after = [];
  while true
    page = handlab_request(c, 'GET', path, 'query', [varargin, {'after', after}]);
    if ~isempty(page.items)
      if isempty(items)
        items = page.items;
      elseif isstruct(items) && isstruct(page.items) && ...
             isequal(fieldnames(items), fieldnames(page.items))
        items = [items; page.items]; %#ok<AGROW>
      else
        items = [as_cells(items); as_cells(page.items)]; %#ok<AGROW>
      end
    end
    after = page.next_after;
    if isempty(after)
      return
    end
  end
end

function c = as_cells(items)
  if iscell(items)
    c = items(:);
  else
    c = num2cell(items(:));
  end
end
