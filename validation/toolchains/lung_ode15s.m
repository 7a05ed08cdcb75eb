% The paper's toolchain for the same computation: the lung model of MODEL.md (as
% validation/independent/lung_scipy.py writes it) solved with ode15s, and the relative
% sensitivities of the 20 analysed parameters by the paper's forward differences (ALGORITHMS.md:
% in theta = ln mu, h = 1e-4 max(|theta|, 1) sign(theta); one perturbed solve a parameter, 21
% solves in all), at
% RelTol = AbsTol = 1e-8 on the grid 0, 0.01, ..., 4 s. Run with GNU Octave (MATLAB's ode15s is
% not available here):
%
%   octave --no-gui --quiet validation/toolchains/lung_ode15s.m SCENARIO REPETITIONS
%
% Prints JSON: the median and fastest wall time of the 21 solves (ms).
1;

function [p, pel0] = nominal(scenario)
  names = {'TLC','RV','RR','nu','cw','beta','gamma','k','cF','dF','cc','dc','Kc','Vcmax', ...
           'Rsm','Rsd','Ks','Iu','Cve','Rve','Rum','Ku','Amus','dw','Rumult','Pao'};
  v = [63 23 60 0.25 0 0.01 1 0.07 0.1 0.4 4.4 4.4 0.1 2.5 12 20 -15 0.33 0.005 20 20 60 0 0 0 0];
  p = cell2struct(num2cell(v), names, 2);
  table = struct('high_none', [1.85 0.48 1 0 0.954], 'high_grunt', [3.20 0.48 10 0 0.954], ...
                 'high_cpap', [2.21 0.48 1 5 0.954], 'low_none', [2.78 2.4 1 0 2.015], ...
                 'low_grunt', [3.80 2.4 10 0 2.015], 'low_cpap', [2.76 2.4 1 5 2.015]);
  s = table.(strrep(scenario, '-', '_'));
  p.Amus = s(1); p.dw = s(2); p.Rumult = s(3); p.Pao = s(4); pel0 = s(5);
end

function c = constants(p)
  c = p;
  c.Kc = p.Kc / 1000; c.Rsm = p.Rsm / 1000; c.Rsd = p.Rsd / 1000; c.Rve = p.Rve / 1000;
  c.Rum = p.Rum / 1000; c.Iu = p.Iu / 1000; c.Cve = p.Cve * 1000; c.Ku = p.Ku * 1e-6;
  c.VC = p.TLC - p.RV; c.f = p.RR / 60;
  e = exp(p.cF / p.dF);
  c.alpha = ((1 + e) * p.beta - p.gamma) / e;
  c.bw = p.nu * c.VC / log(1 + exp(-p.cw / p.dw));
end

function dy = rhs(t, y, c)
  vdot = y(1); vc = y(2); pel = y(3); pve = y(4);
  pmus = c.Amus * cos(2 * pi * c.f * t) - c.Amus;
  sig = 1 / (1 + exp(-(pel - c.cF) / c.dF));
  frec = c.alpha + (c.gamma - c.alpha) * sig;
  dfrec = (c.gamma - c.alpha) * sig * (1 - sig) / c.dF;
  ekp = exp(-c.k * pel);
  va = c.VC * (1 - ekp) * frec + c.RV;
  ca = c.VC * c.k * ekp * frec + c.VC * (1 - ekp) * dfrec;
  pcw = c.cw + c.dw * log(expm1((va + vc - c.RV) / c.bw));
  ptm = c.cc - c.dc * log(c.Vcmax / vc - 1);
  ppl = pcw + pmus; pa = pel + pve + ppl; pc = ptm + ppl;
  rc = c.Kc * (c.Vcmax / vc)^2;
  rs = c.Rsd * exp(c.Ks * (va - c.RV) / c.VC) + c.Rsm;
  ru = c.Rum + c.Ku * abs(vdot);
  if vdot < 0
    ru = ru * c.Rumult;
  end
  vdot_a = (pc - pa) / rs; pu = pc + rc * vdot;
  dy = [(c.Pao - pu - ru * vdot) / c.Iu; vdot - vdot_a; vdot_a / ca; (vdot_a - pve / c.Rve) / c.Cve];
end

function y = run(p, pel0, times)
  c = constants(p);
  % Octave's ode15s (SUNDIALS IDA) fails its error test at t = 0 with its own first step, where
  % dVdot/dt is about 3e4 ml/s^2: start with a small one.
  opts = odeset('RelTol', 1e-8, 'AbsTol', 1e-8, 'InitialStep', 1e-7);
  sol = ode15s(@(t, y) rhs(t, y, c), times, [0; 0.1; pel0; 0], opts);
  y = sol.y;
end

args = argv();
scenario = args{1};
reps = str2double(args{2});
analysed = {'gamma','k','Rum','Amus','Rumult','dw','Rsm','Cve','Vcmax','Rve','dF','Iu','cc', ...
            'Ks','dc','Ku','Rsd','Kc','cF','beta'};
times = (0:400) * 0.01;
[p, pel0] = nominal(scenario);
ms = zeros(1, reps);
for r = 1:reps
  t0 = tic;
  y0 = run(p, pel0, times);
  for j = 1:numel(analysed)
    th = log(abs(p.(analysed{j})));
    h = 1e-4 * max(abs(th), 1) * (1 - 2 * (th < 0));
    q = p;
    q.(analysed{j}) = p.(analysed{j}) * exp(h);
    yj = run(q, pel0, times);
    s = (yj - y0) / h; % relative sensitivities of the states (the paper's forward difference)
  end
  ms(r) = toc(t0) * 1000;
end
ms = sort(ms);
printf('{"scenario": "%s", "median_ms": %.1f, "fastest_ms": %.1f}\n', ...
       scenario, ms(ceil(reps / 2)), ms(1));
