function a = inputdlg(prompt, varargin)
% Batch stand-in for svm_mgen's dialogs: every answer is the dialog's default
% (base 100 MVA / 60 Hz; no post-fault load flow; solve the load flow).
if nargin >= 4
  a = varargin{3};
else
  a = {''};
end
end
