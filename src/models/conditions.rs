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

/// A parameter: its position in the model's table and its name.
///
/// ```
/// let k: neolung::models::conditions::Named = (2, "k".to_string());
/// assert_eq!(k.1, "k");
/// ```
pub type Named = (usize, String);

/// The shared and per-condition parameters of a problem or a design: each one the model
/// estimates, none listed twice or in both lists, at least one in all.
///
/// ```
/// use neolung::models::conditions::parameter_lists;
/// use neolung::models::foster::Foster;
/// let (shared, own) = parameter_lists::<Foster, 4>(&["k".into()], &["Amus".into()]).unwrap();
/// assert_eq!((shared[0].1.as_str(), own[0].1.as_str()), ("k", "Amus"));
/// let both = parameter_lists::<Foster, 4>(&["k".into()], &["k".into()]).unwrap_err();
/// assert!(both.contains("both shared and per-condition"));
/// assert!(parameter_lists::<Foster, 4>(&[], &[]).is_err());
/// ```
pub fn parameter_lists<M: Catalogued<N>, const N: usize>(
    shared: &[String],
    own: &[String],
) -> Result<(Vec<Named>, Vec<Named>), String> {
    let names = M::table().names();
    let list = |names_given: &[String], what: &str| -> Result<Vec<Named>, String> {
        let mut out: Vec<Named> = Vec::new();
        for n in names_given {
            let i = M::fittable(n).map_err(|e| format!("{what}: {e}"))?;
            let name = names
                .get(i)
                .cloned()
                .unwrap_or_else(|| n.trim().to_string());
            if out.iter().any(|p| p.0 == i) {
                return Err(format!("{what}: parameter {name} is listed twice"));
            }
            out.push((i, name));
        }
        Ok(out)
    };
    let (shared, own) = (list(shared, "params")?, list(own, "per_condition")?);
    if let Some(both) = shared.iter().find(|p| own.iter().any(|o| o.0 == p.0)) {
        return Err(format!(
            "{} is both shared and per-condition (in params and per_condition)",
            both.1
        ));
    }
    if shared.is_empty() && own.is_empty() {
        return Err("params and per_condition name no parameter to fit".into());
    }
    Ok((shared, own))
}

/// The model a file is read for: the file's `model` key and the one asked for (`--model`)
/// must agree; either alone decides; neither: the lung. Lower case.
///
/// ```
/// use neolung::models::conditions::chosen_model;
/// assert_eq!(chosen_model(Some("Foster"), None).unwrap(), "foster");
/// assert_eq!(chosen_model(None, None).unwrap(), "lung");
/// assert_eq!(chosen_model(Some("taa"), Some("foster")).unwrap_err(), "the file is for model taa, not foster");
/// ```
pub fn chosen_model(in_file: Option<&str>, asked: Option<&str>) -> Result<String, String> {
    match (in_file.map(str::trim), asked.map(str::trim)) {
        (Some(a), Some(b)) if !a.eq_ignore_ascii_case(b) => {
            Err(format!("the file is for model {a}, not {b}"))
        }
        (Some(a), _) | (None, Some(a)) => Ok(a.to_ascii_lowercase()),
        (None, None) => Ok("lung".to_string()),
    }
}
