//! The inputs torpa runs on without any file: the validation track, the VT612, and the
//! catalogues and design settings of `config/`, embedded so that `torpa` runs from any folder
//! and in a container without a checkout. What it is not: a reader; each is parsed where it
//! is used.

use crate::design::catalog::ArchitectureCatalog;

/// The embedded default inputs (`make demo`).
pub const DEFAULT_TRACK: &str = include_str!("../../data/tracks/ulm-oberstdorf.xml");
pub const DEFAULT_TRACK_NAME: &str = "data/tracks/ulm-oberstdorf.xml (embedded)";
pub const DEFAULT_VEHICLE: &str = include_str!("../../config/vehicles/vt612.toml");
pub const DEFAULT_VEHICLE_NAME: &str = "config/vehicles/vt612.toml (embedded)";

/// The default catalogues and design settings, embedded so that `torpa` runs from any folder
/// and in a container without a checkout: (file name, text).
const DEFAULT_CONFIG: [(&str, &str); 3] = [
    ("architectures.toml", include_str!("../../config/architectures.toml")),
    ("components.toml", include_str!("../../config/components.toml")),
    ("design.toml", include_str!("../../config/design.toml")),
];

/// The embedded default architecture catalogue.
pub fn default_catalog() -> anyhow::Result<ArchitectureCatalog> {
    ArchitectureCatalog::parse(embedded("architectures.toml"), "config/architectures.toml (embedded)")
}

/// The text of an embedded default configuration file.
pub fn embedded(file: &str) -> &'static str {
    DEFAULT_CONFIG.iter().find(|(name, _)| *name == file).map(|(_, text)| *text).expect("an embedded file")
}
