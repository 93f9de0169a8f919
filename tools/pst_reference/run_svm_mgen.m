% Run PST's svm_mgen (small-signal model by perturbation) in batch mode and write
% every eigenvalue of its state matrix, with its rotor angle/speed participation,
% to a CSV file. svm_mgen clears the workspace, so the inputs are environment
% variables (run.sh sets them):
%   PST_DIR    PST's directory (PST 3.0: pstess/archive_pstV3p0 of a PSTess checkout)
%   PST_DFILE  the data file without .m (d_ieee68_pssynth, d_ieee39_pssynth), on the path
%   PST_OUT    the CSV file to write
here = fileparts(mfilename('fullpath'));
addpath(getenv('PST_DIR'));
addpath(fullfile(here, 'stubs'));      % after PST: first on the path, the dialogs answered
set(0, 'defaultfigurevisible', 'off');
svm_mgen
spd = find(mac_state(:, 2) == 2);      % st_name 2: rotor speed
ang = find(mac_state(:, 2) == 1);      % st_name 1: rotor angle
fid = fopen(getenv('PST_OUT'), 'w');
fprintf(fid, '# PST svm_mgen (%s), data file %s.m, GNU Octave %s, %d states\n', ...
        getenv('PST_DIR'), getenv('PST_DFILE'), OCTAVE_VERSION, NumStates);
fprintf(fid, 'real,imag,freq_hz,zeta,rotor_participation,machine\n');
for j = 1:length(l)
  pj = abs(p(:, j));
  share = sum(pj([spd; ang])) / sum(pj);
  [~, m] = max(pj(spd));
  fprintf(fid, '%.10g,%.10g,%.10g,%.10g,%.6f,%d\n', real(l(j)), imag(l(j)), ...
          abs(imag(l(j))) / 2 / pi, -real(l(j)) / max(abs(l(j)), 1e-12), share, ...
          mac_state(spd(m), 3));
end
fclose(fid);
