//! The kinds of dataset lasermix reads, which decide a dataset's layout, label map and presets.

/// What a dataset root holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// SemanticKITTI: `sequences/NN/velodyne/*.bin` scans with `labels/*.label`
    SemanticKitti,
    /// ScribbleKITTI: the SemanticKITTI layout with scribble labels in `scribbles/`
    ScribbleKitti,
    /// nuScenes: `samples/LIDAR_TOP/*.pcd.bin` scans listed by the `v1.0-*` tables, lidarseg labels
    NuScenes,
    /// MCAP recordings of point-cloud messages (a `.mcap` file or a folder of them)
    Mcap,
}

impl Kind {
    /// The kind's lowercase name, as serialised (`semantickitti`, `nuscenes`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Kind::SemanticKitti => "semantickitti",
            Kind::ScribbleKitti => "scribblekitti",
            Kind::NuScenes => "nuscenes",
            Kind::Mcap => "mcap",
        }
    }
}
