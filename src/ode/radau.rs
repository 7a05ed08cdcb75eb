//! The Radau IIA (order 5) stepper: simplified Newton on the real parts, staggered exact solve of
//! the derivative parts, RADAU5's embedded error estimate and step-size control (with Gustafsson's
//! predictive controller), stepping exactly onto the output grid.
// Indices run over const-size stage and state arrays ([_; N], [_; 3]) in loops bounded by
// those sizes; no index depends on input.
#![allow(clippy::indexing_slicing)]

use super::{
    Event, FailureKind, IntegrationError, OdeSystem, Options, OptionsError, ReplayFailure,
    RhsError, Segment, Side, SmallLu, Solution, StageLu, Stats, StepFailure, TimeTerms, Trajectory,
};
use crate::scalar::Scalar;
use nalgebra::Complex;

/// Method constants of the 3-stage Radau IIA method.
struct Tableau {
    c: [f64; 3],
    a: [[f64; 3]; 3],
    /// Coefficients of the embedded error estimate (RADAU5's DD1..DD3).
    dd: [f64; 3],
    /// The real eigenvalue γ of A⁻¹ (RADAU5's U1 after inversion).
    gamma0: f64,
    /// The complex pair α ± iβ of A⁻¹.
    alpha: f64,
    beta: f64,
    /// T with T⁻¹ A⁻¹ T = [[γ, 0, 0], [0, α, β], [0, −β, α]], and its inverse.
    t: [[f64; 3]; 3],
    ti: [[f64; 3]; 3],
}

impl Tableau {
    fn new() -> Self {
        use nalgebra::{Complex, Matrix3};
        let s6 = 6f64.sqrt();
        let a = [
            [
                (88.0 - 7.0 * s6) / 360.0,
                (296.0 - 169.0 * s6) / 1800.0,
                (-2.0 + 3.0 * s6) / 225.0,
            ],
            [
                (296.0 + 169.0 * s6) / 1800.0,
                (88.0 + 7.0 * s6) / 360.0,
                (-2.0 - 3.0 * s6) / 225.0,
            ],
            [(16.0 - s6) / 36.0, (16.0 + s6) / 36.0, 1.0 / 9.0],
        ];
        // Eigenvalues of A in closed form (RADAU5): u1 real, alph ± i·beta.
        let (c81, c9) = (81f64.cbrt(), 9f64.cbrt());
        let u1 = (6.0 + c81 - c9) / 30.0;
        let alph = (12.0 - c81 + c9) / 60.0;
        let bet = (c81 + c9) * 3f64.sqrt() / 60.0;
        let cno = alph * alph + bet * bet;
        let (gamma0, alpha, beta) = (1.0 / u1, alph / cno, bet / cno);
        let am = Matrix3::from_fn(|i, j| a[i][j]);
        let m = am.try_inverse().unwrap_or_else(Matrix3::identity);
        // Eigenvectors as cross products of two rows of (M − λI), valid over any field.
        let cross = |r1: [Complex<f64>; 3], r2: [Complex<f64>; 3]| {
            [
                r1[1] * r2[2] - r1[2] * r2[1],
                r1[2] * r2[0] - r1[0] * r2[2],
                r1[0] * r2[1] - r1[1] * r2[0],
            ]
        };
        let shifted = |lam: Complex<f64>, i: usize| -> [Complex<f64>; 3] {
            std::array::from_fn(|j| {
                Complex::new(m[(i, j)], 0.0) - if i == j { lam } else { Complex::new(0.0, 0.0) }
            })
        };
        let g = Complex::new(gamma0, 0.0);
        let t1 = cross(shifted(g, 0), shifted(g, 1));
        let lam = Complex::new(alpha, beta);
        let v = cross(shifted(lam, 0), shifted(lam, 1));
        let tm = Matrix3::from_fn(|i, j| match j {
            0 => t1[i].re,
            1 => v[i].re,
            _ => v[i].im,
        });
        let tim = tm.try_inverse().unwrap_or_else(Matrix3::identity);
        Tableau {
            c: [(4.0 - s6) / 10.0, (4.0 + s6) / 10.0, 1.0],
            a,
            dd: [
                -(13.0 + 7.0 * s6) / 3.0,
                (-13.0 + 7.0 * s6) / 3.0,
                -1.0 / 3.0,
            ],
            gamma0,
            alpha,
            beta,
            t: std::array::from_fn(|i| std::array::from_fn(|j| tm[(i, j)])),
            ti: std::array::from_fn(|i| std::array::from_fn(|j| tim[(i, j)])),
        }
    }
}

/// Redos of a step aimed at a kink to end it on the root of the switch function (Newton
/// converges in one or two).
const MAX_LANDING_REFINEMENTS: usize = 4;

// RADAU5's step-size control constants.
const SAFE: f64 = 0.9;
/// RADAU5's THET: reuse the Jacobian after a Newton iteration contracting faster than this.
const THET: f64 = 0.001;
const FAC_LEFT: f64 = 5.0; // h may shrink by at most 1/5 per step
const FAC_RIGHT: f64 = 0.125; // and grow by at most 8

/// A right-hand side in scalar `E`, as the error estimate's refinement evaluates it.
type RhsFn<'a, E, const N: usize> = dyn Fn(f64, &[E; N]) -> Result<[E; N], RhsError> + 'a;

/// Outcome of the Newton iteration.
/// f at a step's start or end: real parts, and derivative parts where they are controlled.
type EndDerivatives<S, const N: usize> = ([f64; N], Option<[<S as OdeSystem<N>>::Scalar; N]>);

/// What [`Radau::start`] gives: f at the start and the first step size.
type Start<S, const N: usize> = (EndDerivatives<S, N>, f64);

/// A step's real stage increments and their derivative parts.
#[derive(Clone, Copy)]
struct Stages<'a, D, const N: usize> {
    z: &'a [[f64; N]; 3],
    zd: &'a [[D; N]; 3],
}

/// The kink a step is aimed at, and how often its end has been moved onto the switch's root.
#[derive(Default)]
struct Kinks {
    /// The time of a kink of the right-hand side that the next step is shortened to end on.
    landing: Option<f64>,
    refinements: usize,
}

/// What the kink tracker decides about an attempted step.
enum KinkStep {
    /// Redo the step with this size (to end on a kink).
    Redo(f64),
    /// The step started on the wrong branch: switch and redo it.
    Flip,
    /// Go on; `landed` if the step ends on a kink.
    Proceed { landed: bool },
}

/// The step-size controller's memory: RADAU5's error-based factor and Gustafsson's predictive
/// controller, with the history dropped across kinks.
struct Controller {
    first: bool,
    reject: bool,
    h_acc: f64,
    err_acc: f64,
    /// After a kink the step-size history belongs to the other branch: the first accepted
    /// step after it skips the predictive controller, and its size, per branch entered, is
    /// the first trial at the next kink of the same kind (breaths repeat them).
    after_kink: bool,
    first_after_kink: [Option<f64>; 2],
}

/// An accepted step, as the controller needs it.
struct Accepted {
    err: f64,
    h_step: f64,
    quot: f64,
    h_new: f64,
    landed: bool,
    /// The branch the next step is on.
    branch: usize,
    reuse_jacobian: bool,
    /// Whether the predictive controller applies (adaptive steps, after the first).
    predictive: bool,
}

impl Controller {
    fn new() -> Self {
        Controller {
            first: true,
            reject: false,
            h_acc: 0.0,
            err_acc: 1e-2,
            after_kink: false,
            first_after_kink: [None; 2],
        }
    }

    /// RADAU5's step-size factor from the error and the Newton iterations: `(quot, h_step / quot)`.
    fn proposal(&self, err: f64, newt: usize, h_step: f64, newton_max_iter: usize) -> (f64, f64) {
        let nit = newton_max_iter as f64;
        let fac = SAFE.min(SAFE * (1.0 + 2.0 * nit) / (newt as f64 + 2.0 * nit));
        let quot = FAC_RIGHT.max(FAC_LEFT.min(err.sqrt().sqrt() / fac));
        (quot, h_step / quot)
    }

    /// The next trial after a failed error test.
    fn rejected(&mut self, h_step: f64, h_new: f64) -> f64 {
        self.reject = true;
        if self.first { 0.1 * h_step } else { h_new }
    }

    /// The next step size after an accepted step (before h_max and fixed steps).
    fn accepted(&mut self, a: Accepted) -> f64 {
        let (mut quot, mut h_new) = (a.quot, a.h_new);
        if std::mem::replace(&mut self.after_kink, a.landed) {
            // What this step's own error says the first step after such a kink should be.
            self.first_after_kink[a.branch] = Some(h_new);
        } else if a.predictive {
            let facgus =
                (self.h_acc / a.h_step) * (a.err * a.err / self.err_acc).sqrt().sqrt() / SAFE;
            quot = quot.max(FAC_RIGHT.max(FAC_LEFT.min(facgus)));
            h_new = a.h_step / quot;
        }
        self.h_acc = a.h_step;
        self.err_acc = a.err.max(1e-2);
        self.first = false;
        if self.reject {
            h_new = h_new.min(a.h_step);
        }
        // RADAU5 (QUOT1, QUOT2): after a fast Newton contraction, keep h for a change this
        // small, so the next step reuses the factorization.
        if a.reuse_jacobian && (1.0..=1.2).contains(&(h_new / a.h_step)) {
            h_new = a.h_step;
        }
        self.reject = false;
        if a.landed
            && let Some(h_kink) = self.first_after_kink[a.branch]
        {
            h_new = h_new.min(h_kink);
        }
        h_new
    }
}

enum Newton {
    Converged {
        iterations: usize,
        /// The contraction rate (RADAU5's θ; `THET` when one iteration sufficed).
        theta: f64,
    },
    /// Failed; retry with `h · factor`, for `reason`.
    Failed { factor: f64, reason: StepFailure },
}

impl Newton {
    /// Failed for `reason`; retry with half the step.
    #[inline(always)]
    fn halved(reason: StepFailure) -> Newton {
        Newton::Failed {
            factor: 0.5,
            reason,
        }
    }
}

/// Solves `y' = f(t, y)` from `(t0, y0)`, returning the state at each time of `t_out`
/// (non-decreasing, ≥ t0; a time equal to t0 returns `y0`).
pub fn solve<S, const N: usize>(
    sys: &S,
    t0: f64,
    y0: [S::Scalar; N],
    t_out: &[f64],
    opts: &Options,
) -> Result<Solution<S::Scalar, N>, IntegrationError>
where
    S: OdeSystem<N>,
{
    Radau::new(sys, opts)
        .run(t0, y0, t_out, &[])
        .map(|(sol, _)| sol)
}

/// [`solve`], also ending a step on every time of `stops` (increasing; those outside
/// `(t0, last output]` are ignored) without an output there: known times where the right-hand
/// side changes its formula (a breath's onset, the end of its inspiration), so that no step
/// straddles one.
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// use neolung::ode::{Options, solve, solve_stopping};
/// let opts = Options::default();
/// let plain = solve(&Oscillator, 0.0, [1.0, 0.0], &[2.0], &opts).unwrap();
/// let stopped = solve_stopping(&Oscillator, 0.0, [1.0, 0.0], &[2.0], &[0.7, 1.3], &opts).unwrap();
/// assert_eq!(stopped.t, [2.0]); // no output at the stops
/// assert!((stopped.y[0][0] - plain.y[0][0]).abs() < 1e-6);
/// ```
pub fn solve_stopping<S, const N: usize>(
    sys: &S,
    t0: f64,
    y0: [S::Scalar; N],
    t_out: &[f64],
    stops: &[f64],
    opts: &Options,
) -> Result<Solution<S::Scalar, N>, IntegrationError>
where
    S: OdeSystem<N>,
{
    Radau::new(sys, opts)
        .run(t0, y0, t_out, stops)
        .map(|(sol, _)| sol)
}

/// [`solve`] on a real system, also returning its accepted steps for [`replay`].
pub fn solve_recorded<S, const N: usize>(
    sys: &S,
    t0: f64,
    y0: [f64; N],
    t_out: &[f64],
    opts: &Options,
) -> Result<(Solution<f64, N>, Trajectory<N>), IntegrationError>
where
    S: OdeSystem<N, Scalar = f64>,
{
    solve_recorded_stopping(sys, t0, y0, t_out, &[], opts)
}

/// [`solve_recorded`] with the steps also ending on `stops` ([`solve_stopping`]).
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// use neolung::ode::{Options, solve_recorded_stopping, solve_stopping};
/// let opts = Options::default();
/// let (sol, traj) = solve_recorded_stopping(&Oscillator, 0.0, [1.0, 0.0], &[2.0], &[0.5], &opts).unwrap();
/// let direct = solve_stopping(&Oscillator, 0.0, [1.0, 0.0], &[2.0], &[0.5], &opts).unwrap();
/// assert_eq!((sol.y, traj.steps()), (direct.y, direct.stats.steps));
/// ```
pub fn solve_recorded_stopping<S, const N: usize>(
    sys: &S,
    t0: f64,
    y0: [f64; N],
    t_out: &[f64],
    stops: &[f64],
    opts: &Options,
) -> Result<(Solution<f64, N>, Trajectory<N>), IntegrationError>
where
    S: OdeSystem<N, Scalar = f64>,
{
    let mut radau = Radau::new(sys, opts);
    radau.record = Some(Vec::new());
    let (sol, events) = radau.run(t0, y0, t_out, stops)?;
    let trajectory = Trajectory {
        t0,
        y0,
        events: events.unwrap_or_default(),
    };
    Ok((sol, trajectory))
}

/// The solution in the dual scalar of `sys` along the steps of a recorded real solve: only the
/// exact stage-sensitivity solve of each step, no Newton iteration, no error test. `sys` must be
/// the recorded system in a dual scalar, `y0` its initial state with derivative parts; its real
/// parts must equal the recorded initial state.
///
/// This is what [`solve`] in the dual scalar computes when [`Options::sens_error_control`] is
/// off (the derivative parts then do not steer the steps), for a fraction of the work.
///
/// ```
/// use neolung::ode::{replay, solve, solve_recorded, Options, OdeSystem, RhsError, Side, TimeTerms};
/// use neolung::scalar::Scalar;
/// use num_dual::DualSVec64;
/// // y' = -k y with k = 3 carrying the derivative direction: y = e^{-kt}, ∂y/∂k = -t e^{-kt}.
/// struct Decay<D>(D);
/// impl<D: Scalar> OdeSystem<1> for Decay<D> {
///     type Scalar = D;
///     fn rhs(&self, _t: f64, y: &[D; 1], _: Side) -> Result<[D; 1], RhsError> {
///         Ok([-self.0 * y[0]])
///     }
///     fn rhs_re(&self, _: &TimeTerms, y: &[f64; 1], _: Side) -> Result<[f64; 1], RhsError> {
///         Ok([-self.0.re() * y[0]])
///     }
///     fn jacobian(&self, _t: f64, _y: &[f64; 1], _: Side) -> Result<[[f64; 1]; 1], RhsError> {
///         Ok([[-self.0.re()]])
///     }
/// }
/// let mut opts = Options::default();
/// opts.sens_error_control = false;
/// let (real, steps) = solve_recorded(&Decay(3.0), 0.0, [1.0], &[1.0], &opts).unwrap();
/// let k = DualSVec64::<1>::from_parts(3.0, &[1.0]);
/// let y0 = [DualSVec64::<1>::from(1.0)];
/// let dual = replay(&Decay(k), y0, &steps, &opts).unwrap();
/// assert_eq!(dual.y[0][0].re, real.y[0][0]);
/// assert!((dual.y[0][0].deriv(0) - (-(-3f64).exp())).abs() < 1e-7);
/// // The same numbers as a direct dual solve, bit for bit.
/// let direct = solve(&Decay(k), 0.0, y0, &[1.0], &opts).unwrap();
/// assert_eq!(direct.y[0][0], dual.y[0][0]);
/// ```
pub fn replay<S, const N: usize>(
    sys: &S,
    y0: [S::Scalar; N],
    trajectory: &Trajectory<N>,
    opts: &Options,
) -> Result<Solution<S::Scalar, N>, IntegrationError>
where
    S: OdeSystem<N>,
{
    Radau::new(sys, opts)
        .replay(y0, &trajectory.whole())
        .map(|(sol, _)| sol)
}

/// [`replay`] of a [`Segment`] only, from `y0` (its real parts the segment's start state; its
/// derivative parts whatever the directions carry there): the outputs of the segment.
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// use neolung::ode::{Options, replay, replay_segment, solve_recorded};
/// let times: Vec<f64> = (1..=30).map(|i| 0.1 * i as f64).collect();
/// let opts = Options::default();
/// let (_, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &times, &opts).unwrap();
/// let all = replay(&Oscillator, [1.0, 0.0], &traj, &opts).unwrap();
/// let seg = traj.segment(1.0, 2.0);
/// let part = replay_segment(&Oscillator, seg.y0(), &seg, &opts).unwrap();
/// let k = seg.first_output();
/// assert_eq!(part.y[..], all.y[k..k + seg.outputs()]); // bit for bit
/// ```
pub fn replay_segment<S, const N: usize>(
    sys: &S,
    y0: [S::Scalar; N],
    segment: &Segment<'_, N>,
    opts: &Options,
) -> Result<Solution<S::Scalar, N>, IntegrationError>
where
    S: OdeSystem<N>,
{
    Radau::new(sys, opts)
        .replay(y0, segment)
        .map(|(sol, _)| sol)
}

/// [`replay_segment`], also returning the state at the segment's end (where the next segment
/// starts: its real parts are that segment's [`Segment::y0`]).
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// use neolung::ode::{Options, replay_segment_to_end, solve_recorded};
/// let opts = Options::default();
/// let (_, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &[1.0, 2.0, 3.0], &opts).unwrap();
/// let first = traj.segment(0.0, 1.5);
/// let (_, end) = replay_segment_to_end(&Oscillator, first.y0(), &first, &opts).unwrap();
/// assert_eq!(end, traj.segment(first.end(), 3.0).y0());
/// ```
pub fn replay_segment_to_end<S, const N: usize>(
    sys: &S,
    y0: [S::Scalar; N],
    segment: &Segment<'_, N>,
    opts: &Options,
) -> Result<Replayed<S::Scalar, N>, IntegrationError>
where
    S: OdeSystem<N>,
{
    Radau::new(sys, opts).replay(y0, segment)
}

/// A replayed stretch: its outputs and the state at its end.
type Replayed<D, const N: usize> = (Solution<D, N>, [D; N]);

/// A solve and, when recording, its events.
type Recorded<D, const N: usize> = (Solution<D, N>, Option<Vec<Event<N>>>);

/// What the step loop carries from one attempt to the next.
struct Walk<D, const N: usize> {
    t: f64,
    y: [D; N],
    /// f at `t`: real parts, and derivative parts where they enter the error norm.
    f0: ([f64; N], Option<[D; N]>),
    /// The next step size to try.
    h: f64,
    control: Controller,
    kinks: Kinks,
    /// Newton's convergence-rate memory (RADAU5's FACCON).
    faccon: f64,
    /// Collocation polynomial of the last accepted step (divided differences), for
    /// extrapolated Newton starting values.
    cont: Option<(f64, [[f64; N]; 3])>,
    last_failure: StepFailure,
    /// The Newton matrix's Jacobian, and whether the next step may use it again.
    jacobian: Option<(f64, Side, [[f64; N]; N])>,
    reuse_jacobian: bool,
    /// The stage increments in the full scalar, rewritten by every step.
    zd: [[D; N]; 3],
}

impl<D: Scalar, const N: usize> Walk<D, N> {
    fn new(t0: f64, y0: [D; N], f0: ([f64; N], Option<[D; N]>), h: f64) -> Self {
        Walk {
            t: t0,
            y: y0,
            f0,
            h,
            control: Controller::new(),
            kinks: Kinks::default(),
            faccon: 1.0,
            cont: None,
            last_failure: StepFailure::None,
            jacobian: None,
            reuse_jacobian: false,
            zd: [[D::from(0.0); N]; 3],
        }
    }

    /// The step failed for `reason`: try again with `h`.
    fn redo(&mut self, h: f64, reason: StepFailure) {
        self.last_failure = reason;
        self.h = h;
        self.control.reject = true;
    }
}

/// A step that passed the error test, as [`Radau::accept`] takes it.
struct Trial<D, const N: usize> {
    h_step: f64,
    t_new: f64,
    z: [[f64; N]; 3],
    y_new: [D; N],
    landed: bool,
    /// The Jacobian of the step's Newton matrix.
    jac0: [[f64; N]; N],
    err: f64,
    quot: f64,
    h_new: f64,
}

struct Radau<'a, S: OdeSystem<N>, const N: usize> {
    sys: &'a S,
    opts: &'a Options,
    tab: Tableau,
    rtol: f64,
    /// Per-component absolute tolerances (all `opts.atol` unless given per component).
    atol: [f64; N],
    fnewt: f64,
    stats: Stats,
    /// γ/h I − J: the real block of the transformed Newton matrix, and the error estimate's.
    real_lu: Option<SmallLu<f64, N>>,
    /// (α − iβ)/h I − J: the complex-pair block.
    pair_lu: Option<SmallLu<Complex<f64>, N>>,
    /// Exact stage matrix I − h (A⊗I) diag(J_1, J_2, J_3) for the derivative parts.
    sens_lu: StageLu<N>,
    /// The branch of a switched right-hand side the current step evaluates.
    side: Side,
    /// The accepted steps and outputs, when recording for [`replay`].
    record: Option<Vec<Event<N>>>,
    /// The step size and Jacobian `real_lu` and `pair_lu` were factored with.
    lu_key: Option<(f64, [[f64; N]; N])>,
    /// The time-only terms at the stage times of the last Newton iteration.
    stage_terms: [TimeTerms; 3],
    /// The last stage increment the Newton iteration evaluated f at, and f there.
    last_stage: ([f64; N], [f64; N]),
    /// The most step attempts: `max_steps` beyond one per output time and stop (each of which
    /// ends a step), so that a long recording's dense grid does not use up the limit.
    budget: usize,
    /// The Jacobian and f in the full scalar at the last stage of the step's derivative parts,
    /// evaluated with the derivative parts of the step's start.
    last_stage_dual: Option<StageDual<S::Scalar, N>>,
}

/// The real Jacobian and f in the full scalar at one stage.
type StageDual<D, const N: usize> = ([[f64; N]; N], [D; N]);

fn real_parts<D: Scalar, const N: usize>(y: &[D; N]) -> [f64; N] {
    std::array::from_fn(|i| y[i].re())
}

/// The derivative parts of each component, `zero` where none are stored.
fn parts_refs<'a, D: Scalar>(y: &'a [D], zero: &'a D::Parts) -> impl Fn(usize) -> &'a [f64] {
    move |i| {
        y.get(i)
            .and_then(Scalar::parts_ref)
            .unwrap_or(zero)
            .as_ref()
    }
}

impl<'a, S: OdeSystem<N>, const N: usize> Radau<'a, S, N> {
    fn new(sys: &'a S, opts: &'a Options) -> Self {
        // RADAU5's tolerance transformation: its estimate is O(h^4), the method O(h^5).
        let rtol = 0.1 * opts.rtol.powf(2.0 / 3.0);
        let given = |i: usize| match &opts.atol_components {
            Some(a) => a.get(i).copied().unwrap_or(opts.atol),
            None => opts.atol,
        };
        let atol = std::array::from_fn(|i| rtol * (given(i) / opts.rtol));
        let fnewt = (10.0 * f64::EPSILON / rtol).max(0.03f64.min(rtol.sqrt()));
        Radau {
            sys,
            opts,
            tab: Tableau::new(),
            rtol,
            atol,
            fnewt,
            stats: Stats::default(),
            real_lu: None,
            pair_lu: None,
            sens_lu: StageLu::new(),
            side: Side::Auto,
            record: None,
            lu_key: None,
            stage_terms: [TimeTerms::new(f64::NAN); 3],
            last_stage: ([f64::NAN; N], [f64::NAN; N]),
            last_stage_dual: None,
            budget: opts.max_steps,
        }
    }

    /// The switch function the steps end on: the system's, or with the sensitivity error
    /// control on, a kink of the derivative parts alone.
    fn switch(&self, t: f64, y: &[f64; N]) -> Option<f64> {
        let derivatives = S::Scalar::N_DERIV > 0 && self.opts.sens_error_control;
        (self.sys.switch(t, y)).or_else(|| {
            if derivatives {
                self.sys.derivative_switch(t, y)
            } else {
                None
            }
        })
    }

    fn fail(&self, kind: FailureKind, t: f64, h: f64, y: &[f64; N]) -> IntegrationError {
        IntegrationError {
            kind,
            t,
            h,
            state: y.to_vec(),
        }
    }

    /// Checks the options and output times, and evaluates f at the start: f's real parts,
    /// its derivative parts where they enter the error norm, and the first step size.
    fn start(
        &mut self,
        t0: f64,
        y0: &[S::Scalar; N],
        t_out: &[f64],
    ) -> Result<Start<S, N>, IntegrationError> {
        let y0_re = real_parts(y0);
        if let Err(e) = self.opts.validate() {
            return Err(self.fail(e.into(), t0, 0.0, &y0_re));
        }
        if let Some(a) = &self.opts.atol_components
            && a.len() != N
        {
            let e = OptionsError(format!("{} component tolerances for {N} states", a.len()));
            return Err(self.fail(e.into(), t0, 0.0, &y0_re));
        }
        let bad_times = !t0.is_finite()
            || t_out.iter().any(|t| !t.is_finite())
            || t_out.first().is_some_and(|&t| t < t0)
            || t_out.windows(2).any(|w| w[1] < w[0]);
        if bad_times {
            return Err(self.fail(
                FailureKind::BadOutputTimes(format!("t0 = {t0}, t_out = {t_out:?}")),
                t0,
                0.0,
                &y0_re,
            ));
        }
        self.side = self.initial_side(t0, &y0_re);
        // f(t, y): real parts on the f64 path (so real results do not depend on the scalar),
        // derivative parts only when they enter the error norm.
        let f0_re = match self.sys.rhs_re(&self.sys.time_terms(t0), &y0_re, self.side) {
            Ok(f) => f,
            Err(e) => return Err(self.fail(FailureKind::InitialState(e), t0, 0.0, &y0_re)),
        };
        self.stats.rhs_evals += 1;
        let f0 = match self.dual_rhs(t0, y0, self.side) {
            Ok(f) => f,
            Err(e) => return Err(self.fail(FailureKind::InitialState(e), t0, 0.0, &y0_re)),
        };
        let span = t_out.last().map_or(0.0, |&te| te - t0);
        let mut h = self
            .opts
            .fixed_step
            .or(self.opts.h0)
            .unwrap_or(1e-6)
            .min(self.opts.h_max);
        if span > 0.0 {
            h = h.min(span);
        }
        Ok(((f0_re, f0), h))
    }

    fn run(
        mut self,
        t0: f64,
        y0: [S::Scalar; N],
        t_out: &[f64],
        stops: &[f64],
    ) -> Result<Recorded<S::Scalar, N>, IntegrationError> {
        let (f0, h) = self.start(t0, &y0, t_out)?;
        if stops
            .windows(2)
            .any(|w| w[0].partial_cmp(&w[1]) != Some(std::cmp::Ordering::Less))
            || stops.iter().any(|s| !s.is_finite())
        {
            let kind = FailureKind::BadOutputTimes(format!("stops {stops:?} must increase"));
            return Err(self.fail(kind, t0, 0.0, &real_parts(&y0)));
        }
        self.budget = (self.opts.max_steps)
            .saturating_add(t_out.len())
            .saturating_add(stops.len());
        let mut w = Walk::new(t0, y0, f0, h);
        let mut k_stop = 0;
        let mut out_t = Vec::with_capacity(t_out.len());
        let mut out_y = Vec::with_capacity(t_out.len());
        let mut k_out = 0;
        while k_out < t_out.len() {
            // A stop within a sliver of the step's start or of the next output is that point.
            let sliver = 1e3 * f64::EPSILON * w.t.abs().max(1.0);
            while stops.get(k_stop).is_some_and(|&s| s <= w.t + sliver) {
                k_stop += 1;
            }
            // The next output, or a stop before it.
            let (target, is_output) = match stops.get(k_stop) {
                Some(&s) if s < t_out[k_out] - sliver => (s, false),
                _ => (t_out[k_out], true),
            };
            if target <= w.t {
                self.output(&mut out_t, &mut out_y, target, w.y);
                k_out += 1;
                continue;
            }
            let hits = self.attempt(&mut w, t0, target)?;
            if hits == Some(true) && is_output {
                self.output(&mut out_t, &mut out_y, target, w.y);
                k_out += 1;
            }
        }

        let events = self.record.take();
        Ok((
            Solution {
                t: out_t,
                y: out_y,
                stats: self.stats,
            },
            events,
        ))
    }

    /// One attempted step from `w.t` toward `target`: `Some(hits)` if it was accepted (`hits`:
    /// it ended on `target`), `None` if it is to be redone (with `w.h` and the controller set for
    /// that), an error if the integration cannot go on.
    fn attempt(
        &mut self,
        w: &mut Walk<S::Scalar, N>,
        t0: f64,
        target: f64,
    ) -> Result<Option<bool>, IntegrationError> {
        let t = w.t;
        // Redone steps count: a kink that keeps bouncing between branches must end too.
        let attempts = self.stats.steps + self.stats.rejected_steps + self.stats.kink_restarts;
        if attempts >= self.budget {
            let kind = FailureKind::TooManySteps(self.opts.max_steps);
            return Err(self.fail(kind, t, w.h, &real_parts(&w.y)));
        }
        let (h_step, hits) = self.step_to(w.h, target - t, w.kinks.landing.is_none());
        let y_re = real_parts(&w.y);
        if h_step <= 10.0 * f64::EPSILON * t.abs().max(1e-3) {
            let kind = FailureKind::StepSizeUnderflow {
                reason: std::mem::replace(&mut w.last_failure, StepFailure::None),
            };
            return Err(self.fail(kind, t, h_step, &y_re));
        }
        let jac0 = self.step_jacobian(&mut w.jacobian, w.reuse_jacobian, (t0, t), h_step, &y_re)?;
        w.reuse_jacobian = false;

        let scal: [f64; N] = std::array::from_fn(|i| self.atol[i] + self.rtol * y_re[i].abs());
        let mut z = self.newton_start(w.cont.as_ref(), h_step);
        let outcome = self.newton(t, h_step, &y_re, &jac0, &scal, &mut z, &mut w.faccon);
        let Some(newt) = self.newton_outcome(w, outcome, t, h_step, &y_re)? else {
            return Ok(None);
        };
        let Some(landed) = self.kink_outcome(w, t, h_step, &y_re, &z) else {
            return Ok(None);
        };

        // Derivative parts of the stages: exact, from one linear solve.
        if let Err(reason) = self.stage_sensitivities(t, h_step, &w.y, &z, &mut w.zd) {
            self.stats.rejected_steps += 1;
            w.redo(h_step * 0.5, reason);
            return Ok(None);
        }

        let y_new: [S::Scalar; N] = std::array::from_fn(|i| w.y[i] + w.zd[2][i]);
        let refine = w.control.first || w.control.reject;
        let stages = Stages { z: &z, zd: &w.zd };
        let (f0_re, f0) = (&w.f0.0, &w.f0.1);
        let err = self.error_norm(t, h_step, (&w.y, &y_new), (f0_re, f0), stages, refine);
        let (quot, h_new) = w
            .control
            .proposal(err, newt, h_step, self.opts.newton_max_iter);
        if err >= 1.0 {
            self.stats.rejected_steps += 1;
            w.last_failure = StepFailure::ErrorTest(err);
            w.h = w.control.rejected(h_step, h_new);
            return Ok(None);
        }
        let t_new = if hits { target } else { t + h_step };
        let step = Trial {
            h_step,
            t_new,
            z,
            y_new,
            landed,
            jac0,
            err,
            quot,
            h_new,
        };
        Ok(self.accept(w, step).then_some(hits))
    }

    /// The Newton iterations of a converged stage solve; `None` if the step is to be redone
    /// (set up in `w`), an error if a fixed step failed.
    #[inline]
    fn newton_outcome(
        &mut self,
        w: &mut Walk<S::Scalar, N>,
        outcome: Newton,
        t: f64,
        h_step: f64,
        y_re: &[f64; N],
    ) -> Result<Option<usize>, IntegrationError> {
        match outcome {
            Newton::Converged { iterations, theta } => {
                // RADAU5: a Newton iteration that contracts this fast will converge as well
                // with this step's Jacobian on the next step.
                w.reuse_jacobian = theta <= THET;
                Ok(Some(iterations))
            }
            Newton::Failed { factor, reason } => {
                self.stats.rejected_steps += 1;
                self.stats.newton_failures += 1;
                if self.opts.fixed_step.is_some() {
                    let kind = FailureKind::FixedStepFailed { reason };
                    return Err(self.fail(kind, t, h_step, y_re));
                }
                w.redo(h_step * factor, reason);
                Ok(None)
            }
        }
    }

    /// Whether the step ends on a kink, or `None` if it is to be redone (to end on one, or on
    /// the other branch: set up in `w`).
    #[inline]
    fn kink_outcome(
        &mut self,
        w: &mut Walk<S::Scalar, N>,
        t: f64,
        h_step: f64,
        y_re: &[f64; N],
        z: &[[f64; N]; 3],
    ) -> Option<bool> {
        match self.track_kink(&mut w.kinks, t, h_step, y_re, z) {
            KinkStep::Redo(h_kink) => {
                w.h = h_kink;
                None
            }
            KinkStep::Flip => {
                // The state leaves to the other side at once: the step started on the
                // wrong branch (a touching crossing). Switch branch and redo it.
                self.side = self.side.flipped();
                let refreshed = self
                    .sys
                    .rhs_re(&self.sys.time_terms(t), y_re, self.side)
                    .and_then(|fr| Ok((fr, self.dual_rhs(t, &w.y, self.side)?)));
                if let Ok(f) = refreshed {
                    w.f0 = f;
                }
                None
            }
            KinkStep::Proceed { landed } => Some(landed),
        }
    }

    /// Takes the step `s`, which passed the error test, unless f at its end cannot be
    /// evaluated (then `false`, and it is to be redone at half the size).
    fn accept(&mut self, w: &mut Walk<S::Scalar, N>, s: Trial<S::Scalar, N>) -> bool {
        let (t, h_step, t_new, landed) = (w.t, s.h_step, s.t_new, s.landed);
        if let Some(r) = &mut self.record {
            r.push(Event::Step {
                t,
                h: h_step,
                z: s.z,
                side: self.side,
            });
        }
        // A step that ended on the kink hands over to the other branch.
        let next_side = if landed {
            self.side.flipped()
        } else {
            self.side
        };
        // The method is stiffly accurate: the last stage is the step's end, where the stage
        // solve's wide evaluation gave the exact Jacobian on this step's side of any kink
        // (used when the stage time is the end's to the bit; an output time may round).
        let at_end = t + self.tab.c[2] * h_step == t_new;
        let end_jacobian = match (landed, &self.last_stage_dual) {
            (false, Some((jac, _))) if at_end => Some(*jac),
            _ => None,
        };
        let ends = (&s.z, &w.zd[2]);
        let f_new = match self.end_derivatives(t_new, &s.y_new, landed, next_side, &s.jac0, ends) {
            Ok(f) => f,
            Err(e) => {
                // The stiffly accurate end point equals the last stage, which was
                // evaluated; this only happens if the dual evaluation disagrees.
                self.stats.rejected_steps += 1;
                w.redo(h_step * 0.5, StepFailure::Rhs(e));
                return false;
            }
        };
        self.stats.steps += 1;
        if landed {
            self.side = next_side;
            w.reuse_jacobian = false;
        }
        if let (false, Some(jac)) = (w.reuse_jacobian, end_jacobian) {
            // The fresh Jacobian the next step would evaluate at its start.
            w.jacobian = Some((t_new, self.side, jac));
        }
        let accepted = Accepted {
            err: s.err,
            h_step,
            quot: s.quot,
            h_new: s.h_new,
            landed,
            branch: branch_index(self.side),
            reuse_jacobian: w.reuse_jacobian,
            predictive: self.opts.fixed_step.is_none() && self.stats.steps > 1,
        };
        let h_next = w.control.accepted(accepted);
        w.cont = Some((h_step, divided_differences(&self.tab, &s.z)));
        w.t = t_new;
        w.y = s.y_new;
        w.f0 = f_new;
        w.h = match self.opts.fixed_step {
            Some(hf) => hf,
            None => h_next.min(self.opts.h_max),
        };
        true
    }

    /// Records the state `y` as the output at `target`.
    fn output(
        &mut self,
        out_t: &mut Vec<f64>,
        out_y: &mut Vec<[S::Scalar; N]>,
        target: f64,
        y: [S::Scalar; N],
    ) {
        out_t.push(target);
        out_y.push(y);
        if let Some(r) = &mut self.record {
            r.push(Event::Output(target));
        }
    }

    /// The step to take toward an output `remaining` away: to it if `h` reaches it (then
    /// `true`); a remainder slightly larger than h split into two equal steps rather than leave
    /// a sliver, unless the step is aimed at a kink (`free` false) or fixed.
    fn step_to(&self, h: f64, remaining: f64, free: bool) -> (f64, bool) {
        if h >= remaining * (1.0 - 1e-12) {
            (remaining, true)
        } else if h > 0.5 * remaining && self.opts.fixed_step.is_none() && free {
            (0.5 * remaining, false)
        } else {
            (h, false)
        }
    }

    /// The Jacobian at this very point (a retried step), or a recent one after a fast Newton
    /// contraction (RADAU5), on the same branch; else a fresh one, kept in `jacobian`.
    fn step_jacobian(
        &mut self,
        jacobian: &mut Option<(f64, Side, [[f64; N]; N])>,
        reuse: bool,
        (t0, t): (f64, f64),
        h_step: f64,
        y_re: &[f64; N],
    ) -> Result<[[f64; N]; N], IntegrationError> {
        let usable = jacobian.filter(|&(tj, side, _)| side == self.side && (tj == t || reuse));
        if let Some((_, _, j)) = usable {
            return Ok(j);
        }
        match self.sys.jacobian(t, y_re, self.side) {
            Ok(j) => {
                self.stats.jacobian_evals += 1;
                *jacobian = Some((t, self.side, j));
                Ok(j)
            }
            Err(e) => {
                let kind = if t == t0 {
                    FailureKind::InitialState(e)
                } else {
                    FailureKind::Jacobian(e)
                };
                Err(self.fail(kind, t, h_step, y_re))
            }
        }
    }

    /// Newton's starting stage increments: the last accepted step's collocation polynomial
    /// extrapolated over this step (zero at the start).
    fn newton_start(&self, cont: Option<&(f64, [[f64; N]; 3])>, h_step: f64) -> [[f64; N]; 3] {
        let mut z = [[0.0f64; N]; 3];
        if let Some((h_old, ak)) = cont {
            let c3q = h_step / h_old;
            let (c1m1, c2m1) = (self.tab.c[0] - 1.0, self.tab.c[1] - 1.0);
            for (s, zs) in z.iter_mut().enumerate() {
                let cq = self.tab.c[s] * c3q;
                for i in 0..N {
                    zs[i] = cq * (ak[0][i] + (cq - c2m1) * (ak[1][i] + (cq - c1m1) * ak[2][i]));
                }
            }
        }
        z
    }

    /// A kink of the right-hand side inside the step: redo the step so that it ends on it, and
    /// each step sees a smooth right-hand side.
    fn track_kink(
        &mut self,
        kinks: &mut Kinks,
        t: f64,
        h_step: f64,
        y_re: &[f64; N],
        z: &[[f64; N]; 3],
    ) -> KinkStep {
        let aiming = kinks
            .landing
            .is_some_and(|tk| (t + h_step - tk).abs() <= 1e-12 * tk.abs().max(1.0));
        // The kink time came from the collocation polynomial of a longer step, whose interior
        // is only O(h⁴) accurate; the end point of this step is accurate to the method's
        // order. Move the end onto the root of the switch there (Newton in the step's end
        // time): the sensitivity equations' Jacobian jumps at the kink, so a kink placed
        // δt off the solution's own root costs a relative sensitivity error ~ |ΔJ| δt.
        if aiming
            && kinks.refinements < MAX_LANDING_REFINEMENTS
            && let Some(ds) = self.landing_correction(t, h_step, y_re, z)
        {
            kinks.refinements += 1;
            self.stats.kink_restarts += 1;
            let h = h_step * (1.0 + ds);
            kinks.landing = Some(t + h);
            return KinkStep::Redo(h);
        }
        if !aiming
            && self.opts.fixed_step.is_none()
            && let Some(s) = self.kink_in_step(t, h_step, y_re, z)
        {
            self.stats.kink_restarts += 1;
            if s < 1e-6 {
                return KinkStep::Flip;
            }
            let h = s * h_step;
            kinks.landing = Some(t + h);
            kinks.refinements = 0;
            return KinkStep::Redo(h);
        }
        kinks.landing = None;
        KinkStep::Proceed { landed: aiming }
    }

    /// The scaled error of the step: the embedded estimate of the real parts and, with
    /// sensitivity error control, of the derivative parts (the larger).
    fn error_norm(
        &mut self,
        t: f64,
        h_step: f64,
        (y, y_new): (&[S::Scalar; N], &[S::Scalar; N]),
        (f0_re, f0): (&[f64; N], &Option<[S::Scalar; N]>),
        stages: Stages<'_, S::Scalar, N>,
        refine: bool,
    ) -> f64 {
        if self.opts.fixed_step.is_some() {
            return 0.0;
        }
        let (y_re, y_new_re) = (real_parts(y), real_parts(y_new));
        let sys = self.sys;
        let (rtol, atol) = (self.rtol, self.atol);
        let state_norm = |e: &[f64]| {
            let q = (0..N).map(|i| {
                let sc = atol[i] + rtol * y_re[i].abs().max(y_new_re[i].abs());
                (e[i] / sc).powi(2)
            });
            (q.sum::<f64>() / N as f64).sqrt()
        };
        let side = self.side;
        let rhs_re = |t: f64, y: &[f64; N]| sys.rhs_re(&sys.time_terms(t), y, side);
        let mut err = self.estimate(
            t,
            h_step,
            &y_re,
            f0_re,
            stages.z,
            refine,
            &rhs_re,
            &state_norm,
        );
        if let Some(f0d) = f0 {
            let zero = S::Scalar::zero_parts();
            let (y_p, y_new_p) = (parts_refs(y, &zero), parts_refs(y_new, &zero));
            let sens_norm = |e: &[S::Scalar]| {
                let e_p = parts_refs(e, &zero);
                let mut norm = 0.0f64;
                for k in 0..S::Scalar::N_DERIV {
                    let q = (0..N).map(|i| {
                        let sc = atol[i] + rtol * y_p(i)[k].abs().max(y_new_p(i)[k].abs());
                        (e_p(i)[k] / sc).powi(2)
                    });
                    let norm_k = (q.sum::<f64>() / N as f64).sqrt();
                    // NaN in any direction fails the test (`max` would drop it).
                    if norm_k.is_nan() {
                        return f64::NAN;
                    }
                    norm = norm.max(norm_k);
                }
                norm
            };
            let mut sens_err = match self.sens_estimate(h_step, f0d, stages.zd) {
                Some(e) => sens_norm(&e),
                None => f64::INFINITY,
            };
            if sens_err >= 1.0 && refine {
                // RADAU5's refinement evaluates f at y + e, so needs the full scalar (rare:
                // the first step and after a rejection).
                let rhs = |t: f64, y: &[S::Scalar; N]| sys.rhs(t, y, side);
                sens_err = self.estimate(t, h_step, y, f0d, stages.zd, refine, &rhs, &sens_norm);
            }
            // NaN fails the test as ∞ does (`max` would drop it).
            err = if sens_err.is_finite() {
                err.max(sens_err)
            } else {
                f64::INFINITY
            };
        }
        err
    }

    /// The derivative parts of RADAU5's embedded error estimate,
    /// `(γ0/h − J)⁻¹ [ḟ(y0) + Σ dd_s Ż_s / h]`, computed on the parts alone (the estimate is
    /// linear in them); the real parts of the result are zero.
    fn sens_estimate(
        &self,
        h: f64,
        f0: &[S::Scalar; N],
        zd: &[[S::Scalar; N]; 3],
    ) -> Option<[S::Scalar; N]> {
        let lu = self.real_lu.as_ref()?;
        let dd = self.tab.dd;
        let zero = S::Scalar::zero_parts();
        let (f, z) = (
            parts_refs(f0, &zero),
            zd.each_ref().map(|z| parts_refs(z, &zero)),
        );
        let mut e = [S::Scalar::from(0.0); N];
        for (i, ei) in e.iter_mut().enumerate() {
            let (fi, z0, z1, z2) = (f(i), z[0](i), z[1](i), z[2](i));
            for (k, x) in ei.parts_mut().as_mut().iter_mut().enumerate() {
                *x = fi[k] + (z0[k] * dd[0] + z1[k] * dd[1] + z2[k] * dd[2]) / h;
            }
        }
        lu.solve_parts(&mut e);
        Some(e)
    }

    /// f at the end point of an accepted step, for the next step's error estimate. The method
    /// is stiffly accurate: the end point is the last stage, where Newton's last iteration
    /// evaluated f before its final correction δ; f there plus J δ is f at the end up to
    /// (J − J(y_new)) δ + O(|δ|²), with |δ| under the Newton tolerance, far below what the
    /// estimate resolves (on stiff Van der Pol, ε = 1e-6, evaluating instead changed the step
    /// counts by under 1 % and not the errors). At a kink the branch changes: evaluate there
    /// (the end of the step is the last stage time, up to rounding on an output time).
    fn end_derivatives(
        &mut self,
        t_new: f64,
        y_new: &[S::Scalar; N],
        landed: bool,
        next_side: Side,
        jac0: &[[f64; N]; N],
        (z, dz): (&[[f64; N]; 3], &[S::Scalar; N]),
    ) -> Result<EndDerivatives<S, N>, RhsError> {
        let f_end_re = if landed {
            let terms = match self.stage_terms[2] {
                tt if tt.t() == t_new => tt,
                _ => self.sys.time_terms(t_new),
            };
            self.stats.rhs_evals += 1;
            self.sys.rhs_re(&terms, &real_parts(y_new), next_side)?
        } else {
            let (z_eval, f_eval) = self.last_stage;
            std::array::from_fn(|i| {
                let jd = (0..N).map(|j| jac0[i][j] * (z[2][j] - z_eval[j]));
                f_eval[i] + jd.sum::<f64>()
            })
        };
        let f_end = match (landed, self.last_stage_dual.take()) {
            (false, Some((jac, fs))) if self.opts.sens_error_control => {
                Some(self.end_from_last_stage(&f_end_re, &jac, &fs, dz))
            }
            _ => self.dual_rhs(t_new, y_new, next_side)?,
        };
        Ok((f_end_re, f_end))
    }

    /// f at the end of a step in the full scalar, without evaluating it: the method is stiffly
    /// accurate, so the end point is the last stage, where the stage solve evaluated f with the
    /// start's derivative parts. The derivative parts of f are linear in those of the state,
    /// J ẏ + ∂f/∂μ, so moving them to the end point's adds J (ẏ_end − ẏ_start), exactly.
    fn end_from_last_stage(
        &self,
        f_end_re: &[f64; N],
        jac: &[[f64; N]; N],
        fs: &[S::Scalar; N],
        dz: &[S::Scalar; N],
    ) -> [S::Scalar; N] {
        std::array::from_fn(|i| {
            let mut f = fs[i].with_re(f_end_re[i]);
            let parts = f.parts_mut().as_mut();
            // The last stage increment's derivative parts are ẏ_end − ẏ_start.
            for (&jij, dzj) in jac[i].iter().zip(dz) {
                if let Some(d) = dzj.parts_ref() {
                    for (x, &dk) in parts.iter_mut().zip(d.as_ref()) {
                        *x += dk * jij;
                    }
                }
            }
            f
        })
    }

    /// The derivative parts along recorded steps (see [`replay`]).
    fn replay(
        mut self,
        y0: [S::Scalar; N],
        trajectory: &Segment<'_, N>,
    ) -> Result<Replayed<S::Scalar, N>, IntegrationError> {
        let y0_re = real_parts(&y0);
        if y0_re != trajectory.y0 {
            return Err(self.fail(
                FailureKind::Replay(ReplayFailure::StartsElsewhere {
                    given: y0_re.to_vec(),
                    recorded: trajectory.y0.to_vec(),
                }),
                trajectory.t0,
                0.0,
                &y0_re,
            ));
        }
        let mut y = y0;
        let mut out_t = Vec::new();
        let mut out_y = Vec::new();
        let mut zd = [[S::Scalar::from(0.0); N]; 3];
        for event in trajectory.events {
            match *event {
                Event::Output(t) => {
                    out_t.push(t);
                    out_y.push(y);
                }
                Event::Step { t, h, z, side } => {
                    self.side = side;
                    let y_re = real_parts(&y);
                    if let Err(reason) = self.stage_sensitivities(t, h, &y, &z, &mut zd) {
                        let kind = FailureKind::Replay(ReplayFailure::Step(reason));
                        return Err(self.fail(kind, t, h, &y_re));
                    }
                    y = std::array::from_fn(|i| y[i] + zd[2][i]);
                    self.stats.steps += 1;
                }
            }
        }
        Ok((
            Solution {
                t: out_t,
                y: out_y,
                stats: self.stats,
            },
            y,
        ))
    }

    /// Simplified Newton iteration on the real stage increments `z`, in the variables
    /// `W = (T⁻¹⊗I) Z` that decouple it into a real N × N and a 2N × 2N system (RADAU5's
    /// convergence monitor: contraction rate θ, predicted final error, early abandonment).
    #[allow(clippy::too_many_arguments)]
    fn newton(
        &mut self,
        t: f64,
        h: f64,
        y: &[f64; N],
        jac: &[[f64; N]; N],
        scal: &[f64; N],
        z: &mut [[f64; N]; 3],
        faccon: &mut f64,
    ) -> Newton {
        let shifts = (self.tab.gamma0 / h, self.tab.alpha / h, self.tab.beta / h);
        if !self.factor_newton_matrices(h, jac, shifts) {
            return Newton::halved(StepFailure::SingularNewtonMatrix);
        }
        // Borrowed, not copied (a few hundred bytes per step): the iteration below touches
        // other fields only.
        let (Some(real_lu), Some(pair_lu)) = (&self.real_lu, &self.pair_lu) else {
            return Newton::halved(StepFailure::SingularNewtonMatrix);
        };

        let (tm, ti) = (self.tab.t, self.tab.ti);
        let mut w = times_stages(&ti, z);

        let c = self.tab.c;
        let terms: [TimeTerms; 3] = std::array::from_fn(|s| self.sys.time_terms(t + c[s] * h));
        self.stage_terms = terms;

        let nit = self.opts.newton_max_iter;
        // RADAU5 starts from faccon^0.8; the first iteration only compares against it, which
        // `faccon^4 · dyno^5 ≤ fnewt^5` does without the (slow) power, taken only if needed.
        let faccon_prev = faccon.max(f64::EPSILON);
        let mut rate = Contraction::new();
        let mut newt = 0usize;
        let outcome = 'newton: loop {
            if newt >= nit {
                break 'newton Newton::halved(StepFailure::NewtonNotConverged(nit));
            }
            let f = match stage_rhs(self.sys, &terms, y, z, self.side, &mut self.stats) {
                Ok(f) => f,
                Err(e) => break 'newton Newton::halved(StepFailure::Rhs(e)),
            };
            let (d1, d23) = newton_direction(real_lu, pair_lu, &ti, &f, &w, shifts);
            self.stats.newton_iterations += 1;
            let dyno = scaled_rms(&d1, &d23, scal);
            if !dyno.is_finite() {
                break 'newton Newton::halved(StepFailure::NonFiniteIncrement);
            }
            if let Some(failed) = rate.observe(newt, dyno, faccon, nit, self.fnewt) {
                break 'newton failed;
            }
            self.last_stage = (z[2], f[2]);
            for i in 0..N {
                w[0][i] += d1[i];
                w[1][i] += d23[0][i];
                w[2][i] += d23[1][i];
            }
            *z = times_stages(&tm, &w);
            newt += 1;
            if converged(newt, faccon_prev, *faccon, dyno, self.fnewt) {
                break 'newton Newton::Converged {
                    iterations: newt,
                    theta: rate.theta,
                };
            }
        };
        if !rate.known {
            *faccon = (0.8 * faccon_prev.ln()).exp();
        }
        outcome
    }

    /// Factors γ/h I − J and (α − iβ)/h I − J, unless the last factorization had the same h
    /// and Jacobian (RADAU5 keeps h fixed for small changes to get here); `false` if singular.
    fn factor_newton_matrices(
        &mut self,
        h: f64,
        jac: &[[f64; N]; N],
        (g, al, be): (f64, f64, f64),
    ) -> bool {
        let cached = matches!(
            (&self.real_lu, &self.pair_lu, &self.lu_key),
            (Some(_), Some(_), Some((hk, jk))) if *hk == h && jk == jac
        );
        if cached {
            return true;
        }
        let real: [[f64; N]; N] = std::array::from_fn(|i| {
            std::array::from_fn(|j| if i == j { g } else { 0.0 } - jac[i][j])
        });
        let shift = Complex::new(al, -be);
        let pair: [[Complex<f64>; N]; N] = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let d = if i == j {
                    shift
                } else {
                    Complex::new(0.0, 0.0)
                };
                d - Complex::new(jac[i][j], 0.0)
            })
        });
        self.stats.factorizations += 2;
        let (Ok(real_lu), Ok(pair_lu)) = (SmallLu::factor(real), SmallLu::factor(pair)) else {
            self.real_lu = None;
            self.lu_key = None;
            return false;
        };
        self.real_lu = Some(real_lu);
        self.pair_lu = Some(pair_lu);
        self.lu_key = Some((h, *jac));
        true
    }

    /// The side of the switch at the start: the sign of the switch function, or where it is
    /// zero, the sign it takes just after (a short explicit probe along f).
    fn initial_side(&mut self, t: f64, y: &[f64; N]) -> Side {
        let Some(g) = self.switch(t, y) else {
            return Side::Auto;
        };
        if g != 0.0 {
            return Side::of(g);
        }
        let Ok(f) = self.sys.rhs_re(&self.sys.time_terms(t), y, Side::Auto) else {
            return Side::Auto;
        };
        self.stats.rhs_evals += 1;
        let dt = 1e-9;
        let probe: [f64; N] = std::array::from_fn(|i| y[i] + dt * f[i]);
        match self.switch(t + dt, &probe).map(Side::of) {
            Some(Side::Auto) | None => Side::Positive,
            Some(side) => side,
        }
    }

    /// Where in the step (fraction s of h) the switch function leaves the step's side, if it
    /// does, located by bisection on the collocation polynomial through the converged stages.
    fn kink_in_step(&self, t: f64, h: f64, y: &[f64; N], z: &[[f64; N]; 3]) -> Option<f64> {
        let expected = match self.side {
            Side::Positive => 1.0,
            Side::Negative => -1.0,
            Side::Auto => return None,
        };
        let y1: [f64; N] = std::array::from_fn(|i| y[i] + z[2][i]);
        let g1 = self.switch(t + h, &y1)?;
        if g1 == 0.0 || g1.signum() == expected {
            return None;
        }
        let g0 = self.switch(t, y)?;
        // Within the absolute tolerance a sign change is roundoff at a rest point (the flow in
        // a long pause), not a crossing: flipping branches there would never end.
        let band = self.opts.atol;
        if g0.abs() <= band && g1.abs() <= band {
            return None;
        }
        let at = |s: f64| self.switch(t + s * h, &self.collocation_point(s, y, z));
        // Illinois (regula falsi that halves a stale end's value) on the bracket [0, 1]: the
        // polynomial is a cubic, so this converges in a few evaluations where bisection needs
        // fifty. `hi` stays on the far side, so the step shortened to it ends past the root.
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        let (mut g_lo, mut g_hi) = (g0, g1);
        if g_lo.abs() > band && g_lo.signum() != expected {
            return Some(0.0); // already on the other side: the step started on the wrong branch
        }
        let mut replaced = 0i8; // the end replaced last: −1 lo, +1 hi
        for iteration in 0..160 {
            if hi - lo <= 1e-14 {
                break;
            }
            // Every third step bisects, so the bracket shrinks whatever the function's shape.
            let mut mid = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
            if iteration % 3 == 2 || !(mid > lo && mid < hi) {
                mid = 0.5 * (lo + hi);
            }
            let g = at(mid)?;
            if g == 0.0 || g.signum() != expected {
                (hi, g_hi) = (mid, g);
                if replaced == 1 {
                    g_lo *= 0.5;
                }
                replaced = 1;
            } else {
                (lo, g_lo) = (mid, g);
                if replaced == -1 {
                    g_hi *= 0.5;
                }
                replaced = -1;
            }
        }
        (hi < 1.0 - 1e-9).then_some(hi)
    }

    /// The collocation polynomial at fraction `s` of the step: y + Z(s), Z in Lagrange form
    /// through Z(0) = 0 and Z(c_k) = z_k.
    fn collocation_point(&self, s: f64, y: &[f64; N], z: &[[f64; N]; 3]) -> [f64; N] {
        let nodes = [0.0, self.tab.c[0], self.tab.c[1], 1.0];
        let w: [f64; 3] = std::array::from_fn(|k| {
            let xk = nodes[k + 1];
            nodes
                .iter()
                .filter(|&&xm| xm != xk)
                .map(|&xm| (s - xm) / (xk - xm))
                .product()
        });
        std::array::from_fn(|i| y[i] + w[0] * z[0][i] + w[1] * z[1][i] + w[2] * z[2][i])
    }

    /// For a step aimed at a kink: the relative change `ds` of its size that puts its end on
    /// the root of the switch function (one Newton step on the end time, the slope from the
    /// collocation polynomial next to the end), or `None` when the end is on the root to
    /// 1e-12 of the step (or the correction is not to be trusted).
    fn landing_correction(&self, t: f64, h: f64, y: &[f64; N], z: &[[f64; N]; 3]) -> Option<f64> {
        let y1: [f64; N] = std::array::from_fn(|i| y[i] + z[2][i]);
        let g1 = self.switch(t + h, &y1)?;
        if g1 == 0.0 {
            return None;
        }
        // The slope from a point of the collocation polynomial just before the end.
        let eta = 1e-3;
        let s = 1.0 - eta;
        let g0 = self
            .sys
            .switch(t + s * h, &self.collocation_point(s, y, z))?;
        let ds = -g1 * eta / (g1 - g0);
        (ds.is_finite() && ds.abs() > 1e-12 && ds.abs() < 0.5).then_some(ds)
    }

    /// The stage increments in the full scalar, written to `zd`: real parts from Newton,
    /// derivative parts from the exact linear stage-sensitivity equations
    /// `Ż = h (A⊗I) [J_s (ẏ + Ż_s) + ∂f/∂μ]` at the converged stages.
    fn stage_sensitivities(
        &mut self,
        t: f64,
        h: f64,
        y: &[S::Scalar; N],
        z: &[[f64; N]; 3],
        zd: &mut [[S::Scalar; N]; 3],
    ) -> Result<(), StepFailure> {
        for (zd_s, z_s) in zd.iter_mut().zip(z) {
            for (x, &re) in zd_s.iter_mut().zip(z_s) {
                *x = x.with_re(re);
            }
        }
        if S::Scalar::N_DERIV == 0 {
            return Ok(());
        }
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::wide_vectors() {
            // SAFETY: the processor has AVX2 and FMA, detected at run time.
            return unsafe { self.stage_sensitivities_avx2(t, h, y, z, zd) };
        }
        self.stage_sensitivities_portable(t, h, y, z, zd)
    }

    /// [`stage_sensitivities`](Self::stage_sensitivities) compiled for AVX2 and FMA: the same
    /// numbers, with twice the vector width on the directions (see `crate::cpu`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn stage_sensitivities_avx2(
        &mut self,
        t: f64,
        h: f64,
        y: &[S::Scalar; N],
        z: &[[f64; N]; 3],
        zd: &mut [[S::Scalar; N]; 3],
    ) -> Result<(), StepFailure> {
        self.stage_sensitivities_portable(t, h, y, z, zd)
    }

    /// The derivative parts of `zd` (its real parts already set).
    #[inline(always)]
    fn stage_sensitivities_portable(
        &mut self,
        t: f64,
        h: f64,
        y: &[S::Scalar; N],
        z: &[[f64; N]; 3],
        zd: &mut [[S::Scalar; N]; 3],
    ) -> Result<(), StepFailure> {
        let a = self.tab.a;
        for (sj, (z_s, c_s)) in z.iter().zip(self.tab.c).enumerate() {
            let ts = t + c_s * h;
            // Stage value with the derivative parts of y and the real increment: its
            // derivative part is J_s ẏ + ∂f/∂μ.
            let ys: [S::Scalar; N] = std::array::from_fn(|i| y[i] + z_s[i]);
            // Borrowed where they are returned: 24-direction results are not copied.
            let derivatives = self.sys.stage_derivatives(ts, &ys, self.side);
            let (jac, fs) = derivatives
                .as_ref()
                .map_err(|e| StepFailure::Rhs(e.clone()))?;
            self.stats.jacobian_evals += 1;
            self.stats.rhs_evals_dual += 1;
            self.sens_lu.set_stage_column(sj, h, &a, jac);
            add_stage_rhs(zd, sj, &a, h, fs);
            if sj == 2 {
                self.last_stage_dual = derivatives.ok();
            }
        }
        self.stats.factorizations += 1;
        self.sens_lu
            .factor()
            .map_err(|_| StepFailure::SingularSensitivityMatrix)?;
        // Solved in place for all directions at once.
        self.sens_lu.solve_parts(zd);
        Ok(())
    }

    /// f(t, y) in the full scalar when its derivative parts enter the error norm, else `None`.
    fn dual_rhs(
        &mut self,
        t: f64,
        y: &[S::Scalar; N],
        side: Side,
    ) -> Result<Option<[S::Scalar; N]>, RhsError> {
        if S::Scalar::N_DERIV == 0 || !self.opts.sens_error_control {
            return Ok(None);
        }
        self.stats.rhs_evals_dual += 1;
        self.sys.rhs(t, y, side).map(Some)
    }

    /// RADAU5's embedded error estimate `(γ0/h − J)⁻¹ [f(y0) + Σ dd_s Z_s / h]` in scalar `E`,
    /// with the refinement after a rejected or first step; returns `norm` of it. Called on the
    /// real parts, and on the full scalar for the derivative parts.
    #[allow(clippy::too_many_arguments)]
    fn estimate<E: Scalar>(
        &mut self,
        t: f64,
        h: f64,
        y: &[E; N],
        f0: &[E; N],
        z: &[[E; N]; 3],
        refine: bool,
        rhs: &RhsFn<'_, E, N>,
        norm: &dyn Fn(&[E]) -> f64,
    ) -> f64 {
        // γ/h − J is already factored by the Newton iteration of this step.
        let dd = self.tab.dd;
        let f2: [E; N] =
            std::array::from_fn(|i| (z[0][i] * dd[0] + z[1][i] * dd[1] + z[2][i] * dd[2]) / h);
        let Some(lu) = &self.real_lu else {
            return f64::INFINITY;
        };
        let mut e: [E; N] = std::array::from_fn(|i| f0[i] + f2[i]);
        lu.solve_scalar(&mut e);
        let mut err = norm(&e);
        if err >= 1.0 && refine {
            let yt: [E; N] = std::array::from_fn(|i| y[i] + e[i]);
            if E::N_DERIV == 0 {
                self.stats.rhs_evals += 1;
            } else {
                self.stats.rhs_evals_dual += 1;
            }
            match rhs(t, &yt) {
                Ok(f1) => {
                    let mut e2: [E; N] = std::array::from_fn(|i| f1[i] + f2[i]);
                    lu.solve_scalar(&mut e2);
                    err = norm(&e2);
                }
                Err(_) => return err.max(1.0),
            }
        }
        if err.is_finite() {
            err.max(1e-10)
        } else {
            f64::INFINITY
        }
    }
}

/// Adds stage `sj`'s term of the stage-sensitivity right-hand sides h (A⊗I) ∂f to the derivative
/// parts of `zd`, in the order (∂f_1 a_s1 + ∂f_2 a_s2 + ∂f_3 a_s3) h (the first stage sets them,
/// the last multiplies by h): stages are summed as they are evaluated, with the rounding of the
/// sum of all three at once.
#[inline(always)]
/// f at the three stages y + z_s, real parts (each evaluation counted).
fn stage_rhs<S: OdeSystem<N>, const N: usize>(
    sys: &S,
    terms: &[TimeTerms; 3],
    y: &[f64; N],
    z: &[[f64; N]; 3],
    side: Side,
    stats: &mut Stats,
) -> Result<[[f64; N]; 3], RhsError> {
    let mut f = [[0.0f64; N]; 3];
    for s in 0..3 {
        let ys: [f64; N] = std::array::from_fn(|i| y[i] + z[s][i]);
        stats.rhs_evals += 1;
        f[s] = sys.rhs_re(&terms[s], &ys, side)?;
    }
    Ok(f)
}

/// `m ⊗ I` applied to three stage vectors: `out[r] = Σ_s m[r][s] · v[s]` (the change of
/// variables between the stage increments Z and RADAU5's W).
#[inline(always)]
fn times_stages<const N: usize>(m: &[[f64; 3]; 3], v: &[[f64; N]; 3]) -> [[f64; N]; 3] {
    let mut out = [[0.0f64; N]; 3];
    for (r, o) in out.iter_mut().enumerate() {
        for i in 0..N {
            o[i] = m[r][0] * v[0][i] + m[r][1] * v[1][i] + m[r][2] * v[2][i];
        }
    }
    out
}

/// One simplified-Newton increment of W: the real block's ΔW₁ and the pair's ΔW₂, ΔW₃
/// ((α − iβ)/h − J acting on ΔW₂ + iΔW₃ is the 2 × 2 block system of the pair).
fn newton_direction<const N: usize>(
    real_lu: &SmallLu<f64, N>,
    pair_lu: &SmallLu<Complex<f64>, N>,
    ti: &[[f64; 3]; 3],
    f: &[[f64; N]; 3],
    w: &[[f64; N]; 3],
    (g, al, be): (f64, f64, f64),
) -> ([f64; N], [[f64; N]; 2]) {
    let mut d1 = [0.0f64; N];
    let mut d23 = [[0.0f64; N]; 2];
    for i in 0..N {
        let tf = |r: usize| ti[r][0] * f[0][i] + ti[r][1] * f[1][i] + ti[r][2] * f[2][i];
        d1[i] = tf(0) - g * w[0][i];
        d23[0][i] = tf(1) - (al * w[1][i] + be * w[2][i]);
        d23[1][i] = tf(2) - (-be * w[1][i] + al * w[2][i]);
    }
    real_lu.solve(&mut d1);
    let mut x: [Complex<f64>; N] = std::array::from_fn(|i| Complex::new(d23[0][i], d23[1][i]));
    pair_lu.solve(&mut x);
    for i in 0..N {
        d23[0][i] = x[i].re;
        d23[1][i] = x[i].im;
    }
    (d1, d23)
}

/// The increment's RMS norm, scaled by the tolerances.
fn scaled_rms<const N: usize>(d1: &[f64; N], d23: &[[f64; N]; 2], scal: &[f64; N]) -> f64 {
    let mut sum = 0.0;
    for i in 0..N {
        let q = [d1[i], d23[0][i], d23[1][i]];
        sum += (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]) / (scal[i] * scal[i]);
    }
    (sum / (3 * N) as f64).sqrt()
}

/// RADAU5's convergence test after iteration `newt`: the first compares against the last
/// step's rate (faccon^0.8, without the power), the others against this step's.
#[inline]
fn converged(newt: usize, faccon_prev: f64, faccon: f64, dyno: f64, fnewt: f64) -> bool {
    if newt == 1 {
        let (f2, d2) = (faccon_prev * faccon_prev, dyno * dyno);
        let fnewt2 = fnewt * fnewt;
        f2 * f2 * d2 * d2 * dyno <= fnewt2 * fnewt2 * fnewt
    } else {
        faccon * dyno <= fnewt
    }
}

/// The Newton iteration's contraction monitor (RADAU5's θ and its early abandonment).
struct Contraction {
    theta: f64,
    dyn_old: f64,
    thq_old: f64,
    /// Whether `faccon` holds this step's contraction rate yet (else it gets faccon^0.8).
    known: bool,
}

impl Contraction {
    #[inline]
    fn new() -> Self {
        Contraction {
            theta: THET,
            dyn_old: 0.0,
            thq_old: 0.0,
            known: false,
        }
    }

    /// Takes the norm `dyno` of iteration `newt`'s increment: the failure if the iteration
    /// diverges or will not converge within `nit` iterations; `faccon` updated.
    #[inline]
    fn observe(
        &mut self,
        newt: usize,
        dyno: f64,
        faccon: &mut f64,
        nit: usize,
        fnewt: f64,
    ) -> Option<Newton> {
        if newt >= 1 {
            let thq = dyno / self.dyn_old;
            self.theta = if newt == 1 {
                thq
            } else {
                (thq * self.thq_old).sqrt()
            };
            self.thq_old = thq;
            let theta = self.theta;
            if theta < 0.99 {
                *faccon = theta / (1.0 - theta);
                self.known = true;
                let remaining = (nit - 1 - newt) as i32;
                let dyth = *faccon * dyno * theta.powi(remaining) / fnewt;
                if dyth >= 1.0 {
                    let qnewt = dyth.clamp(1e-4, 20.0);
                    return Some(Newton::Failed {
                        factor: 0.8 * qnewt.powf(-1.0 / (4.0 + remaining as f64)),
                        reason: StepFailure::NewtonTooSlow,
                    });
                }
            } else {
                return Some(Newton::Failed {
                    factor: 0.5,
                    reason: StepFailure::NewtonDiverging(theta),
                });
            }
        }
        self.dyn_old = dyno.max(f64::EPSILON);
        None
    }
}

fn add_stage_rhs<D: Scalar, const N: usize>(
    zd: &mut [[D; N]; 3],
    sj: usize,
    a: &[[f64; 3]; 3],
    h: f64,
    fs: &[D; N],
) {
    let zero = D::zero_parts();
    let d = parts_refs(fs, &zero);
    for (zd_s, a_s) in zd.iter_mut().zip(a) {
        let c = a_s[sj];
        for (i, x) in zd_s.iter_mut().enumerate() {
            let xk = x.parts_mut().as_mut().iter_mut().zip(d(i));
            match sj {
                0 => xk.for_each(|(x, &dk)| *x = dk * c),
                1 => xk.for_each(|(x, &dk)| *x += dk * c),
                _ => xk.for_each(|(x, &dk)| *x = (*x + dk * c) * h),
            }
        }
    }
}

/// Index of a branch of a switched right-hand side, for per-branch memory.
fn branch_index(side: Side) -> usize {
    usize::from(side == Side::Negative)
}

/// Divided differences of the collocation polynomial through the stages (RADAU5's CONT).
fn divided_differences<const N: usize>(tab: &Tableau, z: &[[f64; N]; 3]) -> [[f64; N]; 3] {
    let (c1, c2) = (tab.c[0], tab.c[1]);
    let (c1m1, c2m1, c1mc2) = (c1 - 1.0, c2 - 1.0, c1 - c2);
    let mut ak = [[0.0; N]; 3];
    for i in 0..N {
        ak[0][i] = (z[1][i] - z[2][i]) / c2m1;
        let d = (z[0][i] - z[1][i]) / c1mc2;
        let acont3 = (d - z[0][i] / c1) / c2;
        ak[1][i] = (d - ak[0][i]) / c1m1;
        ak[2][i] = ak[1][i] - acont3;
    }
    ak
}
