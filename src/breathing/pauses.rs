//! Pauses in breathing as the clinic counts them: apneas (pauses of at least a given length,
//! 3 s by default, as apnea monitors count respiratory pauses) and periodic breathing (at
//! least three pauses of ≥ 3 s separated by at most 20 s of breathing).
//!
//! ```
//! use neolung::breathing::pauses::{apneas, periodic_breathing};
//! let pauses = [(10.0, 14.0), (20.0, 25.0), (33.0, 37.5), (80.0, 81.0)];
//! assert_eq!(apneas(&pauses, 3.0).len(), 3);
//! let pb = periodic_breathing(&pauses, (0.0, 100.0));
//! assert_eq!((pb.episodes.len(), pb.episodes[0].pauses), (1, 3));
//! assert!((pb.share - 0.275).abs() < 1e-12); // 10 … 37.5 s of 100 s
//! ```

use serde::Serialize;

/// The shortest pause (s) in periodic breathing's definition.
///
/// ```
/// assert_eq!(neolung::breathing::pauses::PERIODIC_PAUSE, 3.0);
/// ```
pub const PERIODIC_PAUSE: f64 = 3.0;

/// The most breathing (s) between two pauses of one periodic-breathing episode.
///
/// ```
/// assert_eq!(neolung::breathing::pauses::PERIODIC_GAP, 20.0);
/// ```
pub const PERIODIC_GAP: f64 = 20.0;

/// The fewest pauses of an episode of periodic breathing.
///
/// ```
/// assert_eq!(neolung::breathing::pauses::PERIODIC_COUNT, 3);
/// ```
pub const PERIODIC_COUNT: usize = 3;

/// One apnea: a pause at least the asked length.
///
/// ```
/// use neolung::breathing::pauses::Apnea;
/// let a = Apnea { start: 1.0, end: 4.5, duration: 3.5 };
/// assert_eq!(serde_json::to_value(a).unwrap()["duration"], 3.5);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Apnea {
    /// Its start (s): the end of the breath before it.
    pub start: f64,
    /// Its end (s): the next breath's onset.
    pub end: f64,
    /// `end − start` (s).
    pub duration: f64,
}

/// The pauses `(start, end)` (s, in time order) of at least `min` s.
///
/// ```
/// use neolung::breathing::pauses::apneas;
/// let a = apneas(&[(1.0, 2.0), (5.0, 25.0)], 3.0);
/// assert_eq!((a.len(), a[0].duration), (1, 20.0));
/// ```
pub fn apneas(pauses: &[(f64, f64)], min: f64) -> Vec<Apnea> {
    (pauses.iter())
        .filter(|(a, b)| b - a >= min)
        .map(|&(start, end)| Apnea {
            start,
            end,
            duration: end - start,
        })
        .collect()
}

/// One episode of periodic breathing: from the start of its first pause to the end of its last.
///
/// ```
/// use neolung::breathing::pauses::Episode;
/// let e = Episode { start: 3.0, end: 40.0, pauses: 4 };
/// assert_eq!(serde_json::to_value(e).unwrap()["pauses"], 4);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Episode {
    /// The start of its first pause (s).
    pub start: f64,
    /// The end of its last pause (s).
    pub end: f64,
    /// How many pauses of ≥ [`PERIODIC_PAUSE`] s it holds.
    pub pauses: usize,
}

/// Periodic breathing in a recording: its episodes and the share of the recording in them.
///
/// ```
/// use neolung::breathing::pauses::periodic_breathing;
/// let none = periodic_breathing(&[(1.0, 5.0), (10.0, 14.0)], (0.0, 30.0));
/// assert!(none.episodes.is_empty() && none.share == 0.0 && none.share.is_sign_positive());
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeriodicBreathing {
    /// The episodes, in time order.
    pub episodes: Vec<Episode>,
    /// The share of the recording's `window` spent in them (0 … 1).
    pub share: f64,
}

/// The episodes of periodic breathing among `pauses` (`(start, end)` in time order) over the
/// recording's `window` (s): runs of at least [`PERIODIC_COUNT`] pauses of ≥
/// [`PERIODIC_PAUSE`] s, each separated from the next by at most [`PERIODIC_GAP`] s of breathing.
///
/// ```
/// use neolung::breathing::pauses::periodic_breathing;
/// // A 25-s stretch of breathing splits two runs of three pauses.
/// let p = [(0.0, 4.0), (10.0, 14.0), (20.0, 24.0), (49.0, 53.0), (60.0, 64.0), (70.0, 74.0)];
/// let pb = periodic_breathing(&p, (0.0, 80.0));
/// assert_eq!(pb.episodes.len(), 2);
/// assert_eq!((pb.episodes[1].start, pb.episodes[1].end), (49.0, 74.0));
/// ```
pub fn periodic_breathing(pauses: &[(f64, f64)], (from, to): (f64, f64)) -> PeriodicBreathing {
    let long: Vec<(f64, f64)> = (pauses.iter())
        .copied()
        .filter(|(a, b)| b - a >= PERIODIC_PAUSE)
        .collect();
    let mut episodes = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    let mut close = |run: &mut Vec<(f64, f64)>| {
        if let (true, Some(first), Some(last)) =
            (run.len() >= PERIODIC_COUNT, run.first(), run.last())
        {
            episodes.push(Episode {
                start: first.0,
                end: last.1,
                pauses: run.len(),
            });
        }
        run.clear();
    };
    for pause in long {
        if run
            .last()
            .is_some_and(|last| pause.0 - last.1 > PERIODIC_GAP)
        {
            close(&mut run);
        }
        run.push(pause);
    }
    close(&mut run);
    let span = to - from;
    // Folded from +0 (an empty f64 sum is −0, which prints as "-0.0 %").
    let inside = (episodes.iter())
        .map(|e| (e.end.min(to) - e.start.max(from)).max(0.0))
        .fold(0.0, |a, d| a + d);
    let share = if span > 0.0 { inside / span } else { 0.0 };
    PeriodicBreathing { episodes, share }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definition's edges: a pause just under 3 s does not count, a gap of exactly 20 s
    /// joins, two long pauses are not an episode.
    #[test]
    fn the_definitions_edges() {
        let p = [(0.0, 3.0), (23.0, 26.0), (30.0, 32.99), (46.0, 49.0)];
        let pb = periodic_breathing(&p, (0.0, 100.0));
        assert_eq!(
            pb.episodes,
            [Episode {
                start: 0.0,
                end: 49.0,
                pauses: 3
            }]
        );
        assert!((pb.share - 0.49).abs() < 1e-12);
        let two = periodic_breathing(&p[..2], (0.0, 100.0));
        assert!(two.episodes.is_empty());
        let far = [(0.0, 3.0), (23.1, 26.1), (30.0, 33.0)];
        assert!(periodic_breathing(&far, (0.0, 100.0)).episodes.is_empty());
        assert_eq!(apneas(&p, 3.0).len(), 3);
        assert_eq!(apneas(&p, 20.0).len(), 0);
    }
}
