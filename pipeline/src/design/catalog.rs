//! `config/architectures.toml` and `config/components.toml`: read and checked.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, bail};
use serde::Deserialize;

/// One design variable of an architecture.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VariableSpec {
    pub name: String,
    pub low: f64,
    pub high: f64,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArchitectureSpec {
    pub id: String,
    pub name: String,
    pub transmission: ddm::power::Transmission,
    pub strategy: ddm::power::StrategyName,
    pub modules: Vec<String>,
    pub variables: Vec<VariableSpec>,
}

/// What an architecture is, for the analyst: derived from its modules (so that a new
/// architecture cannot state them wrongly) and written into every table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attributes {
    /// No emission at the train (tank-to-wheel): no diesel engine on board.
    pub zero_emission: bool,
    /// Runs only under the wire: an overhead line or third rail and nothing on board to
    /// drive with where there is none.
    pub needs_wire: bool,
    /// A battery train without an on-board source: recharged from the wire, stationary
    /// chargers or the depot.
    pub plug_in: bool,
    /// What it carries its energy as: `diesel`, `hydrogen`, `electricity`, or
    /// `diesel+electricity` (a bi-mode train).
    pub energy_carrier: &'static str,
}

/// Every value of [`Attributes::energy_carrier`], in order.
pub const ENERGY_CARRIERS: [&str; 4] = ["diesel", "hydrogen", "electricity", "diesel+electricity"];

impl ArchitectureSpec {
    pub fn has(&self, module: &str) -> bool {
        self.modules.iter().any(|m| m == module)
    }

    pub fn attributes(&self) -> Attributes {
        let diesel = self.has("diesel");
        let fuel_cell = self.has("fuel_cell");
        let wire = self.has("overhead_line") || self.has("third_rail");
        let storage = ["battery", "supercapacitor", "flywheel"].iter().any(|m| self.has(m));
        let electric = wire || self.has("stationary_charging");
        Attributes {
            zero_emission: !diesel,
            needs_wire: wire && !diesel && !fuel_cell && !storage,
            plug_in: self.has("battery") && !diesel && !fuel_cell,
            energy_carrier: match (diesel, fuel_cell) {
                (true, _) if electric => "diesel+electricity",
                (true, _) => "diesel",
                (false, true) => "hydrogen",
                (false, false) => "electricity",
            },
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArchitectureCatalog {
    #[serde(rename = "architecture")]
    pub architectures: Vec<ArchitectureSpec>,
    /// The step each size variable is bought in (`diesel_kw = 10.0`); a variable not named
    /// here is continuous. Designs closer than a step are one design to a buyer, so the
    /// optimiser keeps sizes on this grid and evaluates each grid point once.
    #[serde(default)]
    pub steps: BTreeMap<String, f64>,
    /// Where each step comes from.
    #[serde(default)]
    pub sources: BTreeMap<String, String>,
}

/// Modules an architecture may name, and the size variable each is sized by.
pub const MODULES: [(&str, &str); 8] = [
    ("diesel", "diesel_kw"),
    ("battery", "battery_kwh"),
    ("supercapacitor", "supercapacitor_kwh"),
    ("flywheel", "flywheel_kwh"),
    ("fuel_cell", "fuel_cell_kw"),
    ("overhead_line", "overhead_line_kw"),
    ("stationary_charging", "stationary_charging_kw"),
    ("third_rail", "third_rail_kw"),
];

/// Variables that size something other than a module.
const OTHER_VARIABLES: [&str; 1] = ["hydrogen_tank_kg"];

impl ArchitectureCatalog {
    /// From a file (the command reads its files through `parse`, beside embedded defaults).
    #[cfg(test)]
    pub fn load(path: &Path) -> anyhow::Result<ArchitectureCatalog> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        ArchitectureCatalog::parse(&text, &path.display().to_string())
    }

    /// From the text of a catalogue; `name` says where it came from in errors.
    pub fn parse(text: &str, name: &str) -> anyhow::Result<ArchitectureCatalog> {
        let cat: ArchitectureCatalog = toml::from_str(text).with_context(|| format!("parsing {name}"))?;
        cat.check().with_context(|| format!("checking {name}"))?;
        Ok(cat)
    }

    /// The step of size variable `name`; `None` when it is continuous.
    pub fn step(&self, name: &str) -> Option<f64> {
        self.steps.get(name).copied()
    }

    fn check(&self) -> anyhow::Result<()> {
        for (name, step) in &self.steps {
            let known = MODULES.iter().any(|(_, v)| v == name) || OTHER_VARIABLES.contains(&name.as_str());
            if !known {
                bail!(
                    "steps: {name:?} is not a size variable: expected one of {:?} or {OTHER_VARIABLES:?}",
                    MODULES.map(|m| m.1)
                );
            }
            if !(step.is_finite() && *step > 0.0) {
                bail!("steps: {name} = {step}: expected a step > 0");
            }
            if !self.sources.contains_key(&format!("steps.{name}")) {
                bail!("steps: {name} has no source: add \"steps.{name}\" to [sources]");
            }
        }
        let mut ids = std::collections::BTreeSet::new();
        for a in &self.architectures {
            if !ids.insert(&a.id) {
                bail!("architecture {:?} appears twice", a.id);
            }
            for m in &a.modules {
                if !MODULES.iter().any(|(name, _)| name == m) {
                    bail!("architecture {}: module {m:?} is unknown: expected one of {:?}", a.id, MODULES.map(|m| m.0));
                }
            }
            for v in &a.variables {
                let sizes_module = MODULES.iter().find(|(_, var)| *var == v.name);
                match sizes_module {
                    Some((module, _)) if !a.modules.iter().any(|m| m == module) => {
                        bail!("architecture {}: variable {} sizes {module}, which it does not have", a.id, v.name)
                    }
                    None if !OTHER_VARIABLES.contains(&v.name.as_str()) => {
                        bail!("architecture {}: variable {:?} is unknown", a.id, v.name)
                    }
                    _ => {}
                }
                if !(v.low.is_finite() && v.high.is_finite() && v.low >= 0.0 && v.low < v.high) {
                    bail!(
                        "architecture {}: variable {} bounds [{}, {}]: expected 0 ≤ low < high",
                        a.id,
                        v.name,
                        v.low,
                        v.high
                    );
                }
            }
            if a.modules.iter().any(|m| m == "fuel_cell")
                && !a.modules.iter().any(|m| ["battery", "supercapacitor", "flywheel"].contains(&m.as_str()))
            {
                bail!("architecture {}: a fuel cell needs an electrical storage", a.id);
            }
        }
        Ok(())
    }
}

/// The component catalogue: groups of numeric values with their sources.
#[derive(Debug, Clone)]
pub struct ComponentCatalog {
    pub values: BTreeMap<String, BTreeMap<String, f64>>,
    /// `[curves]`: efficiency characteristics, `[[x, efficiency], …]`.
    pub curves: BTreeMap<String, Vec<[f64; 2]>>,
    pub sources: BTreeMap<String, String>,
}

impl ComponentCatalog {
    /// From a file (the command reads its files through `parse`, beside embedded defaults).
    #[cfg(test)]
    pub fn load(path: &Path) -> anyhow::Result<ComponentCatalog> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        ComponentCatalog::parse(&text, Path::new(&path.display().to_string()))
    }

    /// From the text of a catalogue; `path` says where it came from in errors.
    pub fn parse(text: &str, path: &Path) -> anyhow::Result<ComponentCatalog> {
        let doc: toml::Table = toml::from_str(text).with_context(|| format!("parsing {}", path.display()))?;
        let mut values = BTreeMap::new();
        let mut sources = BTreeMap::new();
        let mut curves = BTreeMap::new();
        for (group, v) in doc {
            let table = v.as_table().with_context(|| format!("{}: {group}: expected a table", path.display()))?;
            if group == "sources" {
                for (k, s) in table {
                    sources.insert(k.clone(), s.as_str().unwrap_or_default().to_string());
                }
                continue;
            }
            if group == "curves" {
                for (k, c) in table {
                    let pts: Vec<[f64; 2]> = c
                        .clone()
                        .try_into()
                        .with_context(|| format!("{}: curves.{k}: expected [[x, efficiency], …]", path.display()))?;
                    curves.insert(k.clone(), pts);
                }
                continue;
            }
            let mut g = BTreeMap::new();
            for (k, x) in table {
                let x = x
                    .as_float()
                    .or_else(|| x.as_integer().map(|i| i as f64))
                    .with_context(|| format!("{}: {group}.{k}: expected a number", path.display()))?;
                g.insert(k.clone(), x);
            }
            values.insert(group, g);
        }
        let cat = ComponentCatalog { values, curves, sources };
        for key in cat.keys() {
            let s = cat.sources.get(&key).map(String::as_str).unwrap_or("");
            if !(s.starts_with("[S]") || s.starts_with("[E]")) {
                bail!("{}: {key} has no source: add \"[S] …\" or \"[E] …\" under [sources]", path.display());
            }
        }
        Ok(cat)
    }

    pub fn keys(&self) -> Vec<String> {
        let mut keys: Vec<String> =
            self.values.iter().flat_map(|(g, t)| t.keys().map(move |k| format!("{g}.{k}"))).collect();
        keys.extend(self.curves.keys().map(|k| format!("curves.{k}")));
        keys
    }

    /// A value the design framework needs; a missing one is a configuration error.
    pub fn value(&self, group: &str, key: &str) -> anyhow::Result<f64> {
        self.get(group, key).with_context(|| format!("components: {group}.{key} is missing"))
    }

    pub fn curve(&self, name: &str) -> anyhow::Result<Vec<[f64; 2]>> {
        self.curves.get(name).cloned().with_context(|| format!("components: curves.{name} is missing"))
    }

    pub fn get(&self, group: &str, key: &str) -> Option<f64> {
        self.values.get(group).and_then(|g| g.get(key)).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    #[test]
    fn the_architecture_catalogue_has_the_papers_combinations() {
        let cat = ArchitectureCatalog::load(&root().join("config/architectures.toml")).unwrap();
        let ids: Vec<&str> = cat.architectures.iter().map(|a| a.id.as_str()).collect();
        for id in [
            "diesel_hydraulic",
            "diesel_electric",
            "diesel_battery",
            "diesel_supercapacitor",
            "diesel_flywheel",
            "battery_electric",
            "fuel_cell_battery",
            "fuel_cell_supercapacitor",
            "emu",
            "bi_mode",
        ] {
            assert!(ids.contains(&id), "missing {id}");
        }
        let fc = cat.architectures.iter().find(|a| a.id == "fuel_cell_battery").unwrap();
        assert_eq!(fc.strategy, ddm::power::StrategyName::FcFollowSoc);
        assert!(fc.variables.iter().any(|v| v.name == "hydrogen_tank_kg"));
    }

    #[test]
    fn every_architecture_says_what_it_is() {
        let cat = ArchitectureCatalog::load(&root().join("config/architectures.toml")).unwrap();
        let of = |id: &str| cat.architectures.iter().find(|a| a.id == id).unwrap().attributes();
        // (id, zero emission, needs wire, plug-in, energy carrier), from what each train is.
        let expected = [
            ("diesel_hydraulic", false, false, false, "diesel"),
            ("diesel_electric", false, false, false, "diesel"),
            ("diesel_battery", false, false, false, "diesel"),
            ("diesel_supercapacitor", false, false, false, "diesel"),
            ("diesel_flywheel", false, false, false, "diesel"),
            ("battery_electric", true, false, true, "electricity"),
            ("fuel_cell_battery", true, false, false, "hydrogen"),
            ("fuel_cell_supercapacitor", true, false, false, "hydrogen"),
            ("emu", true, true, false, "electricity"),
            ("third_rail_emu", true, true, false, "electricity"),
            ("bi_mode", false, false, false, "diesel+electricity"),
        ];
        assert_eq!(expected.len(), cat.architectures.len(), "a new architecture needs a row here");
        for (id, zero_emission, needs_wire, plug_in, energy_carrier) in expected {
            assert_eq!(of(id), Attributes { zero_emission, needs_wire, plug_in, energy_carrier }, "{id}");
        }
    }

    #[test]
    fn a_bad_architecture_is_refused_with_its_reason() {
        let text = r#"
[[architecture]]
id = "x"
name = "fuel cell alone"
transmission = "electric"
strategy = "fc_follow_soc"
modules = ["fuel_cell"]
variables = [{ name = "fuel_cell_kw", low = 100.0, high = 500.0 }]
"#;
        let cat: ArchitectureCatalog = toml::from_str(text).unwrap();
        assert!(cat.check().unwrap_err().to_string().contains("needs an electrical storage"));
        let bad_var =
            text.replace("fuel_cell_kw", "battery_kwh").replace("[\"fuel_cell\"]", "[\"fuel_cell\", \"flywheel\"]");
        let cat: ArchitectureCatalog = toml::from_str(&bad_var).unwrap();
        assert!(cat.check().unwrap_err().to_string().contains("sizes battery, which it does not have"));
    }

    #[test]
    fn every_component_value_names_its_source() {
        let cat = ComponentCatalog::load(&root().join("config/components.toml")).unwrap();
        assert!(cat.keys().len() > 50);
        assert_eq!(cat.get("co2", "diesel_ttw_kg_per_l"), Some(2.645));
        assert_eq!(cat.get("hydrodynamic_transmission", "efficiency"), Some(0.775));
    }
}
