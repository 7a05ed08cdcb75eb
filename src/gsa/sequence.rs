//! Sample designs on the unit cube: the scrambled Sobol' sequence and Latin hypercubes, both
//! fixed by a seed.

use crate::fit::rng;
use rand::RngExt;
use sobol::Sobol;
use sobol::params::JoeKuoD6;

/// The most dimensions [`scrambled_sobol`] supports (the Joe–Kuo table's).
pub const MAX_SOBOL_DIM: usize = 21201;

/// The first `n` points of the `dim`-dimensional Sobol' sequence (Joe–Kuo D6 direction
/// numbers), each coordinate Owen-scrambled with hash-based nested uniform scrambling (Burley
/// 2020) seeded per dimension from `seed`. Points lie in (0, 1)^dim.
///
/// ```
/// use neolung::gsa::sequence::scrambled_sobol;
/// let p = scrambled_sobol(8, 2, 1).unwrap();
/// // A (0, 3, 2)-net: each of the 8 strata [k/8, (k+1)/8) of a coordinate holds one point.
/// let mut strata: Vec<usize> = p.iter().map(|x| (x[0] * 8.0) as usize).collect();
/// strata.sort();
/// assert_eq!(strata, (0..8).collect::<Vec<_>>());
/// assert_ne!(p, scrambled_sobol(8, 2, 2).unwrap()); // another seed, another scramble
/// ```
pub fn scrambled_sobol(n: usize, dim: usize, seed: u64) -> Result<Vec<Vec<f64>>, String> {
    if dim == 0 || dim > MAX_SOBOL_DIM {
        return Err(format!(
            "a Sobol' sequence of {dim} dimensions: 1 to {MAX_SOBOL_DIM}"
        ));
    }
    let params = JoeKuoD6::extended();
    let mut g = rng(seed, u64::MAX);
    let seeds: Vec<u32> = (0..dim).map(|_| g.random()).collect();
    let scale = 1.0 / 4_294_967_296.0;
    Ok(Sobol::<u32>::new(dim, &params)
        .take(n)
        .map(|p| {
            (p.iter().zip(&seeds))
                .map(|(&v, &s)| (f64::from(owen_scramble(v, s)) + 0.5) * scale)
                .collect()
        })
        .collect())
}

/// Nested uniform (Owen) scrambling of a 32-bit fraction: a hash that only carries bits
/// upwards (so each bit depends on the higher-order bits of the fraction alone), applied to the
/// bit-reversed value.
fn owen_scramble(v: u32, seed: u32) -> u32 {
    let mut x = v.reverse_bits();
    x ^= x.wrapping_mul(0x3d20_adea);
    x = x.wrapping_add(seed);
    x = x.wrapping_mul((seed >> 16) | 1);
    x ^= x.wrapping_mul(0x0552_6c56);
    x ^= x.wrapping_mul(0x53a2_2864);
    x.reverse_bits()
}

/// `n` points of a Latin hypercube in `dim` dimensions: in each coordinate one point in each of
/// the n strata, at a uniform position inside it, the strata permuted independently per
/// coordinate. Fixed by `seed`.
///
/// ```
/// use neolung::gsa::sequence::latin_hypercube;
/// let p = latin_hypercube(5, 3, 7);
/// for d in 0..3 {
///     let mut s: Vec<usize> = p.iter().map(|x| (x[d] * 5.0) as usize).collect();
///     s.sort();
///     assert_eq!(s, vec![0, 1, 2, 3, 4]);
/// }
/// assert_eq!(p, latin_hypercube(5, 3, 7));
/// ```
pub fn latin_hypercube(n: usize, dim: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut g = rng(seed, u64::MAX - 1);
    let mut points = vec![vec![0.0; dim]; n];
    for d in 0..dim {
        let mut strata: Vec<usize> = (0..n).collect();
        // Fisher–Yates, drawn in a fixed order.
        for i in (1..n).rev() {
            let j = g.random_range(0..=i);
            strata.swap(i, j);
        }
        for (p, &s) in points.iter_mut().zip(&strata) {
            let u: f64 = g.random();
            p[d] = (s as f64 + u) / n as f64;
        }
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scrambling_keeps_the_net_in_two_dimensions() {
        // The first 2^m points of a scrambled 2-D Sobol' sequence are a (0, m, 2)-net: every
        // elementary box of volume 2^-m holds exactly one point.
        let m = 6;
        let n = 1usize << m;
        let p = scrambled_sobol(n, 2, 42).unwrap();
        for a in 0..=m {
            let (bx, by) = (1usize << a, 1usize << (m - a));
            let mut seen = vec![false; n];
            for x in &p {
                let cell = (x[0] * bx as f64) as usize * by + (x[1] * by as f64) as usize;
                assert!(!seen[cell], "two points in one box ({a})");
                seen[cell] = true;
            }
        }
    }

    #[test]
    fn scrambled_means_are_unbiased_for_a_smooth_integrand() {
        // ∫ x y z over the cube = 1/8; the scrambled estimate at n = 1024 is far closer than MC.
        let p = scrambled_sobol(1024, 3, 5).unwrap();
        let mean = p.iter().map(|x| x[0] * x[1] * x[2]).sum::<f64>() / 1024.0;
        assert!((mean - 0.125).abs() < 1e-3, "{mean}");
    }

    #[test]
    fn bad_dimensions_are_refused() {
        assert!(scrambled_sobol(4, 0, 1).is_err());
    }
}
