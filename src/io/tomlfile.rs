//! TOML input files (model and rig files): errors placed at their line and key, and
//! range checks on the values that parsed.

use crate::error::InputError;

pub fn de_error(text: &str, file: &str, e: &toml::de::Error) -> InputError {
    let line = e.span().map(|s| line_number(text, s.start));
    let mut message = e.message().trim().replace('\n', "; ");
    let field =
        message.split('`').nth(1).filter(|_| message.starts_with("unknown field")).map(str::to_string);
    // A syntax error's own words rarely say which setting it is in: quote the line.
    if let Some(l) = line.and_then(|l| text.lines().nth(l - 1)) {
        if !message.starts_with("unknown field") && !l.trim().is_empty() {
            message = format!("{message} (the line reads `{}`)", l.trim());
        }
    }
    InputError { file: file.to_string(), line, field, message }
}

fn line_number(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// The line of the value at a dotted key path, for messages about values that parsed.
pub fn line_of(text: &str, path: &[&str]) -> Option<usize> {
    let doc = toml_edit::ImDocument::parse(text).ok()?;
    let mut item = doc.as_item();
    for k in path {
        item = item.get(k)?;
    }
    item.span().map(|s| line_number(text, s.start))
}

/// A value out of its range: its dotted key path and what is wrong.
pub struct Violation {
    pub path: String,
    pub message: String,
}

/// A constraint on one value: a predicate and what the value must be.
pub type Rule = (fn(f64) -> bool, &'static str);
pub const POSITIVE: Rule = (|v| v > 0.0, "must be positive");
pub const NON_NEGATIVE: Rule = (|v| v >= 0.0, "must be zero or positive");
pub const ANY: Rule = (|_| true, "");
pub const FRACTION: Rule = (|v| (0.0..1.0).contains(&v), "must be in [0, 1)");

/// Values to check, in the order of the file, so that the first error is reported.
#[derive(Default)]
pub struct Checks(Vec<(String, f64, Rule)>);

impl Checks {
    pub fn add(&mut self, path: &str, v: f64, rule: Rule) {
        self.0.push((path.to_string(), v, rule));
    }

    /// The first value that is not finite or breaks its rule.
    pub fn first_violation(self) -> Option<Violation> {
        self.0.into_iter().find_map(|(path, v, (ok, what))| {
            if !v.is_finite() {
                Some(Violation { path, message: format!("must be a finite number, got {v}") })
            } else if !ok(v) {
                Some(Violation { path, message: format!("{what}, got {v}") })
            } else {
                None
            }
        })
    }
}

/// An input error at the key `path` of the file's text.
pub fn at_key(text: &str, file: &str, path: &str, message: String) -> InputError {
    let keys: Vec<&str> = path.split('.').collect();
    InputError { file: file.to_string(), line: line_of(text, &keys), field: Some(path.to_string()), message }
}

/// Parse `text` as `T`, with errors at their line.
pub fn parse<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T, InputError> {
    toml::from_str(text).map_err(|e| de_error(text, file, &e))
}

/// The checks on the belt rig's constants, shared by model and rig files.
pub fn check_belt_rig(c: &mut Checks, r: &crate::model::BeltRig) {
    c.add("rig.m", r.m, POSITIVE);
    c.add("rig.J", r.j, POSITIVE);
    c.add("rig.r", r.r, POSITIVE);
    c.add(
        "rig.k1",
        r.k1,
        (|v| v > 0.0, "must be positive: the block's spring to the base sets the rig's time scale"),
    );
    c.add("rig.k2", r.k2, NON_NEGATIVE);
    c.add("rig.k3", r.k3, NON_NEGATIVE);
    c.add("rig.c1", r.c1, NON_NEGATIVE);
    c.add("rig.c2", r.c2, NON_NEGATIVE);
}
