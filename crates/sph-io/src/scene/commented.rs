//! The commented scene `phantom-rs setup` writes: every section as its
//! owner serialises it, each key followed by its owner's one-line doc, and
//! each optional key that is unset listed as a comment. One writer serves
//! every section, so a new key is documented where it is declared.

use super::{PhysicsSection, RunSection, Scene, UnitsSection};
use crate::scene::MhdSection;
use serde::Serialize;
use sph_core::module::SceneSection;

/// One section: `[name]`, then each key as `value` serialises it (nested
/// tables inline) with its doc from `docs`, in the order of `docs`; a
/// documented key the value leaves out (an unset option) is written as a
/// comment, with its value from `examples` to uncomment.
pub(super) fn section<T: Serialize>(
    name: &str,
    value: &T,
    docs: &[(&'static str, &'static str)],
    examples: &[(&'static str, &'static str)],
) -> String {
    let table = toml::Table::try_from(value).expect("a scene section serialises as a TOML table");
    let mut out = format!("[{name}]");
    for (key, doc) in docs {
        match table.get(*key) {
            Some(value) => out.push_str(&format!("\n{key} = {value}  # {doc}")),
            None => {
                let example = examples
                    .iter()
                    .find(|(k, _)| k == key)
                    .map_or("...", |(_, v)| v);
                out.push_str(&format!("\n# {key} = {example}  # {doc}"));
            }
        }
    }
    // Keys without a doc (the tests refuse them) are still written.
    for (key, value) in table
        .iter()
        .filter(|(k, _)| !docs.iter().any(|(d, _)| d == k))
    {
        out.push_str(&format!("\n{key} = {value}"));
    }
    out
}

/// A module's own section, documented by its [`SceneSection`] impl.
fn module_section<S: SceneSection + Serialize>(value: &S) -> String {
    section(S::SECTION, value, value.key_docs(), &[])
}

impl Scene {
    /// The scene as TOML with every default spelled out and a comment on
    /// each key (hfact and the conductivity written resolved).
    pub fn to_commented_toml(&self) -> String {
        let physics = PhysicsSection {
            hfact: Some(self.physics.hfact()),
            conductivity: Some(self.physics.conductivity().unwrap_or(0.0)),
            ..self.physics.clone()
        };
        let mut parts = vec![
            "# phantom-rs scene: every key is listed with its value; see docs/scenes.md.".into(),
            format!("name = {:?}  # output files: <name>.ev", self.name),
            section("problem", &self.problem, self.problem.key_docs(), &[]),
            section("physics", &physics, PhysicsSection::KEY_DOCS, &[]),
            section(
                "run",
                &self.run,
                RunSection::KEY_DOCS,
                RunSection::UNSET_EXAMPLES,
            ),
        ];
        parts.extend(self.driving.as_ref().map(module_section));
        parts.extend(self.external.as_ref().map(module_section));
        parts.extend(self.gravity.as_ref().map(module_section));
        parts.extend(self.sinks.as_ref().map(module_section));
        parts.extend(
            self.units
                .as_ref()
                .map(|u| section("units", u, UnitsSection::KEY_DOCS, &[])),
        );
        parts.extend(
            self.mhd
                .as_ref()
                .map(|m| section("mhd", m, MhdSection::KEY_DOCS, &[])),
        );
        let mut out = parts.join("\n\n");
        out.push('\n');
        out
    }
}
