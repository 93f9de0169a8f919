% PSTess datane_hiskens.m with the modelling choices of pssynth's built-in case ieee39
% (README.md). Environment switches: PST_NOSAT (no saturation), PST_FILEXL (keep the
% file's x_l), PST_FILEXQ (keep G10's x'_q), PST_SMPEXC (ST3 replaced by pssynth's st1a equivalent).
datane_hiskens
pss_con = [];                      % open loop: the case's PSS slots are empty
if getenv('PST_NOSAT'); mac_con(:,20:21) = 0; end
if isempty(getenv('PST_FILEXL'))
  % x_l >= x"_d on G1, G2, G3, G4, G7, G9 (PST uses it as given); pssynth's GENROU needs
  % x_l < x"_d and its import sets x_l = 0.999 x"_d.
  big = mac_con(:,4) >= mac_con(:,8);
  mac_con(big,4) = 0.999*mac_con(big,8);
end
if isempty(getenv('PST_FILEXQ'))
  % G10: T'_qo = 0 with x'_q = 0.096 < x"_q = 0.186; PST bypasses the winding's time
  % constant but keeps x'_q in its flux equations; pssynth removes the winding: x'_q = x_q.
  mac_con(10,12) = mac_con(10,11);
end
if getenv('PST_SMPEXC')
  % ST3 (K_I = X_L = K_C = K_G = 0, K_P real) as pssynth linearises it: a simple exciter
  % (PST smpexc, pssynth st1a) of gain K_A*K_J*K_P*V_t0, T_A, T_B, T_C as given; the
  % supply-voltage term V_R0*dV_t of the ST3 (E_fd = V_R*V_B, V_B = K_P*V_t) dropped.
  for i = 1:size(exc_con,1)
    vt = bus(bus(:,1) == mac_con(exc_con(i,2),2), 2);
    row = zeros(1, size(exc_con,2));
    row(1:9) = [0, exc_con(i,2), exc_con(i,3), exc_con(i,4)*exc_con(i,12)*exc_con(i,13)*vt, ...
                exc_con(i,5:7), exc_con(i,8)*vt, exc_con(i,9)*vt];
    exc_con(i,:) = row;
  end
end
