/* The lung model of MODEL.md (as validation/independent/lung_scipy.py writes it) solved with
 * SUNDIALS CVODES: BDF, Newton with a dense difference-quotient Jacobian, and the forward
 * sensitivities of the 20 analysed parameters (staggered, CVODES's difference-quotient
 * sensitivity right-hand side, sensitivity error control on), at rtol = atol = 1e-8 on the
 * paper's grid 0, 0.01, ..., 4 s. The same computation `neolung sensitivity --params all` makes.
 * With the sensitivities' error control on, CVODES's difference quotients (accurate to about
 * √ε) cannot meet 1e-8 and the steps shrink (tens of thousands): `off` leaves the sensitivities
 * out of the error test, as CVODES users of difference-quotient sensitivities usually do.
 *
 *   cc -O2 -o lung_cvodes lung_cvodes.c -lsundials_cvodes -lsundials_nvecserial -lm
 *   ./lung_cvodes SCENARIO REPETITIONS on|off [SENSITIVITIES.csv]
 *
 * Prints JSON: the median and fastest wall time of one computation (ms), the steps, right-hand
 * sides and Jacobians of the last one. With a fourth argument, writes the scaled relative
 * sensitivities on the analysis window (t = 2.00 ... 3.99 s) as `t,output,<param>...`, the rows
 * of `neolung sensitivity --out`.
 */
#include <cvodes/cvodes.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <time.h>

/* Table SSparams and Table vary, the paper's units (as lung_scipy.py). */
enum { TLC, RV, RR, NU, CW, BETA, GAMMA, K, CF, DF, CC, DC, KC, VCMAX, RSM, RSD, KS, IU, CVE,
       RVE, RUM, KU, AMUS, DW, RUMULT, PAO, NP };
static const char *NAMES[NP] = {"TLC", "RV", "RR", "nu", "cw", "beta", "gamma", "k", "cF",
                                "dF", "cc", "dc", "Kc", "Vcmax", "Rsm", "Rsd", "Ks", "Iu",
                                "Cve", "Rve", "Rum", "Ku", "Amus", "dw", "Rumult", "Pao"};
/* μ_inc, in neolung's order. */
static const int ANALYSED[20] = {GAMMA, K,  RUM, AMUS, RUMULT, DW, RSM, CVE, VCMAX, RVE,
                                 DF,    IU, CC,  KS,   DC,     KU, RSD, KC,  CF,    BETA};

struct scenario {
  const char *name;
  double amus, dw, rumult, pao, pel0;
};
static const struct scenario SCENARIOS[6] = {
    {"high-none", 1.85, 0.48, 1.0, 0.0, 0.954}, {"high-grunt", 3.20, 0.48, 10.0, 0.0, 0.954},
    {"high-cpap", 2.21, 0.48, 1.0, 5.0, 0.954}, {"low-none", 2.78, 2.4, 1.0, 0.0, 2.015},
    {"low-grunt", 3.80, 2.4, 10.0, 0.0, 2.015}, {"low-cpap", 2.76, 2.4, 1.0, 5.0, 2.015}};

static void nominal(double *p, const struct scenario *s) {
  const double table[NP] = {63.0, 23.0, 60.0, 0.25, 0.0, 0.01, 1.0, 0.07, 0.1, 0.4, 4.4,
                            4.4,  0.1,  2.5,  12.0, 20.0, -15.0, 0.33, 0.005, 20.0, 20.0,
                            60.0, 0,    0,    0,    0};
  memcpy(p, table, sizeof table);
  p[AMUS] = s->amus;
  p[DW] = s->dw;
  p[RUMULT] = s->rumult;
  p[PAO] = s->pao;
}

/* Everything derived from the parameters, in ml, s, cmH2O (MODEL.md, Units), recomputed at
 * every evaluation so that CVODES's difference quotients in p see it move. */
static int rhs(realtype t, N_Vector yv, N_Vector ydv, void *data) {
  const double *p = data;
  const double *y = N_VGetArrayPointer(yv);
  double *yd = N_VGetArrayPointer(ydv);
  double kc = p[KC] / 1000, rsm = p[RSM] / 1000, rsd = p[RSD] / 1000, rve = p[RVE] / 1000;
  double rum = p[RUM] / 1000, iu = p[IU] / 1000, cve = p[CVE] * 1000, ku = p[KU] * 1e-6;
  double vc_ = p[TLC] - p[RV], f = p[RR] / 60.0;
  double e = exp(p[CF] / p[DF]);
  double alpha = ((1.0 + e) * p[BETA] - p[GAMMA]) / e;
  double bw = p[NU] * vc_ / log(1.0 + exp(-p[CW] / p[DW]));
  double vdot = y[0], vc = y[1], pel = y[2], pve = y[3];
  if (!(vc > 0.0 && vc < p[VCMAX])) return 1; /* recoverable: CVODES retries smaller */
  double pmus = p[AMUS] * cos(2.0 * M_PI * f * t) - p[AMUS];
  double sig = 1.0 / (1.0 + exp(-(pel - p[CF]) / p[DF]));
  double frec = alpha + (p[GAMMA] - alpha) * sig;
  double dfrec = (p[GAMMA] - alpha) * sig * (1.0 - sig) / p[DF];
  double ekp = exp(-p[K] * pel);
  double va = vc_ * (1.0 - ekp) * frec + p[RV];
  double ca = vc_ * p[K] * ekp * frec + vc_ * (1.0 - ekp) * dfrec;
  double pcw = p[CW] + p[DW] * log(expm1((va + vc - p[RV]) / bw));
  double ptm = p[CC] - p[DC] * log(p[VCMAX] / vc - 1.0);
  double ppl = pcw + pmus, pa = pel + pve + ppl, pc = ptm + ppl;
  double rc = kc * (p[VCMAX] / vc) * (p[VCMAX] / vc);
  double rs = rsd * exp(p[KS] * (va - p[RV]) / vc_) + rsm;
  double ru = rum + ku * fabs(vdot);
  if (vdot < 0.0) ru *= p[RUMULT];
  double vdot_a = (pc - pa) / rs, pu = pc + rc * vdot;
  yd[0] = (p[PAO] - pu - ru * vdot) / iu;
  yd[1] = vdot - vdot_a;
  yd[2] = vdot_a / ca;
  yd[3] = (vdot_a - pve / rve) / cve;
  return 0;
}

/* The observables: V̇ and P_pl. */
static void observe(const double *p, double t, const double *y, double *out) {
  double vc_ = p[TLC] - p[RV], f = p[RR] / 60.0, e = exp(p[CF] / p[DF]);
  double alpha = ((1.0 + e) * p[BETA] - p[GAMMA]) / e;
  double bw = p[NU] * vc_ / log(1.0 + exp(-p[CW] / p[DW]));
  double sig = 1.0 / (1.0 + exp(-(y[2] - p[CF]) / p[DF]));
  double frec = alpha + (p[GAMMA] - alpha) * sig;
  double va = vc_ * (1.0 - exp(-p[K] * y[2])) * frec + p[RV];
  out[0] = y[0];
  out[1] = p[CW] + p[DW] * log(expm1((va + y[1] - p[RV]) / bw)) +
           p[AMUS] * cos(2.0 * M_PI * f * t) - p[AMUS];
}

#define NT 401
#define NS 20

struct run {
  double ms;
  long steps, rhs, jacs;
  double y[NT][4], s[NT][NS][4]; /* states and ∂x/∂μ (unscaled) */
};

static int solve(SUNContext ctx, const struct scenario *sc, int errcon, struct run *r) {
  double p[NP], pbar[NS];
  int plist[NS];
  nominal(p, sc);
  for (int j = 0; j < NS; j++) {
    plist[j] = ANALYSED[j];
    pbar[j] = fabs(p[ANALYSED[j]]);
  }
  struct timespec a, b;
  clock_gettime(CLOCK_MONOTONIC, &a);
  N_Vector y = N_VNew_Serial(4, ctx);
  double *y0 = N_VGetArrayPointer(y);
  y0[0] = 0.0, y0[1] = 0.1, y0[2] = sc->pel0, y0[3] = 0.0;
  void *mem = CVodeCreate(CV_BDF, ctx);
  CVodeInit(mem, rhs, 0.0, y);
  CVodeSStolerances(mem, 1e-8, 1e-8);
  CVodeSetUserData(mem, p);
  CVodeSetMaxNumSteps(mem, 200000);
  SUNMatrix A = SUNDenseMatrix(4, 4, ctx);
  SUNLinearSolver ls = SUNLinSol_Dense(y, A, ctx);
  CVodeSetLinearSolver(mem, ls, A);
  N_Vector *yS = N_VCloneVectorArray(NS, y);
  for (int j = 0; j < NS; j++) N_VConst(0.0, yS[j]);
  CVodeSensInit(mem, NS, CV_STAGGERED, NULL, yS);
  CVodeSensEEtolerances(mem);
  CVodeSetSensErrCon(mem, errcon ? SUNTRUE : SUNFALSE);
  CVodeSetSensParams(mem, p, pbar, plist);
  int flag = 0;
  for (int i = 0; i < NT; i++) {
    double tout = 0.01 * i, t = 0.0;
    if (i > 0) {
      flag = CVode(mem, tout, y, &t, CV_NORMAL);
      if (flag < 0) break;
    }
    CVodeGetSens(mem, &t, yS);
    memcpy(r->y[i], N_VGetArrayPointer(y), sizeof r->y[i]);
    for (int j = 0; j < NS; j++) memcpy(r->s[i][j], N_VGetArrayPointer(yS[j]), sizeof r->s[i][j]);
  }
  clock_gettime(CLOCK_MONOTONIC, &b);
  r->ms = (b.tv_sec - a.tv_sec) * 1e3 + (b.tv_nsec - a.tv_nsec) * 1e-6;
  long nfe = 0, nfes = 0, nfels = 0;
  CVodeGetNumSteps(mem, &r->steps);
  CVodeGetNumRhsEvals(mem, &nfe);
  CVodeGetSensNumRhsEvals(mem, &nfes);
  CVodeGetNumLinRhsEvals(mem, &nfels);
  CVodeGetNumJacEvals(mem, &r->jacs);
  r->rhs = nfe + nfes + nfels;
  N_VDestroyVectorArray(yS, NS);
  CVodeFree(&mem);
  SUNLinSolFree(ls);
  SUNMatDestroy(A);
  N_VDestroy(y);
  return flag < 0 ? flag : 0;
}

/* Ŝ on the window: μ_j ∂y/∂μ_j / max|y| over 2 ≤ t < 4, ∂P_pl/∂μ by the chain rule through
 * a central difference of the observable in (x, μ) (P_pl depends on both). */
static void write_scaled(const char *path, const struct scenario *sc, const struct run *r) {
  double p[NP];
  nominal(p, sc);
  double out[NT][2], scale[2] = {0, 0};
  for (int i = 200; i < 400; i++) {
    observe(p, 0.01 * i, r->y[i], out[i]);
    for (int k = 0; k < 2; k++) scale[k] = fmax(scale[k], fabs(out[i][k]));
  }
  FILE *fp = fopen(path, "w");
  fprintf(fp, "t,output");
  for (int j = 0; j < NS; j++) fprintf(fp, ",%s", NAMES[ANALYSED[j]]);
  fprintf(fp, "\n");
  for (int k = 0; k < 2; k++) {
    for (int i = 200; i < 400; i++) {
      fprintf(fp, "%.2f,%s", 0.01 * i, k == 0 ? "Vdot" : "Ppl");
      for (int j = 0; j < NS; j++) {
        int q = ANALYSED[j];
        double h = 1e-6, d = 0.0, x[4], o[2], oo[2];
        /* total derivative of the observable: ∂h/∂x · ∂x/∂μ + ∂h/∂μ */
        for (int side = -1; side <= 1; side += 2) {
          double pp[NP];
          memcpy(pp, p, sizeof pp);
          pp[q] = p[q] * (1.0 + side * h);
          for (int m = 0; m < 4; m++) x[m] = r->y[i][m] + side * h * p[q] * r->s[i][j][m];
          observe(pp, 0.01 * i, x, side < 0 ? oo : o);
        }
        d = (o[k] - oo[k]) / (2.0 * h); /* μ ∂y/∂μ */
        fprintf(fp, ",%.10e", d / scale[k]);
      }
      fprintf(fp, "\n");
    }
  }
  fclose(fp);
}

static int cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

int main(int argc, char **argv) {
  if (argc < 4 || (strcmp(argv[3], "on") != 0 && strcmp(argv[3], "off") != 0)) {
    fprintf(stderr, "usage: %s SCENARIO REPETITIONS on|off [SENSITIVITIES.csv]\n", argv[0]);
    return 2;
  }
  int errcon = strcmp(argv[3], "on") == 0;
  const struct scenario *sc = NULL;
  for (int i = 0; i < 6; i++)
    if (strcmp(argv[1], SCENARIOS[i].name) == 0) sc = &SCENARIOS[i];
  int reps = atoi(argv[2]);
  if (!sc || reps < 1) {
    fprintf(stderr, "unknown scenario '%s' or bad repetitions '%s'\n", argv[1], argv[2]);
    return 2;
  }
  SUNContext ctx;
  SUNContext_Create(NULL, &ctx);
  struct run *r = malloc(sizeof *r);
  double *ms = malloc(reps * sizeof *ms);
  for (int k = 0; k < reps; k++) {
    if (solve(ctx, sc, errcon, r) != 0) {
      fprintf(stderr, "%s: CVODES failed\n", sc->name);
      return 1;
    }
    ms[k] = r->ms;
  }
  qsort(ms, reps, sizeof *ms, cmp);
  printf("{\"scenario\": \"%s\", \"median_ms\": %.4f, \"fastest_ms\": %.4f, \"steps\": %ld, "
         "\"rhs_evals\": %ld, \"jacobians\": %ld}\n",
         sc->name, ms[reps / 2], ms[0], r->steps, r->rhs, r->jacs);
  if (argc > 4) write_scaled(argv[4], sc, r);
  SUNContext_Free(&ctx);
  return 0;
}
