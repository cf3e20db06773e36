//! The metric function (paper, Figure 1): a converged design and its run become objectives —
//! CO₂ (tank-to-wheel and well-to-wheel), energy cost, life-cycle cost, mass, volume — per
//! train-km and per year for the service.

use super::catalog::ComponentCatalog;
use super::config::DesignConfig;

/// Names of the metrics that may be objectives (all are minimised).
pub const OBJECTIVES: [&str; 7] = [
    "lcc_eur_per_km",
    "co2_wtw_kg_per_km",
    "co2_ttw_kg_per_km",
    "energy_cost_eur_per_km",
    "energy_kwh_per_km",
    "mass_t",
    "volume_m3",
];

/// What one run of the track consumed, per train-km.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Consumption {
    pub diesel_l_per_km: f64,
    pub hydrogen_kg_per_km: f64,
    /// From the line and from chargers (storage recharge included), at the supply.
    pub electricity_kwh_per_km: f64,
    /// The paper's energy consumption per km: fuel + hydrogen + electricity + storage difference.
    pub energy_kwh_per_km: f64,
}

/// What the components of a design cost and how long they last.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Capital {
    pub capital_eur: f64,
    /// Battery (or other storage) capital and its life in years (from cycles and calendar).
    pub storage_eur: f64,
    pub storage_life_years: f64,
    /// Fuel cell or engine capital and its life in operating hours.
    pub stack_eur: f64,
    pub stack_life_h: f64,
}

/// The metrics of one design. Life-cycle cost is the present value of everything the train
/// costs over its life (capital now; energy and maintenance every year; replacements of
/// components that wear out before the vehicle, when they fall due), all at the discount
/// rate. Per train-km it is levelised: the present value times the capital recovery factor
/// (the annuity that repays it over the life) per year's km. The four parts are given the
/// same way and add up to the whole; the energy part equals the yearly energy cost per km.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Metrics {
    pub co2_ttw_kg_per_km: f64,
    pub co2_wtw_kg_per_km: f64,
    pub co2_ttw_t_per_year: f64,
    pub co2_wtw_t_per_year: f64,
    pub energy_cost_eur_per_year: f64,
    pub energy_cost_eur_per_km: f64,
    pub capital_eur: f64,
    /// Present value of the life-cycle cost.
    pub lcc_eur: f64,
    pub lcc_eur_per_km: f64,
    pub lcc_capital_eur_per_km: f64,
    pub lcc_replacement_eur_per_km: f64,
    pub lcc_energy_eur_per_km: f64,
    pub lcc_maintenance_eur_per_km: f64,
    pub energy_kwh_per_km: f64,
    pub mass_t: f64,
    pub volume_m3: f64,
}

impl Metrics {
    pub fn objective(&self, name: &str) -> f64 {
        match name {
            "lcc_eur_per_km" => self.lcc_eur_per_km,
            "co2_wtw_kg_per_km" => self.co2_wtw_kg_per_km,
            "co2_ttw_kg_per_km" => self.co2_ttw_kg_per_km,
            "energy_cost_eur_per_km" => self.energy_cost_eur_per_km,
            "energy_kwh_per_km" => self.energy_kwh_per_km,
            "mass_t" => self.mass_t,
            "volume_m3" => self.volume_m3,
            other => panic!("unknown objective {other} (checked when the config was read)"),
        }
    }

    /// Every metric a finite number.
    pub fn is_finite(&self) -> bool {
        [
            self.co2_ttw_kg_per_km,
            self.co2_wtw_kg_per_km,
            self.co2_ttw_t_per_year,
            self.co2_wtw_t_per_year,
            self.energy_cost_eur_per_year,
            self.energy_cost_eur_per_km,
            self.capital_eur,
            self.lcc_eur,
            self.lcc_eur_per_km,
            self.lcc_capital_eur_per_km,
            self.lcc_replacement_eur_per_km,
            self.lcc_energy_eur_per_km,
            self.lcc_maintenance_eur_per_km,
            self.energy_kwh_per_km,
            self.mass_t,
            self.volume_m3,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// The capital recovery factor: the yearly annuity that repays 1 € over `years` at `rate`.
pub fn capital_recovery_factor(rate: f64, years: f64) -> f64 {
    if rate.abs() < 1e-12 { 1.0 / years } else { rate / (1.0 - (1.0 + rate).powf(-years)) }
}

pub fn metrics(
    c: &Consumption,
    capital: &Capital,
    mass_t: f64,
    volume_m3: f64,
    average_speed_kmh: f64,
    comp: &ComponentCatalog,
    cfg: &DesignConfig,
) -> anyhow::Result<Metrics> {
    let v = |g: &str, k: &str| comp.value(g, k);
    let co2_ttw = c.diesel_l_per_km * v("co2", "diesel_ttw_kg_per_l")?
        + c.hydrogen_kg_per_km * v("co2", "hydrogen_ttw_kg_per_kg")?
        + c.electricity_kwh_per_km * v("co2", "electricity_ttw_kg_per_kwh")?;
    let co2_wtw = c.diesel_l_per_km * v("co2", "diesel_wtw_kg_per_l")?
        + c.hydrogen_kg_per_km * v("co2", "hydrogen_wtw_kg_per_kg")?
        + c.electricity_kwh_per_km * v("co2", "electricity_wtw_kg_per_kwh")?;
    let energy_per_km = c.diesel_l_per_km * v("energy", "diesel_eur_per_l")?
        + c.hydrogen_kg_per_km * v("energy", "hydrogen_eur_per_kg")?
        + c.electricity_kwh_per_km
            * (v("energy", "electricity_eur_per_kwh")? + v("energy", "electricity_tax_eur_per_kwh")?);
    let km = cfg.service.annual_km;
    let energy_per_year = energy_per_km * km;
    // Whole years: yearly costs fall at the end of years 1 … n.
    let years = v("economics", "vehicle_life_years")?.round().max(1.0);
    let rate = v("economics", "discount_rate")?;
    let maintenance_per_year = v("economics", "maintenance_share_per_year")? * capital.capital_eur;
    let discount = |year: f64| (1.0 + rate).powf(-year);
    let yearly_pv: f64 = (1..=years as usize).map(|y| discount(y as f64)).sum();
    let energy_pv = energy_per_year * yearly_pv;
    let maintenance_pv = maintenance_per_year * yearly_pv;
    // Replacements of components that wear out before the vehicle, each when it falls due.
    let hours_per_year = km / average_speed_kmh.max(1.0);
    let mut replacement_pv = 0.0;
    for (cost, life_years) in [
        (capital.storage_eur, capital.storage_life_years),
        (capital.stack_eur, capital.stack_life_h / hours_per_year.max(1.0)),
    ] {
        if cost > 0.0 && life_years > 0.0 {
            let mut t = life_years;
            while t < years - 1e-9 {
                replacement_pv += cost * discount(t);
                t += life_years;
            }
        }
    }
    let lcc = capital.capital_eur + replacement_pv + energy_pv + maintenance_pv;
    let per_km = capital_recovery_factor(rate, years) / km;
    Ok(Metrics {
        co2_ttw_kg_per_km: co2_ttw,
        co2_wtw_kg_per_km: co2_wtw,
        co2_ttw_t_per_year: co2_ttw * km / 1e3,
        co2_wtw_t_per_year: co2_wtw * km / 1e3,
        energy_cost_eur_per_year: energy_per_year,
        energy_cost_eur_per_km: energy_per_km,
        capital_eur: capital.capital_eur,
        lcc_eur: lcc,
        lcc_eur_per_km: lcc * per_km,
        lcc_capital_eur_per_km: capital.capital_eur * per_km,
        lcc_replacement_eur_per_km: replacement_pv * per_km,
        lcc_energy_eur_per_km: energy_pv * per_km,
        lcc_maintenance_eur_per_km: maintenance_pv * per_km,
        energy_kwh_per_km: c.energy_kwh_per_km,
        mass_t,
        volume_m3,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    /// A catalogue and config with round numbers, so that every figure can be worked by hand.
    fn inputs() -> (ComponentCatalog, DesignConfig) {
        let mut comp = ComponentCatalog::load(&root().join("config/components.toml")).unwrap();
        let mut set = |g: &str, k: &str, x: f64| {
            comp.values.get_mut(g).unwrap().insert(k.into(), x);
        };
        set("energy", "diesel_eur_per_l", 1.5);
        set("energy", "hydrogen_eur_per_kg", 8.0);
        set("energy", "electricity_eur_per_kwh", 0.2);
        set("energy", "electricity_tax_eur_per_kwh", 0.05);
        set("co2", "diesel_ttw_kg_per_l", 2.6);
        set("co2", "diesel_wtw_kg_per_l", 3.2);
        set("co2", "hydrogen_ttw_kg_per_kg", 0.0);
        set("co2", "hydrogen_wtw_kg_per_kg", 10.0);
        set("co2", "electricity_ttw_kg_per_kwh", 0.0);
        set("co2", "electricity_wtw_kg_per_kwh", 0.4);
        set("economics", "vehicle_life_years", 10.0);
        set("economics", "discount_rate", 0.05);
        set("economics", "maintenance_share_per_year", 0.02);
        let mut cfg = DesignConfig::load(&root().join("config/design.toml")).unwrap();
        cfg.service.annual_km = 100_000.0;
        (comp, cfg)
    }

    #[test]
    fn co2_and_energy_cost_are_the_consumption_times_the_factors() {
        let (comp, cfg) = inputs();
        let c = Consumption {
            diesel_l_per_km: 1.0,
            hydrogen_kg_per_km: 0.1,
            electricity_kwh_per_km: 2.0,
            energy_kwh_per_km: 0.0,
        };
        let m = metrics(&c, &Capital::default(), 100.0, 10.0, 60.0, &comp, &cfg).unwrap();
        // TTW: 1 l × 2.6 = 2.6 kg; WTW: 3.2 + 0.1 × 10 + 2 × 0.4 = 5.0 kg.
        assert!((m.co2_ttw_kg_per_km - 2.6).abs() < 1e-12);
        assert!((m.co2_wtw_kg_per_km - 5.0).abs() < 1e-12);
        assert!((m.co2_wtw_t_per_year - 500.0).abs() < 1e-9);
        // 1.5 + 0.8 + 2 × 0.25 = 2.8 €/km, 280,000 € a year.
        assert!((m.energy_cost_eur_per_km - 2.8).abs() < 1e-12);
        assert!((m.energy_cost_eur_per_year - 280_000.0).abs() < 1e-6);
    }

    #[test]
    fn life_cycle_cost_is_capital_replacements_energy_and_maintenance_discounted() {
        let (comp, cfg) = inputs();
        let c = Consumption { diesel_l_per_km: 1.0, ..Default::default() };
        // 2 M€ of which a 300 k€ battery lasting 4 years; an engine of 100 k€ lasting 12,000 h
        // at 100,000 km / 50 km/h = 2,000 h a year: 6 years.
        let capital = Capital {
            capital_eur: 2.0e6,
            storage_eur: 3.0e5,
            storage_life_years: 4.0,
            stack_eur: 1.0e5,
            stack_life_h: 12_000.0,
        };
        let m = metrics(&c, &capital, 100.0, 10.0, 50.0, &comp, &cfg).unwrap();
        // Worked by hand at 5 % over 10 years.
        let d = |t: f64| 1.05f64.powf(-t);
        let annuity_pv: f64 = (1..=10).map(|y| d(y as f64)).sum(); // 7.721735
        assert!((annuity_pv - 7.721_734_9).abs() < 1e-6);
        let energy = 1.5 * 100_000.0 * annuity_pv;
        let maintenance = 0.02 * 2.0e6 * annuity_pv;
        // The battery again at years 4 and 8, the engine at year 6.
        let replacements = 3.0e5 * (d(4.0) + d(8.0)) + 1.0e5 * d(6.0);
        let lcc = 2.0e6 + energy + maintenance + replacements;
        assert!((m.lcc_eur - lcc).abs() < 1e-6, "{} vs {lcc}", m.lcc_eur);
        // Levelised: × the capital recovery factor 0.05 / (1 − 1.05^−10) = 0.129505 per 100,000 km.
        let crf = 0.05 / (1.0 - 1.05f64.powi(-10));
        assert!((crf - 0.129_504_6).abs() < 1e-6);
        assert!((crf * annuity_pv - 1.0).abs() < 1e-12, "the CRF is the inverse of the annuity's present value");
        assert!((m.lcc_eur_per_km - lcc * crf / 1e5).abs() < 1e-12);
        assert!((m.lcc_capital_eur_per_km - 2.0e6 * crf / 1e5).abs() < 1e-12);
        assert!((m.lcc_replacement_eur_per_km - replacements * crf / 1e5).abs() < 1e-12);
        assert!((m.lcc_maintenance_eur_per_km - 0.02 * 2.0e6 / 1e5).abs() < 1e-12, "a level cost levelises to itself");
        assert!((m.lcc_energy_eur_per_km - m.energy_cost_eur_per_km).abs() < 1e-12);
        let parts = m.lcc_capital_eur_per_km
            + m.lcc_replacement_eur_per_km
            + m.lcc_energy_eur_per_km
            + m.lcc_maintenance_eur_per_km;
        assert!((parts - m.lcc_eur_per_km).abs() <= 1e-9 * m.lcc_eur_per_km);
        assert!(m.is_finite());
    }

    #[test]
    fn a_component_that_outlives_the_vehicle_is_never_replaced_and_a_zero_rate_does_not_divide_by_zero() {
        let (mut comp, cfg) = inputs();
        comp.values.get_mut("economics").unwrap().insert("discount_rate".into(), 0.0);
        let capital =
            Capital { capital_eur: 1.0e6, storage_eur: 1.0e5, storage_life_years: 12.0, ..Default::default() };
        let m = metrics(&Consumption::default(), &capital, 100.0, 10.0, 50.0, &comp, &cfg).unwrap();
        assert_eq!(m.lcc_replacement_eur_per_km, 0.0);
        // Undiscounted: 1 M€ + 10 × 20 k€ maintenance over 10 years × 100,000 km.
        assert!((m.lcc_eur_per_km - 1.2e6 / 1e6).abs() < 1e-12);
    }
}
