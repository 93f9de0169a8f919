% Kundur two-area system in Power System Toolbox (PST) data format.
%
% Written for pssynth's tests from the published book data (P. Kundur, "Power System
% Stability and Control", Example 12.6, as in pssynth's built-in ``kundur`` case).
% It is NOT a copy of any PST distribution file: the
% numbers below are the book's, laid out in PST's column conventions.
%
% 60 Hz, system base 100 MVA. Generators 900 MVA, 20 kV; step-up transformers
% j0.15 pu on 900 MVA (= j0.15/9 on 100 MVA), nominal taps. Lines at 230 kV with
% r = 0.0001, x = 0.001, b = 0.00175 pu/km on 100 MVA.
% Saturation: the book gives Asat = 0.015, Bsat = 9.6, psiT1 = 0.9; PST takes
% S(1.0) = Asat*exp(Bsat*(1.0-0.9))/1.0 = 0.0392 and S(1.2) = Asat*exp(Bsat*0.3)/1.2
% = 0.2227 (derived here, not printed in the book).
% Loads: P constant current, Q constant impedance (the book's small-signal choice).
% PSS: the book's KSTAB = 20 (column 3 holds KSTAB*TW = 200), TW = 10 s, T1 = 0.05, T2 = 0.02, T3 = 3.0, T4 = 5.4 s;
% the output limits +-0.2 pu are assumed (not part of Example 12.6).

basmva = 100;
sys_freq = 60;

% bus: 1 number, 2 V, 3 angle (deg), 4 p_gen, 5 q_gen, 6 p_load, 7 q_load, 8 G, 9 B,
%      10 type (1 swing, 2 PV, 3 PQ), 11 q_max, 12 q_min, 13 kV, 14 v_max, 15 v_min
bus = [ ...
  1  1.03  20.2  7.00  1.85  0     0     0  0     1  99 -99  20   1.5  0.5;
  2  1.01  10.5  7.00  2.35  0     0     0  0     2  99 -99  20   1.5  0.5;
  3  1.03  -6.8  7.19  1.76  0     0     0  0     2  99 -99  20   1.5  0.5;
  4  1.01 -17.0  7.00  2.02  0     0     0  0     2  99 -99  20   1.5  0.5;
  5  1.0    0    0     0     0     0     0  0     3   0   0  230  1.5  0.5;
  6  1.0    0    0     0     0     0     0  0     3   0   0  230  1.5  0.5;
  7  1.0    0    0     0     9.67  1.00  0  2.00  3   0   0  230  1.5  0.5;
  8  1.0    0    0     0     0     0     0  0     3   0   0  230  1.5  0.5;
  9  1.0    0    0     0    17.67  1.00  0  3.50  3   0   0  230  1.5  0.5;
 10  1.0    0    0     0     0     0     0  0     3   0   0  230  1.5  0.5;
 11  1.0    0    0     0     0     0     0  0     3   0   0  230  1.5  0.5];

% line: 1 from, 2 to, 3 r, 4 x, 5 b (total), 6 tap (0 = line), 7 shift (deg),
%       8 tapmax, 9 tapmin, 10 tapsize
line = [ ...
  1  5  0          0.15/9     0           1.0  0  0  0  0;   % step-up transformers
  2  6  0          0.15/9     0           1.0  0  0  0  0;
  3 11  0          0.15/9     0           1.0  0  0  0  0;
  4 10  0          0.15/9     0           1.0  0  0  0  0;
  5  6  25*0.0001  25*0.001   25*0.00175  0    0  0  0  0;   % 25 km
  6  7  10*0.0001  10*0.001   10*0.00175  0    0  0  0  0;   % 10 km
  7  8  110*0.0001 110*0.001  110*0.00175 0    0  0  0  0;   % 110 km, circuit 1
  7  8  110*0.0001 110*0.001  110*0.00175 0    0  0  0  0;   % 110 km, circuit 2
  8  9  110*0.0001 110*0.001  110*0.00175 0    0  0  0  0;
  8  9  110*0.0001 110*0.001  110*0.00175 0    0  0  0  0;
  9 10  10*0.0001  10*0.001   10*0.00175  0    0  0  0  0;
 10 11  25*0.0001  25*0.001   25*0.00175  0    0  0  0  0];

% mac_con: 1 machine, 2 bus, 3 MVA, 4 x_l, 5 r_a, 6 x_d, 7 x'_d, 8 x"_d, 9 T'_do,
%          10 T"_do, 11 x_q, 12 x'_q, 13 x"_q, 14 T'_qo, 15 T"_qo, 16 H, 17 d_o,
%          18 d_1, 19 bus, 20 S(1.0), 21 S(1.2)
mac_con = [ ...
  1 1 900 0.2 0.0025 1.8 0.3 0.25 8.0 0.03 1.7 0.55 0.25 0.4 0.05 6.5   0 0 1 0.0392 0.2227;
  2 2 900 0.2 0.0025 1.8 0.3 0.25 8.0 0.03 1.7 0.55 0.25 0.4 0.05 6.5   0 0 2 0.0392 0.2227;
  3 3 900 0.2 0.0025 1.8 0.3 0.25 8.0 0.03 1.7 0.55 0.25 0.4 0.05 6.175 0 0 3 0.0392 0.2227;
  4 4 900 0.2 0.0025 1.8 0.3 0.25 8.0 0.03 1.7 0.55 0.25 0.4 0.05 6.175 0 0 4 0.0392 0.2227];

% exc_con (type 0, simple exciter): 1 type, 2 machine, 3 T_R, 4 K_A, 5 T_A, 6 T_B,
%          7 T_C, 8 Efd_max, 9 Efd_min   (thyristor exciter, KA = 200, TR = 0.01 s)
exc_con = [ ...
  0 1 0.01 200 0 0 0 99 -99;
  0 2 0.01 200 0 0 0 99 -99;
  0 3 0.01 200 0 0 0 99 -99;
  0 4 0.01 200 0 0 0 99 -99];

% pss_con: 1 type (1 speed), 2 machine, 3 K*T_w (PST's convention), 4 T_w, 5 T_1, 6 T_2, 7 T_3, 8 T_4,
%          9 max, 10 min
pss_con = [ ...
  1 1 200 10 0.05 0.02 3.0 5.4 0.2 -0.2;
  1 2 200 10 0.05 0.02 3.0 5.4 0.2 -0.2;
  1 3 200 10 0.05 0.02 3.0 5.4 0.2 -0.2;
  1 4 200 10 0.05 0.02 3.0 5.4 0.2 -0.2];

% load_con: 1 bus, 2 const P share, 3 const Q share, 4 const-current P share,
%           5 const-current Q share (the rest constant impedance)
load_con = [ 7 0 0 1 0;
             9 0 0 1 0];
