//! What problem and candidates files share, for every model: reading the file, checking
//! condition ids, naming per-condition columns, and a condition's values with its overrides.

use super::catalogue::Catalogued;
use std::collections::BTreeMap;
use std::path::Path;

/// `NAME@ID`: how a per-condition parameter is named in every output.
///
/// ```
/// assert_eq!(neolung::models::conditions::column_name("Amus", "cpap"), "Amus@cpap");
/// ```
pub fn column_name(name: &str, id: &str) -> String {
    format!("{name}@{id}")
}

/// A TOML file's name (for messages), text and folder (relative paths start there).
pub(crate) fn read_toml<'p>(
    path: &'p Path,
    what: &str,
) -> Result<(String, String, &'p Path), (String, String)> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((file, text, path.parent().unwrap_or(Path::new(".")))),
        Err(e) => Err((file, format!("cannot read the {what} file: {e}"))),
    }
}

/// Refuses an id used twice, or one that is not a PEtab identifier (letters, digits and `_`, not
/// starting with a digit): ids name columns (`NAME@ID`) and table rows.
pub(crate) fn check_ids<'a>(ids: impl Iterator<Item = &'a str> + Clone) -> Result<(), String> {
    for id in ids.clone() {
        let mut chars = id.chars();
        let first_ok = chars
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_');
        if !first_ok || !chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(format!(
                "condition id {id:?} must be a PEtab identifier: letters, digits and '_', not \
                 starting with a digit"
            ));
        }
    }
    check_unique(ids)
}

/// Refuses a condition named twice.
pub(crate) fn check_unique<'a>(ids: impl Iterator<Item = &'a str>) -> Result<(), String> {
    let mut seen: Vec<&str> = Vec::new();
    for id in ids {
        if seen.contains(&id) {
            return Err(format!("condition id '{id}' is used twice"));
        }
        seen.push(id);
    }
    Ok(())
}

/// A scenario's values with a condition's `set` overrides (each a table parameter).
///
/// ```
/// use neolung::models::conditions::condition_values;
/// use neolung::models::foster::Foster;
/// let set = [("Pao".to_string(), 3.0)].into_iter().collect();
/// assert_eq!(condition_values::<Foster, 4>("treated-cpap0", &set).unwrap()[22], 3.0);
/// ```
pub fn condition_values<M: Catalogued<N>, const N: usize>(
    scenario: &str,
    set: &BTreeMap<String, f64>,
) -> Result<Vec<f64>, String> {
    let table = M::table();
    let mut values = table.scenario_values(scenario).map_err(|e| e.to_string())?;
    for (name, v) in set {
        let i = table.index(name).map_err(|e| format!("set: {e}"))?;
        if let Some(slot) = values.get_mut(i) {
            *slot = *v;
        }
    }
    Ok(values)
}
