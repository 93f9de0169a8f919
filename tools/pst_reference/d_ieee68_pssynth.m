% PSTess data16m.m with the modelling choices of pssynth's built-in case ieee68
% (README.md). Environment switch: PST_NOSAT (no saturation).
data16m
pss_con = [];            % open loop: the case's PSS slots are empty
ind_con = [];            % induction motors kept as static load: the motor rows go,
mld_con = [];            %   the bus load (bus(:,6:7)) stays, with its load_con shares
if getenv('PST_NOSAT'); mac_con(:,20:21) = 0; end
