% Klein-Rogers-Kundur two-area system, PST variant "d2asbegp" (subtransient machines,
% static exciters, steam governors, power system stabilizers).
%
% Numbers transcribed from the Power System Toolbox data of the public PSTess
% distribution (sandialabs/snl-pstess, data/archive_data/d2asbeghp_original.m: its
% steam-unit mac_con block, its exciter, PSS and load_con rows, and the steam governor
% row tg_con type 1 used there for machines 3 and 4, applied to all four machines as in
% the all-steam d2asbegp file). Layout and comments are pssynth's; only numbers were
% taken. Bus voltages and angles are PST's solved load flow, so importing this file and
% solving the power flow must reproduce them (a test does).
%
% 60 Hz, 100 MVA base. 13 buses: generator buses 1, 2, 11, 12 (22 kV), 230 kV network,
% load buses 4 and 14 at 115 kV behind on-load tap changers (fixed taps 0.975 and 0.9688).
% PSS column 3 is K*T_w in PST's convention: 100 / 10 s -> K = 10.
% Loads: half of P constant current, the rest constant impedance (load_con).

basmva = 100;
sys_freq = 60;

% bus: no  V  angle  Pg  Qg  Pl  Ql  G  B  type  Qmax  Qmin  kV  Vmax  Vmin
bus = [ ...
    1  1.01     18.5     7.2615  1.274  0      0     0  0     1  5.0  -2.0   22.0  1.1   0.9;
    2  1.01      7.725   7.00    1.948  0      0     0  0     2  5.0  -2.0   22.0  1.1   0.9;
    3  0.9791   -7.441   0       0      0      0     0  3.00  3  0     0    230.0  1.5   0.5;
    4  0.998   -10.232   0       0      9.76   1.00  0  0     3  0     0    115.0  1.05  0.95;
   10  0.9962   11.578   0       0      0      0     0  0     3  0     0    230.0  1.5   0.5;
   11  1.01     -9.0124  7.00    1.143  0      0     0  0     2  5.0  -2.0   22.0  1.1   0.9;
   12  1.01    -19.12    7.00    1.784  0      0     0  0     2  5.0  -2.0   22.0  1.1   0.9;
   13  0.9863  -34.063   0       0      0      0     0  5.00  3  0     0    230.0  1.5   0.5;
   14  1.0062  -39.02    0       0     17.65   1.00  0  0     3  0     0    115.0  1.05  0.95;
   20  0.9847    0.9748  0       0      0      0     0  0     3  0     0    230.0  1.5   0.5;
  101  1.0003  -21.054   0       0      0      0     0  1.27  3  0     0    230.0  1.5   0.5;
  110  0.9980  -15.69    0       0      0      0     0  0     3  0     0    230.0  1.5   0.5;
  120  0.9877  -25.87    0       0      0      0     0  0     3  0     0    230.0  1.5   0.5];

% line: from  to  r  x  b  tap  shift  tapmax  tapmin  tapstep
line = [ ...
    1   10  0       0.0167  0       1.0     0  0    0    0;
    2   20  0       0.0167  0       1.0     0  0    0    0;
    3    4  0       0.005   0       0.975   0  1.2  0.8  0.00625;
    3   20  0.001   0.0100  0.0175  1.0     0  0    0    0;
    3  101  0.011   0.110   0.1925  1.0     0  0    0    0;
    3  101  0.011   0.110   0.1925  1.0     0  0    0    0;
   10   20  0.0025  0.025   0.0437  1.0     0  0    0    0;
   11  110  0       0.0167  0       1.0     0  0    0    0;
   12  120  0       0.0167  0       1.0     0  0    0    0;
   13  101  0.011   0.11    0.1925  1.0     0  0    0    0;
   13  101  0.011   0.11    0.1925  1.0     0  0    0    0;
   13   14  0       0.005   0       0.9688  0  1.2  0.8  0.00625;
   13  120  0.001   0.01    0.0175  1.0     0  0    0    0;
  110  120  0.0025  0.025   0.0437  1.0     0  0    0    0];

% mac_con: no bus MVA xl ra xd xd' xd" Td0' Td0" xq xq' xq" Tq0' Tq0" H d0 d1 bus S(1.0) S(1.2)
mac_con = [ ...
  1  1  900  0.2  0  1.8  0.30  0.25  8.0  0.03  1.7  0.55  0.24  0.4  0.05  6.5  0  0   1  0.0654  0.5743;
  2  2  900  0.2  0  1.8  0.30  0.25  8.0  0.03  1.7  0.55  0.25  0.4  0.05  6.5  0  0   2  0.0654  0.5743;
  3 11  900  0.2  0  1.8  0.30  0.25  8.0  0.03  1.7  0.55  0.24  0.4  0.05  6.5  0  0  11  0.0654  0.5743;
  4 12  900  0.2  0  1.8  0.30  0.25  8.0  0.03  1.7  0.55  0.25  0.4  0.05  6.5  0  0  12  0.0654  0.5743];

% exc_con, type 0 (simple static exciter): type mach TR KA TA TB TC Efdmax Efdmin
exc_con = [ ...
  0  1  0.01  200  0.05  0  0  5.0  -5.0;
  0  2  0.01  200  0.05  0  0  5.0  -5.0;
  0  3  0.01  200  0.05  0  0  5.0  -5.0;
  0  4  0.01  200  0.05  0  0  5.0  -5.0];

% pss_con: type mach K*Tw Tw T1 T2 T3 T4 max min
pss_con = [ ...
  1  1  100  10  0.05  0.01  0.05  0.01  0.2  -0.05;
  1  2  100  10  0.05  0.01  0.05  0.01  0.2  -0.05;
  1  3  100  10  0.05  0.01  0.05  0.01  0.2  -0.05;
  1  4  100  10  0.05  0.01  0.05  0.01  0.2  -0.05];

% tg_con, type 1 (steam): type mach wf 1/R Tmax Ts Tc T3 T4 T5
tg_con = [ ...
  1  1  1  25  1.0  0.1  0.5  0  1.25  5.0;
  1  2  1  25  1.0  0.1  0.5  0  1.25  5.0;
  1  3  1  25  1.0  0.1  0.5  0  1.25  5.0;
  1  4  1  25  1.0  0.1  0.5  0  1.25  5.0];

% load_con: bus  const-P share P  const-P share Q  const-I share P  const-I share Q
load_con = [ 4  0  0  0.5  0;
            14  0  0  0.5  0];
