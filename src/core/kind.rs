//! The kinds of dataset lasermix reads, which decide a dataset's layout, label map and presets.

/// What a dataset root holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    SemanticKitti,
    ScribbleKitti,
    NuScenes,
    Mcap,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::SemanticKitti => "semantickitti",
            Kind::ScribbleKitti => "scribblekitti",
            Kind::NuScenes => "nuscenes",
            Kind::Mcap => "mcap",
        }
    }
}
