function varargout = title(varargin)
% Batch stand-in: no graphics (svm_mgen plots its modes at the end).
varargout = cell(1, nargout);
end
