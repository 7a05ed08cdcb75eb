//! Splitting a sweep across processes or machines: shard `i` of `N` owns every item whose index
//! in its design is `i − 1` modulo `N`, so each shard gets an even share of every part of the
//! design, and the shards together own every item exactly once.
//!
//! ```
//! use neolung::shard::Shard;
//! let shards: Vec<Shard> = (1..=3).map(|i| Shard::new(i, 3).unwrap()).collect();
//! // Every index is owned by exactly one shard.
//! assert!((0..10).all(|k| shards.iter().filter(|s| s.owns(k)).count() == 1));
//! ```

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Shard `index` of `count` (1-based, as in `--shard 2/4`).
///
/// ```
/// use neolung::shard::Shard;
/// let s: Shard = "2/4".parse().unwrap();
/// assert_eq!((s.index, s.count, s.to_string()), (2, 4, "2/4".to_string()));
/// assert!(s.owns(1) && s.owns(5) && !s.owns(2));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Shard {
    /// Which shard, 1 ≤ index ≤ count.
    pub index: usize,
    /// How many shards.
    pub count: usize,
}

/// A shard that cannot be.
///
/// ```
/// use neolung::shard::{Shard, ShardError};
/// assert!(matches!("5/4".parse::<Shard>(), Err(ShardError::OutOfRange { index: 5, count: 4 })));
/// assert!(matches!("two".parse::<Shard>(), Err(ShardError::Malformed(_))));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ShardError {
    /// Not of the form `i/N`.
    #[error("shard '{0}': expected i/N with whole numbers, as in 2/4")]
    Malformed(String),
    /// Index outside 1..=count, or no shards.
    #[error("shard {index}/{count}: need 1 ≤ i ≤ N")]
    OutOfRange {
        /// The index given.
        index: usize,
        /// The count given.
        count: usize,
    },
    /// A set of shards that is not one whole split.
    #[error("{0}")]
    Incomplete(String),
}

impl Shard {
    /// Shard `index` of `count`, checked.
    ///
    /// ```
    /// use neolung::shard::Shard;
    /// assert!(Shard::new(1, 1).is_ok());
    /// assert!(Shard::new(0, 2).is_err());
    /// ```
    pub fn new(index: usize, count: usize) -> Result<Shard, ShardError> {
        if count == 0 || index == 0 || index > count {
            return Err(ShardError::OutOfRange { index, count });
        }
        Ok(Shard { index, count })
    }

    /// The whole design as one shard.
    ///
    /// ```
    /// use neolung::shard::Shard;
    /// assert!((0..5).all(|k| Shard::WHOLE.owns(k)));
    /// ```
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Whether item `k` (0-based, in design order) belongs to this shard.
    ///
    /// ```
    /// use neolung::shard::Shard;
    /// let s = Shard::new(1, 2).unwrap();
    /// assert_eq!((0..4).filter(|&k| s.owns(k)).collect::<Vec<_>>(), vec![0, 2]);
    /// ```
    pub fn owns(&self, k: usize) -> bool {
        self.count > 0 && k % self.count == self.index - 1
    }

    /// How many of `n` items this shard owns.
    ///
    /// ```
    /// use neolung::shard::Shard;
    /// assert_eq!((Shard::new(1, 3).unwrap().share(10), Shard::new(3, 3).unwrap().share(10)), (4, 3));
    /// ```
    pub fn share(&self, n: usize) -> usize {
        (0..n).filter(|&k| self.owns(k)).count()
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = ShardError;

    fn from_str(s: &str) -> Result<Shard, ShardError> {
        let malformed = || ShardError::Malformed(s.to_string());
        let (i, n) = s.trim().split_once('/').ok_or_else(malformed)?;
        let parse = |x: &str| x.trim().parse::<usize>().map_err(|_| malformed());
        Shard::new(parse(i)?, parse(n)?)
    }
}

/// Checks that `shards` are the whole of one split: the same count, every index once.
///
/// ```
/// use neolung::shard::{Shard, complete};
/// let s = |i| Shard::new(i, 2).unwrap();
/// assert!(complete(&[s(2), s(1)]).is_ok());
/// assert_eq!(complete(&[s(1)]).unwrap_err().to_string(), "missing shard 2/2");
/// assert_eq!(complete(&[s(1), s(1), s(2)]).unwrap_err().to_string(), "shard 1/2 is given twice");
/// ```
pub fn complete(shards: &[Shard]) -> Result<(), ShardError> {
    let bad = ShardError::Incomplete;
    let Some(n) = shards.first().map(|s| s.count) else {
        return Err(bad("no shards".into()));
    };
    if let Some(other) = shards.iter().find(|s| s.count != n) {
        return Err(bad(format!(
            "shards of different splits: {} and {other}",
            shards.first().map_or(String::new(), ToString::to_string)
        )));
    }
    for i in 1..=n {
        match shards.iter().filter(|s| s.index == i).count() {
            0 => return Err(bad(format!("missing shard {i}/{n}"))),
            1 => {}
            _ => return Err(bad(format!("shard {i}/{n} is given twice"))),
        }
    }
    Ok(())
}
