function a = questdlg(varargin)
% Batch stand-in: "Set gen 1 as reference" answered No (the full state matrix).
a = 'No';
end
