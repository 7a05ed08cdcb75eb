//! Two-number arrays in TOML files (`window = [2, 4]`, `gamma = [0.9, 1.1]`): exactly two, an
//! array of any other length refused by its length (serde's fixed arrays ignore extra elements).

use serde::Deserialize;
use serde::de::{Deserializer, Error};
use std::collections::BTreeMap;

fn exact<E: Error>(v: Vec<f64>) -> Result<[f64; 2], E> {
    <[f64; 2]>::try_from(v.as_slice())
        .map_err(|_| E::invalid_length(v.len(), &"two numbers, [from, to]"))
}

/// An optional pair (`#[serde(default, deserialize_with = "crate::pair::option")]`).
pub(crate) fn option<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
    Option::<Vec<f64>>::deserialize(d)?.map(exact).transpose()
}

/// A table of pairs by name (`[bounds]`).
pub(crate) fn map<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, [f64; 2]>, D::Error> {
    (BTreeMap::<String, Vec<f64>>::deserialize(d)?.into_iter())
        .map(|(k, v)| {
            exact(v)
                .map(|p| (k.clone(), p))
                .map_err(|e: D::Error| D::Error::custom(format!("{k}: {e}")))
        })
        .collect()
}

/// A list of pairs (`exclude = [[a, b], …]`), each exactly two numbers.
pub(crate) fn list<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 2]>, D::Error> {
    (Vec::<Vec<f64>>::deserialize(d)?.into_iter())
        .enumerate()
        .map(|(i, v)| {
            exact(v).map_err(|e: D::Error| D::Error::custom(format!("entry {}: {e}", i + 1)))
        })
        .collect()
}
