//! `config/design.toml`: the train body, mass model, service, limits, inner loop and optimiser
//! settings of the design framework.

use std::collections::BTreeMap;
#[cfg(test)]
use std::path::Path;

use anyhow::{Context, bail};
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignConfig {
    pub train: TrainBody,
    pub mass_model: MassModel,
    pub service: Service,
    pub limits: Limits,
    pub inner_loop: InnerLoop,
    pub optimizer: OptimizerSettings,
    #[serde(default)]
    pub sources: BTreeMap<String, String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainBody {
    pub name: String,
    pub seats: u32,
    pub cabs: u32,
    pub bogies: u32,
    pub tilting: bool,
    pub length_m: f64,
    pub axles: u32,
    pub driven_axles: u32,
    pub rotating_mass_factor: f64,
    pub davis_a_n_per_t: f64,
    pub davis_c_n_per_mps2: f64,
    pub max_force_kn: f64,
    pub max_speed_kmh: f64,
    pub service_deceleration_mps2: f64,
    pub auxiliary_kw: f64,
}

/// The paper's mass model (3.2).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassModel {
    pub structure_kg_per_seat: f64,
    pub bogie_kg: f64,
    pub tilting_bogie_extra_kg: f64,
    pub cab_kg: f64,
    pub payload_kg_per_seat: f64,
    pub load_factor: f64,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Service {
    pub annual_km: f64,
    pub daily_range_km: f64,
    pub turnaround_s: f64,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    pub pu_mass_limit_kg: f64,
    pub volume_budget_m3: f64,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InnerLoop {
    /// The loop has converged when the day's fuel it carries differs from what the run burnt
    /// by at most this share of the vehicle's mass.
    pub fuel_mass_tolerance: f64,
    /// |end − start| of each storage, as a share of its usable window, at which a run counts
    /// as charge-neutral.
    pub charge_tolerance: f64,
    pub max_iterations: usize,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerSettings {
    pub population: usize,
    pub generations: usize,
    pub seed: u64,
    pub objectives: Vec<String>,
}

impl DesignConfig {
    /// From a file (the command reads its files through `parse`, beside embedded defaults).
    #[cfg(test)]
    pub fn load(path: &Path) -> anyhow::Result<DesignConfig> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        DesignConfig::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, name: &str) -> anyhow::Result<DesignConfig> {
        let c: DesignConfig = toml::from_str(text).with_context(|| format!("parsing {name}"))?;
        for o in &c.optimizer.objectives {
            if !super::metrics::OBJECTIVES.contains(&o.as_str()) {
                bail!(
                    "{name}: optimizer.objectives: {o:?} is unknown: expected some of {:?}",
                    super::metrics::OBJECTIVES
                );
            }
        }
        // Every value names its source, as in the vehicle files.
        let doc: toml::Table = toml::from_str(text).with_context(|| format!("parsing {name}"))?;
        for (group, table) in doc.iter().filter(|(g, _)| *g != "sources") {
            for key in table.as_table().map(|t| t.keys().cloned().collect::<Vec<_>>()).unwrap_or_default() {
                let path = format!("{group}.{key}");
                let s = c.sources.get(&path).map(String::as_str).unwrap_or("");
                if path != "train.name" && !(s.starts_with("[S]") || s.starts_with("[E]") || s.starts_with('—')) {
                    bail!("{name}: {path} has no source: add \"[S] …\" or \"[E] …\" under [sources]");
                }
            }
        }
        // Every number is one: a NaN or an infinity would switch a check off (a limit
        // compared with NaN never binds) or poison every design.
        for (group, table) in doc.iter().filter(|(g, _)| *g != "sources") {
            for (key, value) in table.as_table().into_iter().flatten() {
                if let Some(x) = value.as_float().filter(|x| !x.is_finite()) {
                    bail!("{name}: {group}.{key} = {x}: expected a finite number");
                }
            }
        }
        for (key, value, max) in [
            ("limits.pu_mass_limit_kg", c.limits.pu_mass_limit_kg, 1e5),
            ("limits.volume_budget_m3", c.limits.volume_budget_m3, 500.0),
        ] {
            if !(value > 0.0 && value <= max) {
                bail!("{name}: {key} = {value}: expected more than 0 and at most {max}");
            }
        }
        if !(2..=3).contains(&c.optimizer.objectives.len()) {
            bail!("{name}: optimizer.objectives: expected 2 or 3 objectives (NSGA-II; the rest are columns)");
        }
        Ok(c)
    }
}

/// The most designs one track's run may evaluate: population × (generations + 1) [E: the
/// designs table holds one row a design, ≈ 0.5 kB, so 2 million rows are ≈ 1 GB; the default
/// run evaluates 10,100].
pub const MAX_EVALUATIONS: usize = 2_000_000;

impl OptimizerSettings {
    /// The population, generations and their product within their ranges, after the command
    /// line's overrides: a typo of 10⁹ is refused before any work, not found out of memory.
    /// Each value is blamed on what set it: `--population` / `--generations` where the
    /// command line did (`from_flags`), else `name`'s key.
    pub fn check(&self, name: &str, from_flags: (bool, bool)) -> anyhow::Result<()> {
        let source =
            |flag: bool, key: &str, cli: &str| if flag { cli.to_string() } else { format!("{name}: optimizer.{key}") };
        if !(2..=100_000).contains(&self.population) {
            bail!("{} = {}: expected 2 … 100000", source(from_flags.0, "population", "--population"), self.population);
        }
        if self.generations > 100_000 {
            bail!(
                "{} = {}: expected 0 … 100000",
                source(from_flags.1, "generations", "--generations"),
                self.generations
            );
        }
        let evaluations = self.population.saturating_mul(self.generations.saturating_add(1));
        if evaluations > MAX_EVALUATIONS {
            bail!(
                "{} × ({} + 1) = {evaluations} designs a track: more than the \
                 {MAX_EVALUATIONS} a run may evaluate and keep (its designs table)",
                source(from_flags.0, "population", "--population") + &format!(" {}", self.population),
                source(from_flags.1, "generations", "--generations") + &format!(" {}", self.generations),
            );
        }
        Ok(())
    }
}

/// Masses of the mass model's parts, kg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassBreakdown {
    pub structure_kg: f64,
    pub bogies_kg: f64,
    pub cabs_kg: f64,
    pub payload_kg: f64,
    pub propulsion_kg: f64,
}

impl MassBreakdown {
    pub fn total_kg(&self) -> f64 {
        self.structure_kg + self.bogies_kg + self.cabs_kg + self.payload_kg + self.propulsion_kg
    }
}

impl MassModel {
    /// The paper's mass model: cabin structure per seat, bogies (+ tilting), driver's cabs,
    /// payload per seat × load factor, plus the propulsion system.
    pub fn mass(&self, seats: u32, cabs: u32, bogies: u32, tilting: bool, propulsion_kg: f64) -> MassBreakdown {
        let bogie = self.bogie_kg + if tilting { self.tilting_bogie_extra_kg } else { 0.0 };
        MassBreakdown {
            structure_kg: self.structure_kg_per_seat * seats as f64,
            bogies_kg: bogie * bogies as f64,
            cabs_kg: self.cab_kg * cabs as f64,
            payload_kg: self.payload_kg_per_seat * seats as f64 * self.load_factor,
            propulsion_kg,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A NaN limit never binds, so it is refused, naming the key (issue 20, item 6).
    #[test]
    fn a_nan_or_non_positive_limit_is_an_error_naming_the_key() {
        let text = crate::defaults::embedded("design.toml");
        for (line, bad, names) in [
            ("pu_mass_limit_kg = 5000.0", "pu_mass_limit_kg = nan", "limits.pu_mass_limit_kg = NaN"),
            ("pu_mass_limit_kg = 5000.0", "pu_mass_limit_kg = 0.0", "limits.pu_mass_limit_kg = 0"),
            ("pu_mass_limit_kg = 5000.0", "pu_mass_limit_kg = inf", "limits.pu_mass_limit_kg = inf"),
        ] {
            assert!(text.contains(line), "design.toml has no {line:?}");
            let e = DesignConfig::parse(&text.replacen(line, bad, 1), "design.toml").unwrap_err().to_string();
            assert!(e.contains(names), "{bad}: {e}");
        }
    }

    #[test]
    fn the_design_config_loads_and_the_mass_model_adds_up() {
        let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let c = DesignConfig::load(&root.join("config/design.toml")).unwrap();
        let m = c.mass_model;
        let b = m.mass(146, 2, 4, true, 0.0);
        // 146 × 268 + 4 × 7 t + 2 × 22 t + 146 × 75 × 0.25.
        assert!((b.total_kg() - (146.0 * 268.0 + 28_000.0 + 44_000.0 + 146.0 * 75.0 * 0.25)).abs() < 1e-9);
        // The paper's VT612 row (111.63 t calculated) is met without payload and with ≈ 0.5 t
        // of propulsion: its inputs are not published (see the session note).
        let empty = MassModel { load_factor: 0.0, ..m }.mass(146, 2, 4, true, 500.0);
        assert!((empty.total_kg() / 1e3 - 111.63).abs() < 0.01);
        let e = DesignConfig::parse(
            &std::fs::read_to_string(root.join("config/design.toml")).unwrap().replace("\"mass_t\"]", "\"speed\"]"),
            "x",
        )
        .unwrap_err();
        assert!(e.to_string().contains("\"speed\" is unknown"), "{e}");
    }

    #[test]
    fn a_run_too_large_to_evaluate_is_refused_up_front() {
        let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let c = DesignConfig::load(&root.join("config/design.toml")).unwrap();
        assert!(c.optimizer.check("design.toml", (false, false)).is_ok());
        let with = |population, generations| OptimizerSettings { population, generations, ..c.optimizer.clone() };
        for (o, says) in [
            (with(1_000_000_000, 100), "population = 1000000000"),
            (with(0, 100), "population = 0"),
            (with(100, usize::MAX), "generations = "),
            (with(10_000, 1_000), "10010000 designs"),
        ] {
            let e = o.check("design.toml", (false, false)).unwrap_err().to_string();
            assert!(e.contains(says), "{e}");
        }
        assert!(with(2_000, 999).check("x", (true, true)).is_ok(), "exactly the budget");
    }
}
