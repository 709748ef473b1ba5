//! The kinds of dataset lasermix reads, which decide a dataset's layout, label map and presets.

/// What a dataset root holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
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

/// Whose defaults a dataset takes: its own kind's, or for a `mix` output those of the dataset it
/// was mixed from, as its `mix.jsonl` records them (a mix output has the SemanticKITTI layout
/// whatever its source).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Source {
    /// the dataset the scans were recorded in: its voxel grid and LaserMix pitch range apply
    pub scans: Kind,
    /// the dataset whose classes the labels are in: its scoring protocol and PolarMix classes
    /// apply (SemanticKITTI for a nuScenes mix written with SemanticKITTI's ids)
    pub labels: Kind,
}

impl Source {
    /// A dataset that is its own source (MCAP recordings' labels are SemanticKITTI's ids).
    pub fn of(kind: Kind) -> Source {
        Source {
            scans: kind,
            labels: match kind {
                Kind::Mcap => Kind::SemanticKitti,
                k => k,
            },
        }
    }
}
