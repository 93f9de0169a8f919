function [f, p] = uigetfile(varargin)
% Batch stand-in for the file dialog of svm_mgen: the data file named by the
% environment variable PST_DFILE (without .m), found on the Octave path.
f = [getenv('PST_DFILE') '.m'];
p = fileparts(which(getenv('PST_DFILE')));
if isempty(p); p = '.'; end
end
