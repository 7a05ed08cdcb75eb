//! The compile-time derivative sizes, written once: a run-time number of parameter directions
//! is mapped to a compiled `DenseDual<M>` (padded with zero directions up to the next size) and
//! to the wide `DenseDual<K>`, `K = N + M`, in which one evaluation of the right-hand side gives
//! the stage Jacobian and ∂f/∂μ together.

/// Most parameter directions in one dual solve.
pub const MAX_DIRECTIONS: usize = 21;

/// Something to run with `M` parameter directions and wide size `K = N + M`.
///
/// ```
/// use neolung::model::{DirectionVisitor, Dispatch, StateCount};
/// struct Sizes;
/// impl DirectionVisitor for Sizes {
///     type Output = (usize, usize);
///     fn visit<const M: usize, const K: usize>(self) -> (usize, usize) { (M, K) }
/// }
/// assert_eq!(StateCount::<4>::dispatch(5, Sizes), Some((6, 10))); // 5 padded to 6
/// assert_eq!(StateCount::<3>::dispatch(20, Sizes), Some((20, 23)));
/// assert_eq!(StateCount::<3>::dispatch(99, Sizes), None);
/// ```
pub trait DirectionVisitor {
    /// What the visit gives.
    type Output;
    /// Runs with `M ≥` the requested directions and `K = N + M`.
    ///
    /// ```
    /// use neolung::model::{DirectionVisitor, Dispatch, StateCount};
    /// struct Directions;
    /// impl DirectionVisitor for Directions {
    ///     type Output = usize;
    ///     fn visit<const M: usize, const K: usize>(self) -> usize { M }
    /// }
    /// assert_eq!(StateCount::<1>::dispatch(3, Directions), Some(4));
    /// ```
    fn visit<const M: usize, const K: usize>(self) -> Self::Output;
}

/// The number of states `N` as a type, for [`Dispatch`].
///
/// ```
/// use neolung::model::StateCount;
/// let _four = StateCount::<4>;
/// ```
pub struct StateCount<const N: usize>;

/// The size dispatch of a state count (implemented for 1 to 16 states).
///
/// ```
/// use neolung::model::{DirectionVisitor, Dispatch, StateCount};
/// struct Wide;
/// impl DirectionVisitor for Wide {
///     type Output = usize;
///     fn visit<const M: usize, const K: usize>(self) -> usize { K }
/// }
/// assert_eq!(StateCount::<2>::dispatch(1, Wide), Some(3));
/// ```
pub trait Dispatch {
    /// Calls `v.visit::<M, K>()` with the smallest compiled `M ≥ n`; `None` for `n = 0` or
    /// `n >` [`MAX_DIRECTIONS`].
    ///
    /// ```
    /// use neolung::model::{DirectionVisitor, Dispatch, StateCount};
    /// struct Unit;
    /// impl DirectionVisitor for Unit {
    ///     type Output = ();
    ///     fn visit<const M: usize, const K: usize>(self) {}
    /// }
    /// assert!(StateCount::<4>::dispatch(0, Unit).is_none());
    /// ```
    fn dispatch<V: DirectionVisitor>(n: usize, v: V) -> Option<V::Output>;
}

macro_rules! state_counts {
    ($($n:literal)*) => {$(
        impl Dispatch for StateCount<$n> {
            fn dispatch<V: DirectionVisitor>(n: usize, v: V) -> Option<V::Output> {
                Some(match n {
                    1 => v.visit::<1, { $n + 1 }>(),
                    2 => v.visit::<2, { $n + 2 }>(),
                    3..=4 => v.visit::<4, { $n + 4 }>(),
                    5..=6 => v.visit::<6, { $n + 6 }>(),
                    7 => v.visit::<7, { $n + 7 }>(),
                    8 => v.visit::<8, { $n + 8 }>(),
                    9..=12 => v.visit::<12, { $n + 12 }>(),
                    13..=16 => v.visit::<16, { $n + 16 }>(),
                    17..=20 => v.visit::<20, { $n + 20 }>(),
                    21 => v.visit::<21, { $n + 21 }>(),
                    _ => return None,
                })
            }
        }
    )*};
}

state_counts!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);

/// The size dispatch of a model of `N` states: every [`ParametricModel`](super::ParametricModel)
/// has it (blanket-implemented for the supported state counts), so generic code reaches
/// [`Dispatch`] through `<M as Widths<N>>::Count` without further bounds.
///
/// ```
/// use neolung::model::{Dispatch, DirectionVisitor, Widths};
/// struct AnyModel;
/// struct K;
/// impl DirectionVisitor for K {
///     type Output = usize;
///     fn visit<const M: usize, const K: usize>(self) -> usize { K }
/// }
/// assert_eq!(<<AnyModel as Widths<3>>::Count as Dispatch>::dispatch(2, K), Some(5));
/// ```
pub trait Widths<const N: usize> {
    /// [`StateCount<N>`].
    type Count: Dispatch;
}

impl<T: ?Sized, const N: usize> Widths<N> for T
where
    StateCount<N>: Dispatch,
{
    type Count = StateCount<N>;
}
